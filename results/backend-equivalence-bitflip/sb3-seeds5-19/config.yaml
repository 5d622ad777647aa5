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
seed: 5
teachers:
- human
teacher_options: {}
students:
- ppo:net=128x128
- ppo:lr=2e-3,pretrain=10000
seeds: 15
train:
  workers: 1
teacher_checkpoints: {}
teacher_mdp: {}
executor: process
address: null
student_backend: sb3
lockstep_runs: 0
