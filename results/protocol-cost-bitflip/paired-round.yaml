# One PAIRED training round of the full Bit-Flipping protocol (configs/bitflip/compare_full.yaml,
# 16 training episodes instead of 320): the input of paired-round-memory.txt, run as
#   utsd compare --config results/protocol-cost-bitflip/paired-round.yaml --only paired@3 --workers 1 --out DIR
domain: bitflip
teachers:
- paired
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
  episodes: 16
  checkpoint_every: 16
  student_backend: batched
  batch_students: 16
  workers: 1
