# The full Bit-Flipping protocol of configs/compare_bitflip.yaml with each seed's meta-teacher
# taken from its own default-settings training run (seed k: `utsd train-teacher --domain bitflip
# --teacher meta --seed k --out runs/meta-default-sk`), and the other learning teachers
# (Minimax, PAIRED, single-task) trained here, per seed, in one process each (one lockstep batch
# of 16 students at a time, which keeps one core free on a 2-core machine):
#
#   utsd compare --config configs/compare_bitflip_full.yaml --workers 1 --out runs/compare-full
#
# and, after an interruption, the same command with --resume.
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
teacher_checkpoints: {meta: "runs/meta-default-s{seed}"}
