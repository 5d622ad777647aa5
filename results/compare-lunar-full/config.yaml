domain: lunar
domain_options: {}
mdp:
  budget: 25000
  horizon: 12
  epsilon: 0.1
  eval_episodes: 10
  step_cost: 0.2
  track_test: true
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
- meta
- single-task
teacher_options: {}
students: heldout
seeds: 5
train:
  episodes: 48
  checkpoint_every: 16
  student_backend: batched
  batch_students: 16
  workers: 1
  track_test: final
teacher_checkpoints: {}
teacher_mdp: {}
executor: process
address: null
student_backend: auto
lockstep_runs: 5
