# Student populations for the Bit-Flipping meta-teacher (paper §"Meta-teacher Training").
# Each entry is a student spec; missing keys take the family's calibrated defaults
# (src/utsd/domains/bitflip.py, STUDENT_DEFAULTS). `weight` is the sampling weight.
# Training students: PPO and DQN variants that differ in network size, learning rate and
# pre-training (initial ability). DQN trains ~7x slower per sequence than PPO on CPU (one
# gradient step per environment step), so its variants are sampled less often.
train:
  - {algo: ppo}                          # 64x64, lr 1e-3
  - {algo: ppo, net: [32, 32]}
  - {algo: ppo, lr: 5.0e-4}
  - {algo: ppo, pretrain: 5000}
  - {algo: dqn, weight: 0.5}
  - {algo: dqn, net: [128, 128], pretrain: 5000, weight: 0.5}
# Held-out students for transfer: an algorithm never seen in training (A2C) and sizes,
# learning rates and pre-training amounts outside the training set.
heldout:
  - {algo: a2c}
  - {algo: ppo, net: [128, 128]}
  - {algo: ppo, lr: 2.0e-3, pretrain: 10000}
  - {algo: dqn, net: [32, 32]}
