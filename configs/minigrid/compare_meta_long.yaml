# The meta-teacher of the full Minigrid protocol (configs/minigrid/compare_full.yaml) trained
# on to 320 episodes, Bit-Flipping's protocol length, instead of 64: does a longer-trained
# meta-teacher design better maze sequences for the same held-out students? Same students,
# seeds, MDP and validation set as the full protocol, so its runs pair with the full
# protocol's student by student. Each 64-episode training is continued, one per seed
# k = 0..4. The record keeps only policy-only checkpoints (utsd compact: no replay buffer, no
# optimizer state), so the full checkpoint at episode 64 is regenerated first, from the
# training's recorded config (a training directory with a config and no checkpoint starts
# again from episode 0 on --resume; the same config and seed give the same checkpoint, as a
# small Bit-Flipping training redone this way did, byte for byte), then trained on:
#
#   mkdir -p results/minigrid-meta-long/seed$k
#   cp results/compare-minigrid-full/train/meta/seed$k/{.utsd-run.json,config.yaml} \
#       results/minigrid-meta-long/seed$k/
#   utsd train-teacher --out results/minigrid-meta-long/seed$k --resume --workers 1
#   utsd train-teacher --out results/minigrid-meta-long/seed$k --resume --episodes 320 --workers 1
#
# (the first call redoes episodes 0-64, about as long as the record's own training; the second
# continues its counters, seeds and replay buffer from episode 64), then
#
#   utsd compare --config configs/minigrid/compare_meta_long.yaml --workers 2 --out results/compare-minigrid-meta-long
#   python benchmarks/paired_across.py results/compare-minigrid-meta-long:meta=meta-320 \
#       results/compare-minigrid-full:meta results/compare-minigrid-full:human \
#       results/compare-minigrid-full:dr results/compare-minigrid-full:single-task
#
# and --resume after an interruption (train-teacher --resume continues a training from its
# last checkpoint). Cost: 64 regenerated and 256 more episodes per seed, 4 + 16 rounds of 16
# episodes (each about 5-8 min on one core of the 2-core machine), so about 9 CPU-hours for the
# five seeds (7 of them for the 256 new episodes), plus 20 held-out runs.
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
