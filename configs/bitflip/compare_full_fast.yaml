# The full Bit-Flipping protocol (configs/bitflip/compare_full.yaml: the same eight teachers,
# held-out students, five seeds, MDP, validation set and 320 training episodes per learning
# teacher) with the two cost levers that were measured not to change its results:
#
# - the held-out PPO and DQN runs on the population-batched backend, five seeds of one
#   (teacher, student) pair in one lockstep population (A2C stays on SB3): 3.1x less time for
#   the eight teachers' 160 runs; no difference detected against SB3 over 20 seeds
#   (docs/results.md, "The held-out students on either backend");
# - a quarter of the SAC updates per teacher episode for the meta-teacher and the single-task
#   ablation: one training round 0.69x the CPU; no difference detected in length or final test
#   score over five seeds for either (results/compare-bitflip-updates25).
#
#   utsd compare --config configs/bitflip/compare_full_fast.yaml --workers 2 --out results/compare-bitflip-full-fast
#
# and --resume after an interruption. Not run end to end: its estimated cost on the 2-core
# machine and why it stays above two hours (student arithmetic) are in docs/results.md,
# "Performance".
domain: bitflip
teachers: [human, dr, minimax, paired, plr, accel, single-task, meta]
teacher_options:
  meta: {updates_per_episode: 25}
  single-task: {updates_per_episode: 25}
students: heldout
seeds: 5
mdp:
  budget: 5000
  horizon: 12
  epsilon: 0.05
  eval_episodes: 100
  step_cost: 0.2
validation: all
student_backend: auto
lockstep_runs: 5
train:
  episodes: 320
  checkpoint_every: 16
  student_backend: batched
  batch_students: 16
  workers: 1
