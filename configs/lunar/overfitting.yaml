# Lunar-Lander: does training past competence lower the test score? (paper §"Lunar-Lander
# Domain", Figures 7 and 8: "as the student's learning amount increases, its generalization
# performance decreases ... [stopping at validation competence prevents] overfitting".)
#
# Every run trains the whole H = 12 environments (300k steps) instead of stopping when the
# student is first competent on the validation set (stop_at_competence: false), and records the
# test score at that first competent state and after all 12 (track_test: final measures the test
# set exactly there). `utsd report` pairs the two per run (section "Training past competence").
#
#   utsd compare --config configs/lunar/overfitting.yaml --workers 1 --out results/overfitting-lunar --resume
#
# Students: the three PPO members of the training population that the human sequence made
# competent in calibration (results/calibrate-lunar) plus PPO at lr 2e-4 (competent in 7);
# five seeds; teachers: the human sequence and DR. The validation set is the 3 x 2 grid that
# calibration used (the family's default when this was written), listed so that a later default
# does not change a resumed record.
domain: lunar
teachers: [human, dr]
students:
  - {algo: ppo}
  - {algo: ppo, net: [128, 128]}
  - {algo: ppo, pretrain: 50000}
  - {algo: ppo, lr: 2.0e-4}
seeds: 5
student_backend: batched
lockstep_runs: 5
validation:
  - [11.333333333333334, 2.25]
  - [11.333333333333334, 4.75]
  - [14.0, 2.25]
  - [14.0, 4.75]
  - [16.666666666666668, 2.25]
  - [16.666666666666668, 4.75]
mdp:
  track_test: final
  stop_at_competence: false
