# The meta-teacher with a 10x weaker information bottleneck (kl_weight 0.01 instead of PEARL's
# 0.1) on the headline's protocol (configs/bitflip/compare_headline.yaml: same held-out
# students, seeds, MDP, QD validation set and teacher training), so that its runs pair with the
# headline's teachers student by student:
#
#   utsd compare --config configs/bitflip/compare_meta_kl.yaml --workers 1 --out results/compare-bitflip-meta-kl0.01
#   python benchmarks/paired_across.py results/compare-bitflip-meta-kl0.01:meta=meta-kl0.01 \
#       results/compare-bitflip-headline:single-task results/compare-bitflip-headline:meta
#
# and --resume after an interruption. Seed 0's training in the record was made first, alone, by
# `utsd train-teacher --domain bitflip --teacher meta --workers 1 --student-backend batched
# --batch-students 16 --episodes 320 --checkpoint-every 16 --budget 5000 --horizon 12
# --eval-episodes 100 --epsilon 0.05 --step-cost 0.2 --seed 0 --teacher-option kl_weight=0.01`
# (the same training: its default validation set is the list compare passes), then moved in.
# Why (docs/results.md, "What the latent context does"):
# with kl_weight 0.1 the trained meta-teacher's policy does not depend on z (total-variation
# distance between π(·|s, μ) and π(·|s, 0) ≤ 0.008 on the held-out students; the greedy
# action changes in 2 of 145 steps) and the students' posterior means do not separate
# (`python benchmarks/meta_posterior.py results/compare-bitflip-full`). In training the KL term
# (0.1 x 4 students x ~1 nat) outweighs the critic's loss (~0.12). Cost: five meta-teacher
# trainings (about 20-60 min each on one core, depending on what runs beside) and 20 held-out runs.
domain: bitflip
teachers: [meta]
teacher_options:
  meta: {kl_weight: 0.01}
students: heldout
seeds: 5
mdp:
  budget: 5000
  horizon: 12
  epsilon: 0.05
  eval_episodes: 100
  step_cost: 0.2
validation: default
# Held-out runs as in the headline (PPO and DQN batched, five seeds in lockstep, A2C on SB3), so
# that they pair with its teachers' runs; set after the trainings and before any run was made.
student_backend: auto
lockstep_runs: 5
train:
  episodes: 320
  checkpoint_every: 16
  student_backend: batched
  batch_students: 16
  workers: 1
