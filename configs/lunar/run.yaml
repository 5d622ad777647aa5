# Paper settings for Lunar-Lander (Li & Varakantham 2024): H = 12 environments, 25k steps each.
# `utsd run --config configs/lunar/run.yaml`; add `--domain-opt continuous=true` (or
# `domain_options: {continuous: true}`) and a continuous student (sac, ppo, td3) for the
# continuous mode.
domain: lunar
domain_options:
  continuous: false
teacher: human
student: ppo          # configs/lunar/family.yaml's PPO
seed: 0
mdp:
  budget: 25000       # student steps per environment (B)
  horizon: 12         # H
  epsilon: 0.1        # competent when every validation score >= 1 - epsilon
  eval_episodes: 20   # fixed greedy episodes per validation / test env
  eval_seed: 12345
