# Student populations of the continuous Lunar-Lander (`LunarFamily(continuous=True)`, whose
# default population this is; `--population continuous` names it explicitly). Missing keys
# take configs/lunar/family.yaml's settings. Not yet calibrated on this domain.
# Training students: SAC and PPO of different sizes, learning rates and pre-training amounts.
train:
  - {algo: ppo}                          # 64x64, lr 3e-4
  - {algo: ppo, net: [128, 128]}
  - {algo: ppo, pretrain: 50000}
  - {algo: sac}                          # 256x256, lr 7.3e-4
  - {algo: sac, net: [128, 128], lr: 3.0e-4}
# Held-out students: an algorithm never seen in training (TD3) and a size and a learning rate
# outside the training range.
heldout:
  - {algo: td3}
  - {algo: ppo, net: [32, 32]}
  - {algo: sac, lr: 1.5e-3}
  - {algo: sac, net: [64, 64]}
