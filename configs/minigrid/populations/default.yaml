# Student populations for the Minigrid meta-teacher (paper §"Meta-teacher Training"). Each entry
# is a student spec; missing keys take the family's defaults (configs/minigrid/family.yaml).
# `weight` is the sampling weight. Not yet calibrated.
# Training students: PPO of several network sizes, learning rates and pre-training amounts
# (initial ability), and DQN, sampled less often (one gradient step per 4 env steps makes it
# slower per sequence on CPU).
train:
  - {algo: ppo}                          # 64x64, lr 5e-4
  - {algo: ppo, net: [32, 32]}
  - {algo: ppo, net: [128, 128]}
  - {algo: ppo, lr: 1.0e-3}
  - {algo: ppo, lr: 2.5e-4}
  - {algo: ppo, pretrain: 20000}
  - {algo: dqn, weight: 0.5}
  - {algo: dqn, net: [128, 128], pretrain: 20000, weight: 0.5}
# Held-out students for transfer: an algorithm never seen in training (A2C), and a size, a
# learning rate and a pre-training amount outside the training range.
heldout:
  - {algo: a2c}
  - {algo: ppo, net: [256, 256]}
  - {algo: ppo, lr: 2.0e-3, pretrain: 50000}
  - {algo: dqn, net: [32, 32]}
