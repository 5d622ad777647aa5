domain: bitflip
domain_options: {}
mdp:
  budget: 5000
  horizon: 12
  epsilon: 0.05
  eval_episodes: 100
  eval_seed: 12345
  track_test: true
  step_cost: 0.2
  stop_at_competence: true
validation:
- 1
- 2
- 5
- 8
- 10
- 12
population: null
seed: 2
seeding: 1
teacher: meta
teacher_options:
  updates_per_episode: 25
episodes: 656
workers: 1
executor: process
address: null
checkpoint_every: 64
student_backend: batched
batch_students: 16
simulator: results/simulator-bitflip/sim
sim_episodes: 640
