# Lunar-Lander's settings (src/utsd/domains/lunar.py, module docstring); every generic layer of
# utsd reads them through `LunarFamily().defaults()`, and a config or a flag overrides them.
#
# θ = (MEP, SEP) are gymnasium's MAIN_ENGINE_POWER and SIDE_ENGINE_POWER in their own units
# (stock 13 and 0.6): teacher range [10, 18] x [1, 6], test set 20 θ uniform over [8, 22] x [0, 8]
# (test_set.json, seed 2024). The literal SEP unit is the natural reading of the paper and learns
# faster; measured by the issue's author (tuned SB3 PPO below, θ uniform over the teacher range,
# 20 test θ): literal SEP ~17% landings after 319k steps and ~85% after 958k, SEP/10 ~1% and ~62%,
# SEP = 0 nearly unsolvable. So within the paper's 12 x 25k = 300k steps a student lands rarely:
# the score (clipped return between -200 and 200) still tells a teacher how close it gets.

# The teacher MDP: B = 25,000 student steps per environment and H = 12 (paper §"Lunar-Lander
# Domain"); competent when every validation score is >= 1 - epsilon (0.9: a mean return of 160,
# out of reach without landing on nearly every episode). 20 greedy episodes per validation and
# test θ: episodes last up to 1000 steps, so one measurement of 6 validation + 20 test θ is 520
# episodes (up to 520k env steps for a student that hovers to the time limit); 20 episodes keep
# the per-θ success rate at a 0.05 resolution.
mdp:
  budget: 25000
  horizon: 12
  epsilon: 0.1
  eval_episodes: 20

# Student settings per algorithm (rl-baselines3-zoo's LunarLander settings, adapted to 25k-step
# tasks; schedules replaced by constants). PPO as measured by the issue's author: 8 envs x 256
# steps = 2,048 steps per update, ~12 updates per environment, gamma 0.999. The same PPO serves
# both action modes; DQN and A2C are discrete only, SAC and TD3 continuous only. DQN's
# gradient_steps is the zoo's -1 (one gradient step per env step collected) written out for its
# one env and train_freq 4, which the batched backend needs; the training population's DQN
# members set gradient_steps 1 instead (populations/default.yaml says why).
students:
  ppo: {net: [64, 64], lr: 3.0e-4, n_envs: 8, n_steps: 256, batch_size: 64, n_epochs: 4,
        gamma: 0.999, gae_lambda: 0.98, ent_coef: 0.01}
  dqn: {net: [256, 256], lr: 6.3e-4, n_envs: 1, batch_size: 128, buffer_size: 50000,
        learning_starts: 1000, gamma: 0.99, target_update_interval: 250, train_freq: 4,
        gradient_steps: 4, explore_steps: 25000, exploration_final_eps: 0.1}
  a2c: {net: [64, 64], lr: 8.3e-4, n_envs: 8, n_steps: 5, gamma: 0.995, ent_coef: 1.0e-5}
  sac: {net: [256, 256], lr: 7.3e-4, n_envs: 1, batch_size: 256, buffer_size: 300000,
        learning_starts: 5000, gamma: 0.99, tau: 0.01, train_freq: 1, gradient_steps: 1}
  # SB3's TD3 explores through action noise, which a spec cannot set (it is an object), so this
  # TD3 explores only during its random learning_starts steps and by its policy's drift.
  td3: {net: [256, 256], lr: 1.0e-3, n_envs: 1, batch_size: 256, buffer_size: 300000,
        learning_starts: 10000, gamma: 0.98, train_freq: 1, gradient_steps: 1}

# Reference policies of the QD validation set (SPEC@STEPS): PPO, which runs in both action
# modes, from untrained to the paper's whole sequence (12 x 25k) and beyond.
references: ["ppo@0", "ppo@50000", "ppo@150000", "ppo@300000"]

# The paper's sequence lengths (§"Lunar-Lander Domain"): the meta-teacher shortens the sequence
# to 10.38 ± 0.11; DR, PAIRED, PLR and ACCEL never go below 12.
paper:
  meta: "10.38 ± 0.11"
  human: "12"
  dr: "12 (never shorter)"
  paired: "12 (never shorter)"
  plr: "12 (never shorter)"
  accel: "12 (never shorter)"

# The C heap of a training process (src/utsd/runtime/memory.py): glibc mmaps every block of 64 KiB
# and more instead of keeping it in its heap between the Box2D environments' small blocks.
# `python benchmarks/training_memory.py --repeats 2` (2026-12-25): 0.93x the process time and
# 0.95x the peak of glibc's own threshold, the same training. A domain without this key keeps
# glibc's own threshold: on Bit-Flipping the same setting cost a PAIRED round 1.56x the process
# time (docs/results.md, "Performance"); Minigrid's is not measured.
heap:
  mmap_threshold: 65536
