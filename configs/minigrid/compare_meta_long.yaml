# The meta-teacher of the full Minigrid protocol (configs/minigrid/compare_full.yaml) trained
# on to 320 episodes, Bit-Flipping's protocol length, instead of 64: does a longer-trained
# meta-teacher design better maze sequences for the same held-out students? Same students,
# seeds, MDP and validation set as the full protocol, so its runs pair with the full
# protocol's student by student. Each 64-episode training (kept with its full checkpoint) is
# copied and continued, one per seed k = 0..4:
#
#   cp -r results/compare-minigrid-full/train/meta/seed$k results/minigrid-meta-long/seed$k
#   utsd train-teacher --out results/minigrid-meta-long/seed$k --resume --episodes 320 --workers 1
#
# (the same training's counters, seeds and replay buffer continue from episode 64), then
#
#   utsd compare --config configs/minigrid/compare_meta_long.yaml --workers 2 --out results/compare-minigrid-meta-long
#   python benchmarks/paired_across.py results/compare-minigrid-meta-long:meta=meta-320 \
#       results/compare-minigrid-full:meta results/compare-minigrid-full:human \
#       results/compare-minigrid-full:dr results/compare-minigrid-full:single-task
#
# and --resume after an interruption (train-teacher --resume continues a training from its
# last checkpoint). Cost: 256 more episodes per seed, 16 rounds of 16 episodes (each about
# 5-8 min on one core of the 2-core machine), so about 7 CPU-hours for the five seeds, plus 20
# held-out runs.
domain: minigrid
teachers: [meta]
teacher_checkpoints:
  meta: results/minigrid-meta-long/seed{seed}
students: heldout
seeds: 5
mdp:
  budget: 4096
  horizon: 50
  epsilon: 0.1
  eval_episodes: 1
  step_cost: 0.2
validation: default
student_backend: auto
