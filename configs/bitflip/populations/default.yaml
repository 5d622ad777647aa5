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
# Stress students, farther from training than the held-out set: learning rates an order of
# magnitude away from training's (1e-3, 5e-4), networks 4x smaller or larger and deeper, PPO
# settings never seen in training, and a slow DQN with a 5x longer exploration schedule. With
# the human sequence (one seed each, `utsd run --teacher human --student SPEC --student-backend
# batched --seed 0`) only the DQN becomes competent within H = 12; final test scores 0.28-0.71.
stress:
  - {algo: ppo, lr: 1.0e-4}
  - {algo: ppo, lr: 1.0e-2}
  - {algo: ppo, net: [16, 16]}
  - {algo: ppo, net: [256, 256, 256]}
  - {algo: ppo, n_epochs: 2, n_steps: 256, batch_size: 512}
  - {algo: dqn, lr: 1.0e-4, explore_steps: 30000}
