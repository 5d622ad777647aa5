domain: bitflip
domain_options: {}
teachers:
- human
- dr
- minimax
- paired
- plr
- accel
- single-task
- meta
teacher_options: {}
students: heldout
population: null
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
teacher_checkpoints: {}
teacher_mdp: {}
