# The Bit-Flipping headline on the stress population (configs/bitflip/populations/default.yaml,
# `stress`: learning rates an order of magnitude away from training, networks several times
# smaller and larger, PPO settings and a DQN exploration schedule not seen in training), with
# the teachers trained by the headline comparison (configs/bitflip/compare_headline.yaml), so
# nothing is trained here:
#
#   utsd compare --config configs/bitflip/compare_headline_stress.yaml --workers 2 --out results/compare-bitflip-headline-stress
#
# Run it after the headline's trainings have finished (every checkpoint below must exist), and
# --resume after an interruption. 11 teachers x 6 students x 5 seeds = 330 runs. Every stress
# student is PPO or DQN, so the runs use utsd's batched backend with the five seeds of one
# (teacher, student) taught as one lockstep population (docs/results.md, "Lockstep held-out
# runs": several times cheaper; a member is an equally valid draw, not bit-identical to the
# run alone). The SB3 and batched students showed no difference under the human sequence
# (results/backend-equivalence-bitflip/).
domain: bitflip
teachers: [human, dr, direct, fixed-best, alp-gmm, minimax, paired, plr, accel, single-task, meta]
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
  minimax: results/compare-bitflip-headline/train/minimax/seed{seed}
  paired: results/compare-bitflip-headline/train/paired/seed{seed}
  single-task: results/compare-bitflip-headline/train/single-task/seed{seed}
  meta: results/compare-bitflip-headline/train/meta/seed{seed}
