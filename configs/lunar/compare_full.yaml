# The full Lunar-Lander protocol (paper §"Lunar-Lander Domain", Figures 7 and 8): every teacher
# designs a sequence of up to H = 12 environments θ = (MEP, SEP) of B = 25,000 student steps for
# each held-out student (configs/lunar/populations/default.yaml: A2C, never trained on, and PPO
# and DQN sizes and learning rates outside the training range), stopping once the student is
# competent on the validation set (every score >= 0.9); test set: 20 θ drawn over [8, 22] x
# [0, 8], outside the teacher range on purpose; five seeds; every learning teacher (Minimax,
# PAIRED, single-task, meta) trained here, per seed, on the training population:
#
#   utsd compare --config configs/lunar/compare_full.yaml --workers 2 --out results/compare-lunar-full --resume
#
# It may be built in steps, the teachers that need no training first (`--teachers
# human,dr,direct,alp-gmm,plr,accel`), then the learning ones with --resume; finished trainings,
# runs and lockstep blocks are never redone.
#
# Cost (docs/results.md, "Lunar-Lander calibration" and "Where a Lunar-Lander teacher step's time
# goes"): Box2D bounds every student here, so a step of 25,000 training steps plus the 6
# validation θ is about 15 s of one core for PPO and 30-100 s for DQN (one gradient step per
# env step); a held-out sequence of 12 is 3-20 minutes, and one teacher-training episode is
# one such sequence. Measured (2026-12-22/23, lockstep blocks of five, the students' envs stepped
# directly): the six teachers that need no training took 48-85 process-minutes each for their
# 20 runs, 6.6 process-hours in all. A learning teacher's PPO round (16 episodes) takes 12.5-15
# process-minutes; four of its 15 rounds draw DQN, whose training members take one gradient
# step per 4 env steps (configs/lunar/populations/default.yaml; with the zoo's one per env step
# a DQN 256x256 round ran past 2.6 process-hours): seed 2's second, DQN 256x256, took 66 and 73
# process-minutes (meta, single-task; under 2 GB resident), seed 3's three, DQN 128x128, are
# not measured yet. So a training of five seeds is about 5 process-hours (an estimate),
# Minimax's about 1.2x and PAIRED's about 1.7x that (their first rounds): about 24
# process-hours for the learning teachers, far beyond the 8-hour target.
# `--only meta@4` trains one seed. See docs/results.md, "Lunar-Lander protocol".
domain: lunar
teachers: [human, dr, direct, alp-gmm, plr, accel, minimax, paired, single-task, meta]
students: heldout
seeds: 5
mdp:
  budget: 25000       # student steps per environment (B)
  horizon: 12         # H
  epsilon: 0.1        # competent when every validation score >= 0.9
  eval_episodes: 10   # greedy episodes per validation and test θ (calibration used 20)
  step_cost: 0.2      # reward cost per environment (only learning teachers see rewards)
  track_test: true    # test score after every step: Figure 8's adaptation curves
validation: default   # the 3 x 2 grid (docs/results.md, "Lunar-Lander calibration": the QD set is the ablation)
student_backend: auto # batched PPO and DQN, A2C on SB3
lockstep_runs: 5      # the five seeds of one (teacher, student) in one batched population
train:
  # 48 teacher episodes per learning teacher and seed (three lockstep rounds of 16; Bit-Flipping
  # uses 320, Minigrid 64), the test set measured only where an episode ends (the teacher never
  # sees it, and on this domain it costs more than the training it measures).
  episodes: 48
  checkpoint_every: 16
  student_backend: batched
  batch_students: 16
  workers: 1
  track_test: final
