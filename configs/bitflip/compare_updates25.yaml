# Protocol cost (the scale issue): the headline's meta-teacher and single-task ablation trained
# with a quarter of their SAC gradient steps (updates_per_episode 25 instead of 100) on the
# headline's protocol (configs/bitflip/compare_headline.yaml: same held-out students, seeds,
# MDP, QD validation set, teacher training and held-out backends), so that their runs pair with
# the headline's teachers seed by seed (one process per teacher, `--only meta` and `--only
# single-task`, may work on the comparison side by side):
#
#   utsd compare --config configs/bitflip/compare_updates25.yaml --workers 1 --out results/compare-bitflip-updates25
#   python benchmarks/paired_across.py results/compare-bitflip-updates25:meta=meta-updates25 \
#       results/compare-bitflip-headline:meta
#   python benchmarks/paired_across.py results/compare-bitflip-updates25:single-task=single-task-updates25 \
#       results/compare-bitflip-headline:single-task
#
# and --resume after an interruption. Why: one first training round of the meta-teacher (16
# teacher episodes) took 84.3 s of CPU with 100 updates per episode and 58.3 s with 25
# (`python benchmarks/round_cost.py`, results/protocol-cost-bitflip/); the single-task teacher
# takes as many SAC updates (without the encoder). The lever is kept only if the runs stay
# within the headline teachers' seed-to-seed spread (paired differences in length and final
# test score).
domain: bitflip
teachers: [meta, single-task]
teacher_options:
  meta: {updates_per_episode: 25}
  single-task: {updates_per_episode: 25}
students: heldout
seeds: 5
mdp:
  budget: 5000
  horizon: 12
  epsilon: 0.05
  eval_episodes: 100
  step_cost: 0.2
validation: default
student_backend: auto
lockstep_runs: 5
train:
  episodes: 320
  checkpoint_every: 16
  student_backend: batched
  batch_students: 16
  workers: 1
