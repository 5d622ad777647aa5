# Lunar-Lander calibration, first part: is there room for a teacher? The human sequence and
# direct training on the hardest θ (10, 6) (the human sequence's last) teach every PPO member
# of the training population (configs/lunar/populations/default.yaml), the paper's B = 25,000
# and H = 12, one seed:
#
#   utsd compare --config configs/lunar/calibrate.yaml --workers 1 --out results/calibrate-lunar --resume
#
# The test set is measured only at the end of each sequence (track_test: final): on this domain
# a test measurement costs several times the training it measures (docs/results.md,
# "Where a Lunar-Lander teacher step's time goes"), and calibration needs only the final score.
#
# Second part, added to the same record with --resume (a comparison may add teachers and append
# students): DR over the teacher range, the DQN members of the training population, and PPO at
# lr 2e-4 as a candidate to replace lr 1e-4, which learnt nothing in 300k steps.
#
# Fourth part, the same way: the two DQN members with SB3's default of one gradient step per 4
# env steps (gradient_steps 1, train_freq 4) instead of the rl-zoo's one per env step, which
# makes a training round of 16 DQN 256x256 students longer than a session (docs/results.md,
# "Lunar-Lander protocol").
domain: lunar
teachers: [human, direct, dr]
students:
  - {algo: ppo}
  - {algo: ppo, net: [128, 128]}
  - {algo: ppo, lr: 1.0e-4}
  - {algo: ppo, pretrain: 50000}
  - {algo: ppo, lr: 2.0e-4}
  - {algo: dqn}
  - {algo: dqn, net: [128, 128], lr: 1.0e-3}
  - {algo: dqn, gradient_steps: 1}
  - {algo: dqn, net: [128, 128], lr: 1.0e-3, gradient_steps: 1}
seeds: 1
student_backend: batched
mdp:
  track_test: final
