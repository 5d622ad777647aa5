domain: bitflip
domain_options: {}
mdp:
  budget: 5000
  horizon: 12
  epsilon: 0.05
  eval_episodes: 100
  step_cost: 0.2
validation: all
population: null
seed: 0
teachers:
- human
teacher_options: {}
students:
- ppo:net=128x128
- ppo:lr=2e-3,pretrain=10000
- dqn:net=32x32
seeds: 5
train:
  episodes: 320
  checkpoint_every: 16
  student_backend: batched
  batch_students: 16
  workers: 1
teacher_checkpoints: {}
teacher_mdp: {}
executor: process
address: null
student_backend: batched
