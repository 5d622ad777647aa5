# Student populations of the discrete Lunar-Lander (`LunarFamily()`; paper §"Meta-teacher
# Training"). Each entry is a student spec; missing keys take configs/lunar/family.yaml's
# settings. `weight` is the sampling weight. The continuous mode (`continuous: true`) uses
# continuous.yaml as its default population instead: DQN and A2C need the discrete actions.
# Calibrated with one seed per member (results/calibrate-lunar, docs/results.md "Lunar-Lander
# calibration"): the human sequence makes every member competent, in 3 (DQN 128x128) to 9 (DQN
# 256x256) environments, and training on the hardest θ throughout makes at most one competent.
# PPO at lr 1e-4 learnt nothing in 300k steps under any teacher and was replaced by lr 2e-4
# (competent in 7 under the human sequence): the slowest learner that still learns.
# Training students: PPO and DQN of different sizes, learning rates and pre-training amounts.
# The two DQN members take SB3's default of one gradient step per 4 env steps (gradient_steps
# 1, train_freq 4), not the family's (the rl-zoo's) one per env step: with that, one training
# round of 16 batched DQN 256x256 students spends over three process-hours in gradient steps
# alone (35 ms per step of the 16, compute-bound), more than a session, while with one per 4 env
# steps both members still become competent under the human sequence (docs/results.md,
# "Lunar-Lander calibration", fourth part). Only the members' draws, fixed by the seed, decide
# which rounds train DQN, so trainings made before this change (PPO rounds only) are unchanged.
train:
  - {algo: ppo}                          # 64x64, lr 3e-4
  - {algo: ppo, net: [128, 128]}
  - {algo: ppo, lr: 2.0e-4}
  - {algo: ppo, pretrain: 50000}
  - {algo: dqn, gradient_steps: 1, weight: 0.5}   # 256x256, lr 6.3e-4
  - {algo: dqn, net: [128, 128], lr: 1.0e-3, gradient_steps: 1, weight: 0.5}
# Held-out students for transfer: an algorithm never seen in training (A2C) and a size and a
# learning rate outside the training range.
heldout:
  - {algo: a2c}
  - {algo: ppo, net: [32, 32]}
  - {algo: ppo, lr: 1.0e-3}
  - {algo: dqn, net: [64, 64]}
