domain: lunar
domain_options: {}
mdp:
  budget: 25000
  horizon: 12
  epsilon: 0.1
  eval_episodes: 10
  eval_seed: 12345
  track_test: final
  step_cost: 0.2
  stop_at_competence: true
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
seed: 2
teacher: paired
teacher_options: {}
episodes: 48
workers: 1
executor: process
address: null
checkpoint_every: 16
student_backend: batched
batch_students: 16
