# Paper settings for Bit-Flipping (Li & Varakantham 2024): H = 12 environments, 5k steps each.
domain: bitflip
domain_options:
  n_bits: 12
teacher: human
student: ppo          # the family's calibrated PPO defaults (docs/results.md)
seed: 0
mdp:
  budget: 5000        # student steps per environment (B)
  horizon: 12         # H
  epsilon: 0.05       # competent when every validation score >= 1 - epsilon
  eval_episodes: 100  # fixed greedy episodes per validation / test env
  eval_seed: 12345
