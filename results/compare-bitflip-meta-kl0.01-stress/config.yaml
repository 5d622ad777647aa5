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
teachers:
- meta
teacher_options:
  meta:
    kl_weight: 0.01
students: stress
seeds: 5
train:
  workers: 1
teacher_checkpoints:
  meta: results/compare-bitflip-meta-kl0.01/train/meta/seed{seed}
teacher_mdp: {}
executor: process
address: null
student_backend: batched
lockstep_runs: 5
