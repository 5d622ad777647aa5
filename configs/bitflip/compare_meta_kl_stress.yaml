# The kl_weight-0.01 meta-teacher (configs/bitflip/compare_meta_kl.yaml, trained there) on the
# stress population, with the headline stress comparison's protocol
# (configs/bitflip/compare_headline_stress.yaml: same students, seeds, MDP, QD validation set,
# batched lockstep runs), so its runs pair with that comparison's teachers:
#
#   utsd compare --config configs/bitflip/compare_meta_kl_stress.yaml --workers 1 --out results/compare-bitflip-meta-kl0.01-stress
#   python benchmarks/paired_across.py results/compare-bitflip-meta-kl0.01-stress:meta=meta-kl0.01 \
#       results/compare-bitflip-headline-stress:human results/compare-bitflip-headline-stress:fixed-best
#
# Nothing is trained here: 6 stress students x 5 seeds = 30 runs, in six lockstep blocks.
domain: bitflip
teachers: [meta]
teacher_options:
  meta: {kl_weight: 0.01}
students: stress
seeds: 5
mdp:
  budget: 5000
  horizon: 12
  epsilon: 0.05
  eval_episodes: 100
  step_cost: 0.2
validation: default
student_backend: batched
lockstep_runs: 5
teacher_checkpoints:
  meta: results/compare-bitflip-meta-kl0.01/train/meta/seed{seed}
