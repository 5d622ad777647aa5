domain: lunar
domain_options: {}
mdp:
  track_test: final
  stop_at_competence: false
validation:
- - 11.333333333333334
  - 2.25
- - 11.333333333333334
  - 4.75
- - 14.0
  - 2.25
- - 14.0
  - 4.75
- - 16.666666666666668
  - 2.25
- - 16.666666666666668
  - 4.75
population: null
seed: 0
teachers:
- human
- dr
teacher_options: {}
students:
- algo: ppo
- algo: ppo
  net:
  - 128
  - 128
- algo: ppo
  pretrain: 50000
- algo: ppo
  lr: 0.0002
seeds: 5
train:
  workers: 1
teacher_checkpoints: {}
teacher_mdp: {}
executor: process
address: null
student_backend: batched
lockstep_runs: 5
