domain: bitflip
domain_options: {}
mdp:
  budget: 5000
  horizon: 12
  epsilon: 0.05
  eval_episodes: 100
  step_cost: 0.2
validation: default
population: null
seed: 0
seeding: 1
teachers:
- meta
- single-task
teacher_options:
  meta:
    updates_per_episode: 25
  single-task:
    updates_per_episode: 25
students: heldout
seeds: 5
train:
  episodes: 656
  sim_episodes: 640
  simulator: results/simulator-bitflip/sim
  checkpoint_every: 64
  student_backend: batched
  batch_students: 16
  workers: 1
teacher_checkpoints: {}
teacher_mdp: {}
executor: process
address: null
student_backend: auto
lockstep_runs: 5
