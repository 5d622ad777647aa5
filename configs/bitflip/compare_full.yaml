# The full Bit-Flipping protocol: configs/bitflip/compare.yaml's teachers plus the single-task
# ablation, with every learning teacher (Minimax, PAIRED, single-task, meta) trained here, per
# seed, for 320 episodes on the training population (one lockstep batch of 16 students at a
# time in one process, so two trainings run side by side on a 2-core machine):
#
#   utsd compare --config configs/bitflip/compare_full.yaml --workers 2 --out results/compare-bitflip-full
#
# and, after an interruption, the same command with --resume. A comparison may be built in
# steps (`--teachers minimax,paired --seeds 3`, then more teachers or seeds with --resume):
# finished trainings and runs are never redone, and seed k's runs do not depend on the others.
domain: bitflip
teachers: [human, dr, minimax, paired, plr, accel, single-task, meta]
students: heldout
seeds: 5
mdp:
  budget: 5000
  horizon: 12
  epsilon: 0.05
  eval_episodes: 100
  step_cost: 0.2
validation: all
train:
  episodes: 320
  checkpoint_every: 16
  student_backend: batched
  batch_students: 16
  workers: 1
