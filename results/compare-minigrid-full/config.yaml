domain: minigrid
domain_options: {}
mdp:
  budget: 4096
  horizon: 50
  epsilon: 0.1
  eval_episodes: 1
  step_cost: 0.2
validation: default
population: null
seed: 0
teachers:
- human
- dr
- direct
- alp-gmm
- plr
- accel
- minimax
- paired
- single-task
- meta
teacher_options: {}
students: heldout
seeds: 5
train:
  episodes: 64
  checkpoint_every: 16
  student_backend: batched
  batch_students: 16
  workers: 1
teacher_checkpoints: {}
teacher_mdp: {}
executor: process
address: null
student_backend: auto
