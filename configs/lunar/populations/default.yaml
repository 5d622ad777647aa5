# Student populations of the discrete Lunar-Lander (`LunarFamily()`; paper §"Meta-teacher
# Training"). Each entry is a student spec; missing keys take configs/lunar/family.yaml's
# settings. `weight` is the sampling weight. The continuous mode (`continuous: true`) uses
# continuous.yaml as its default population instead: DQN and A2C need the discrete actions.
# Not yet calibrated on this domain (the spread of learning speed across members is a guess).
# Training students: PPO and DQN of different sizes, learning rates and pre-training amounts.
# DQN takes one gradient step per env step and trains several times slower per sequence.
train:
  - {algo: ppo}                          # 64x64, lr 3e-4
  - {algo: ppo, net: [128, 128]}
  - {algo: ppo, lr: 1.0e-4}
  - {algo: ppo, pretrain: 50000}
  - {algo: dqn, weight: 0.5}             # 256x256, lr 6.3e-4
  - {algo: dqn, net: [128, 128], lr: 1.0e-3, weight: 0.5}
# Held-out students for transfer: an algorithm never seen in training (A2C) and a size and a
# learning rate outside the training range.
heldout:
  - {algo: a2c}
  - {algo: ppo, net: [32, 32]}
  - {algo: ppo, lr: 1.0e-3}
  - {algo: dqn, net: [64, 64]}
