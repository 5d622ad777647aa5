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
- human
- dr
- direct
- fixed-best
- alp-gmm
- minimax
- paired
- plr
- accel
- single-task
- meta
teacher_options: {}
students: stress
seeds: 5
train:
  workers: 1
teacher_checkpoints:
  minimax: results/compare-bitflip-headline/train/minimax/seed{seed}
  paired: results/compare-bitflip-headline/train/paired/seed{seed}
  single-task: results/compare-bitflip-headline/train/single-task/seed{seed}
  meta: results/compare-bitflip-headline/train/meta/seed{seed}
teacher_mdp: {}
executor: process
address: null
student_backend: batched
lockstep_runs: 5
