domain: bitflip
domain_options: {}
mdp: {}
validation: default
population: null
seed: 100
seeding: 2
teachers:
- human
- dr
- direct
- random
random_sequences: 3
seeds: 3
workers: 1
student_backend: auto
