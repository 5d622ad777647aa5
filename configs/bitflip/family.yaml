# Bit-Flipping's calibrated settings (docs/results.md, "Bit-Flipping calibration"); every
# generic layer of utsd reads them through `BitFlipFamily().defaults()`, and a config or a
# flag overrides them.

# The teacher MDP: B = 5,000 student steps per environment and H = 12 environments (paper
# §"Bit-Flipping Domain"); competent when every validation score is >= 1 - epsilon.
mdp:
  budget: 5000
  horizon: 12
  epsilon: 0.05
  eval_episodes: 100

# Student settings per algorithm; a student spec's own keys override them.
students:
  ppo: {net: [64, 64], lr: 1.0e-3, n_envs: 8, n_steps: 64, batch_size: 128, n_epochs: 10}
  dqn: {net: [64, 64], lr: 1.0e-3, n_envs: 1, train_freq: 1, target_update_interval: 250,
        learning_starts: 100, explore_steps: 6000, exploration_final_eps: 0.05}
  a2c: {net: [64, 64], lr: 1.0e-3, n_envs: 8}

# Reference policies of the QD validation set (SPEC@STEPS): novice to competent PPO and DQN
# students (docs/architecture.md, "QD validation set").
references: ["ppo@0", "ppo@4000", "ppo@16000", "dqn@2000", "dqn@8000"]

# The default validation set (`--validation default`): the K = 6 QD set θ = 1, 2, 5, 8, 10, 12,
# built with the difficulty measure so that it keeps the hardest task (docs/results.md, "QD
# validation set"):
#   utsd validation-set --domain bitflip --difficulty --out configs/bitflip/validation
# `--validation all` (every m, the test set's θ) is the ablation beside it.
validation: validation/validation_set.json
# The QD builder adds the difficulty measure (the best reference score on θ) on this domain:
# without it m = 10, 11 and 12 share one behaviour cell and the set loses m = 11 and 12.
qd: {difficulty: true}

# The fixed-best teacher's sequence: the best of 51 candidate fixed sequences on the training
# population (3 students of every member, validation `all`, the mdp settings above), found by
#   utsd fixed-search --domain bitflip --validation all --seeds 3 \
#     --out results/fixed-search-bitflip/fixed_search.json
# mean teacher-MDP return -2.66, mean length 5.2 environments, every student competent, mean
# final test score 0.997 (runner-up 3, 6, 9, 12: -2.71, 5.27; record in results/).
fixed_best: [2, 5, 8, 11, 12]

# The paper's sequence lengths (Table/Figure 4), printed beside ours by `utsd report`.
paper:
  meta: "9.08 ± 0.13"
  human: "12"
  dr: "12 (never shorter)"
  minimax: "12 (never shorter)"
  paired: "12 (never shorter)"
  plr: "12 (never shorter)"
  accel: "12 (never shorter)"
