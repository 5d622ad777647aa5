# The full Minigrid protocol (paper §"Minigrid Domain", Figure 9): every teacher designs a
# sequence of up to 50 mazes for each held-out student (configs/minigrid/populations/default.yaml),
# stopping early once the student is competent on the validation set (the paper's rule), five
# seeds; every learning teacher (Minimax, PAIRED, single-task, meta) is trained here, per seed,
# on the training population (one lockstep batch of 16 students at a time in one process, so
# two trainings run side by side on a 2-core machine):
#
#   utsd compare --config configs/minigrid/compare_full.yaml --workers 2 --out results/compare-minigrid-full
#
# and, after an interruption, the same command with --resume. It may be built in steps (the
# teachers that need no training first: `--teachers human,dr,direct,alp-gmm,plr,accel`, then
# the learning ones with --resume); finished trainings and runs are never redone.
domain: minigrid
teachers: [human, dr, direct, alp-gmm, plr, accel, minimax, paired, single-task, meta]
students: heldout
seeds: 5
mdp:
  budget: 4096        # student steps per maze (B)
  horizon: 50         # H: the paper's 50-maze sequences
  epsilon: 0.1        # competent when every validation score R/R* >= 0.9
  eval_episodes: 1    # deterministic mazes and greedy students: one episode per maze
  step_cost: 0.2      # reward cost per maze (only learning teachers see rewards)
# The QD validation set named in configs/minigrid/family.yaml (training mazes only, distinct
# from the 50 test mazes; docs/results.md, "Minigrid").
validation: default
# Held-out runs: PPO on the batched backend, A2C on SB3 (the batched backend trains PPO and DQN).
student_backend: auto
train:
  # 64 teacher episodes per learning teacher and seed (Bit-Flipping's protocol uses 320): a
  # Minigrid episode is up to 50 mazes of 4,096 steps, so 64 episodes are 13M student steps.
  # Cost on the 2-core machine: one profiled round of 16 meta-teacher episodes took 282 s
  # (`python benchmarks/profile_training_round.py --domain minigrid`), so about 20 minutes per
  # meta or single-task training; held-out runs took 50-180 s each with two workers (A2C on SB3
  # the slowest). The whole protocol is thus about 5 hours on 2 cores, above the 4-hour target.
  episodes: 64
  checkpoint_every: 16
  student_backend: batched
  batch_students: 16
  workers: 1
