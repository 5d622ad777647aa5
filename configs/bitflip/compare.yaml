# `utsd compare --config configs/bitflip/compare.yaml --out DIR`: the paper's Bit-Flipping
# comparison. Every teacher meets the same held-out students (configs/bitflip/populations/default.yaml)
# on the same protocol: H = 12 environments, 5,000 student steps each.
domain: bitflip
teachers: [human, dr, minimax, paired, plr, accel, single-task, meta]
students: heldout
seeds: 5
mdp:
  budget: 5000
  horizon: 12
  epsilon: 0.05
  eval_episodes: 100
  step_cost: 0.2      # reward cost per environment (only learning teachers see rewards)
# The validation set of the teacher MDP. On Bit-Flipping the QD set leaves out the hardest
# tasks (docs/results.md, "QD validation set"), so competence on it does not imply competence
# on m = 12; the 12 tasks themselves are cheap to evaluate in one batched rollout.
validation: all
train:
  episodes: 320
  checkpoint_every: 16
  student_backend: batched   # the meta-teacher's students are taught 16 at a time
  batch_students: 16
