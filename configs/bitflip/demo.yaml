# `utsd demo`: a small meta-teacher trained here, then it, the human sequence and Domain
# Randomization teach two students it never saw (an algorithm it never trained with, A2C, and
# a network size it never saw). `--train-episodes` and `--seeds` override train.episodes and
# seeds.
domain: bitflip
teachers: [human, dr, meta]
students:
  - {algo: a2c}
  - {algo: ppo, net: [128, 128]}
seeds: 1
validation: all
# The meta-teacher trains on the training population's PPO students (populations/ppo.yaml;
# DQN students train ~3x slower), taught 16 at a time in lockstep by the population-batched
# backend (docs/results.md, "Performance"). One training process: with a budget this small,
# four rounds of one 16-student batch learned better here than splitting each round between
# two workers (docs/results.md, "`utsd demo`").
population: ppo
train:
  episodes: 96
  checkpoint_every: 16
  student_backend: batched
  batch_students: 16
  workers: 1
