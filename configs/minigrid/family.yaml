# The Minigrid maze domain's settings (src/utsd/domains/maze.py); every generic layer of utsd
# reads them through `MazeFamily().defaults()`, and a config or a flag overrides them. The maze
# sets beside this file (maze_set.json: the teacher's mazes; test_mazes.json: held-out mazes)
# are rebuilt by `python -m utsd.domains.maze_set --seed 0 --out configs/minigrid/maze_set.json`.
# The budget and the student settings are first choices; the human and DR runs of the full
# comparison (configs/minigrid/compare_full.yaml) check them against the paper's premise (a good
# sequence of 50 mazes beats a random one and leaves room above it; docs/results.md, "Minigrid").

# The teacher MDP. The paper gives no per-maze budget: B = 4,096 student steps per maze (8 PPO
# rollouts of 8 envs x 64 steps; about 80 episodes of the 50-step limit), so a 50-maze sequence
# is 204,800 steps. H = 50 mazes (the paper's transfer sequences, Figure 9). Competent when
# every validation score R/R* >= 1 - epsilon (0.1 leaves room for a turn or two more than the
# optimum). The mazes and the students' greedy policies are deterministic, so every evaluation
# episode of a maze is the same: one episode per maze suffices.
mdp:
  budget: 4096
  horizon: 50
  epsilon: 0.1
  eval_episodes: 1

# Student settings per algorithm (3x3 view encoding, 31 inputs, 3 actions); a spec's own keys
# override them. Sparse reward: a small entropy bonus keeps PPO and A2C exploring.
students:
  ppo: {net: [64, 64], lr: 5.0e-4, n_envs: 8, n_steps: 64, batch_size: 128, n_epochs: 4,
        ent_coef: 0.01}
  dqn: {net: [64, 64], lr: 5.0e-4, n_envs: 1, train_freq: 4, target_update_interval: 1000,
        learning_starts: 500, buffer_size: 50000, explore_steps: 50000,
        exploration_final_eps: 0.05}
  a2c: {net: [64, 64], lr: 7.0e-4, n_envs: 8, ent_coef: 0.01}

# Reference policies of the QD validation set (SPEC@STEPS): novice to trained PPO students and a
# DQN student on Domain-Randomized mazes (docs/architecture.md, "QD validation set"). The PPO
# snapshots reach 200,000 steps so that long mazes, which weaker references all fail, still get
# a cell of their own (with ppo@40000 as the strongest, every maze of the set lay on the easier
# half; docs/results.md, "Minigrid").
references: ["ppo@0", "ppo@20000", "ppo@80000", "ppo@200000", "dqn@40000"]

# The default validation set (`--validation default`): K = 20 training mazes chosen by MAP-Elites
# over the references' behaviour, distinct from the 50 test mazes, built by
#   utsd validation-set --domain minigrid --out configs/minigrid/validation --size 20 \
#     --iterations 60 --episodes 1
# (the references above, seed 0; archive.png beside it pictures the archive). Its predictiveness of the test score: docs/results.md, "Minigrid".
validation: validation/validation_set.json

# The paper reports Minigrid results as rliable aggregates only (Figure 9: IQM and optimality
# gap over five runs, after 50-maze sequences); no sequence lengths.
paper:
  meta: "best IQM and optimality gap (Figure 9)"
  human: "below meta (Figure 9)"
  dr: "below meta (Figure 9)"
  plr: "below meta (Figure 9)"
  accel: "below meta (Figure 9)"
  paired: "below meta (Figure 9)"
  minimax: "below meta (Figure 9)"
