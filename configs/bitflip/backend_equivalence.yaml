# More seeds for the backend-equivalence question (docs/results.md, "The held-out students on
# either backend"): the record's five seeds (results/backend-equivalence-bitflip/{batched,sb3})
# left the PPO 128x128 student's competent runs at 2/5 (batched) against 5/5 (SB3). Seeds 5..19
# of the same protocol (configs/bitflip/compare_full.yaml's, validation: all, the human
# sequence) and the same two PPO students, student i of seed k seeded as in every comparison,
# so with the record they make 20 seeds per backend:
#
#   for be in batched sb3; do
#     utsd compare --config configs/bitflip/backend_equivalence.yaml --student-backend $be \
#       --workers 1 --out results/backend-equivalence-bitflip/$be-seeds5-19 --resume
#   done
#   python benchmarks/backend_equivalence.py results/backend-equivalence-bitflip/batched,results/backend-equivalence-bitflip/batched-seeds5-19 \
#     results/backend-equivalence-bitflip/sb3,results/backend-equivalence-bitflip/sb3-seeds5-19
domain: bitflip
teachers: [human]
students:
  - ppo:net=128x128
  - ppo:lr=2e-3,pretrain=10000
seed: 5
seeds: 15
mdp:
  budget: 5000
  horizon: 12
  epsilon: 0.05
  eval_episodes: 100
  step_cost: 0.2
validation: all
