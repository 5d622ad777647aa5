# The Bit-Flipping headline with the paper's kind of validation set: every teacher of the full
# protocol (configs/bitflip/compare_full.yaml) plus the baselines a user tries first (direct =
# always m = 12, fixed-best = the frozen best fixed sequence of the training population,
# ALP-GMM), on the same held-out students and seeds, with the domain's default validation set:
# the K = 6 QD set θ = 1, 2, 5, 8, 10, 12 (configs/bitflip/validation/, built with the
# difficulty measure; distinct from the test set, which has all twelve m on other episodes).
# Learning teachers are trained here with that set, so their state has six scores:
#
#   utsd compare --config configs/bitflip/compare_headline.yaml --workers 2 --out results/compare-bitflip-headline
#
# and --resume after an interruption. Cost on the 2-core machine: about the full protocol's
# (docs/results.md, "Where the full protocol's time goes": 9.2 CPU-hours) plus 60 runs of
# the three new baselines, about 5 hours with SB3 held-out runs (less with the batched ones below); the `all` ablation beside it is
# results/compare-bitflip-full with the same three baselines added (--teachers ... --resume).
domain: bitflip
teachers: [human, dr, direct, fixed-best, alp-gmm, minimax, paired, plr, accel, single-task, meta]
students: heldout
seeds: 5
mdp:
  budget: 5000
  horizon: 12
  epsilon: 0.05
  eval_episodes: 100
  step_cost: 0.2
validation: default
# Held-out runs: PPO and DQN on the batched backend, five seeds of one (teacher, student) taught
# as one lockstep population, A2C on SB3. With 20 seeds per backend under the human sequence the
# two backends showed no difference in final test score or competent runs for the PPO held-out
# students (docs/results.md, "The held-out students on either backend"); set before any of this
# comparison's held-out runs was made (its trainings do not depend on it).
student_backend: auto
lockstep_runs: 5
train:
  episodes: 320
  checkpoint_every: 16
  student_backend: batched
  batch_students: 16
  workers: 1
