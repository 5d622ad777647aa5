# Student populations for the Minigrid meta-teacher (paper §"Meta-teacher Training"). Each entry
# is a student spec; missing keys take the family's defaults (configs/minigrid/family.yaml).
# `weight` is the sampling weight.
#
# DQN is left out: with the family's DQN settings it does not learn these mazes in a 50-maze
# sequence (SB3 DQN along the human sequence, 4,096 steps a maze: test score 0.02 and 0.00 for
# two seeds after 204,800 steps, while PPO reaches 0.26-0.62; docs/results.md, "Minigrid"), so a
# DQN student would tell a teacher nothing and every teacher would score 0 on it. Calibrating
# DQN for the mazes is open work.
#
# Training students: PPO of several network sizes, learning rates and pre-training amounts
# (initial ability).
train:
  - {algo: ppo}                          # 64x64, lr 5e-4
  - {algo: ppo, net: [32, 32]}
  - {algo: ppo, net: [128, 128]}
  - {algo: ppo, lr: 1.0e-3}
  - {algo: ppo, lr: 2.5e-4}
  - {algo: ppo, pretrain: 20000}
# Held-out students for transfer: an algorithm never seen in training (A2C, trained by SB3), and
# a size, a learning rate and a pre-training amount outside the training range.
heldout:
  - {algo: a2c}
  - {algo: ppo, net: [256, 256]}
  - {algo: ppo, lr: 2.0e-3, pretrain: 50000}
  - {algo: ppo, net: [16, 16], lr: 1.0e-4}
