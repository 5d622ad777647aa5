# The PPO members of configs/bitflip/populations/default.yaml, with the same held-out students.
# The meta-teacher runs in docs/results.md were trained on these four students (the batched
# backend then trained PPO only); `--population ppo` reproduces them exactly.
train:
  - {algo: ppo}                          # 64x64, lr 1e-3
  - {algo: ppo, net: [32, 32]}
  - {algo: ppo, lr: 5.0e-4}
  - {algo: ppo, pretrain: 5000}
heldout:
  - {algo: a2c}
  - {algo: ppo, net: [128, 128]}
  - {algo: ppo, lr: 2.0e-3, pretrain: 10000}
  - {algo: dqn, net: [32, 32]}
