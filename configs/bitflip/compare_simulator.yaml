# The student simulator's Bit-Flipping protocol (issue "cheap teacher training"): the headline's
# meta-teacher and single-task ablation, pretrained on 640 episodes of simulated students, then
# fine-tuned on 16 episodes of real ones, measured on the headline's held-out students and seeds
# (configs/bitflip/compare_headline.yaml: same MDP, QD validation set, held-out backends, and
# seeding scheme 1, the headline's, so that student i of seed k is the same student in both),
# so that their runs pair with the headline's teachers seed by seed:
#
#   utsd simulator collect --domain bitflip --out results/simulator-bitflip/collect --seeds 3 --seed 100
#   utsd simulator fit --domain bitflip --from results/simulator-bitflip/collect --out results/simulator-bitflip/sim
#   utsd compare --config configs/bitflip/compare_simulator.yaml --workers 2 --out results/compare-bitflip-simulator
#   python benchmarks/paired_across.py results/compare-bitflip-simulator:meta=meta-sim \
#       results/compare-bitflip-headline:meta results/compare-bitflip-headline:human
#
# and --resume after an interruption. SAC takes 25 gradient steps per episode (the headline 100):
# with 100, a simulated episode costs ~1.4 CPU-s, nearly all of it gradient steps
# (benchmarks/simulator_speed.py times the simulated students alone). Real student-environments
# consumed: the collection's (the simulator's data, shared by both teachers and all seeds) plus
# the 16 real episodes of each training (metrics.jsonl, real_student_environments).
domain: bitflip
teachers: [meta, single-task]
teacher_options:
  meta: {updates_per_episode: 25}
  single-task: {updates_per_episode: 25}
students: heldout
seeds: 5
seeding: 1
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
  episodes: 656
  sim_episodes: 640
  simulator: results/simulator-bitflip/sim
  checkpoint_every: 64
  student_backend: batched
  batch_students: 16
  workers: 1
