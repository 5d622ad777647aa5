domain: lunar
domain_options: {}
mdp:
  track_test: final
validation: default
population: null
seed: 0
teachers:
- human
- direct
- dr
teacher_options: {}
students:
- algo: ppo
- algo: ppo
  net:
  - 128
  - 128
- algo: ppo
  lr: 0.0001
- algo: ppo
  pretrain: 50000
- algo: ppo
  lr: 0.0002
- algo: dqn
- algo: dqn
  net:
  - 128
  - 128
  lr: 0.001
- algo: dqn
  gradient_steps: 1
- algo: dqn
  net:
  - 128
  - 128
  lr: 0.001
  gradient_steps: 1
seeds: 1
train:
  workers: 1
teacher_checkpoints: {}
teacher_mdp: {}
executor: process
address: null
student_backend: batched
lockstep_runs: 0
