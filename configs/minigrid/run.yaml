# One 50-maze training sequence on the Minigrid maze domain (paper §"Minigrid Domain"); the
# settings not given here come from configs/minigrid/family.yaml.
domain: minigrid
teacher: human
student: ppo
seed: 0
mdp:
  budget: 4096        # student steps per maze (B)
  horizon: 50         # H: the paper's 50-maze sequences
  epsilon: 0.1        # competent when every validation score >= 1 - epsilon
  eval_episodes: 1    # deterministic mazes and greedy students: one episode per maze
