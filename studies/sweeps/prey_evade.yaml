# Table II with the harder prey (prey_policy: evade, see PredatorPrey): each cell fine-tunes the shipped model of
# its team size and method (trained against the default fleeing prey) for 600k steps, the same for both methods.
#   python train.py --sweep studies/sweeps/prey_evade.yaml --workers 2
#   python evaluate.py --sweep runs/sweeps/prey_evade
name: prey_evade
methods: [macd, transfer]
seeds: [0]
pick_episodes: 300
defaults:
  env: predator_prey
  config: predator_prey_{method}.yaml
  env_kwargs: {prey_policy: evade}
  timesteps: 600000
cells:
  - name: pp3v1_evade
    team: 3v1
    init_from: models/predator_prey_3v1_{method}.zip
  - name: pp5v2_evade
    team: 5v2
    init_from: models/predator_prey_5v2_{method}.zip
  - name: pp7v2_evade
    team: 7v2
    init_from: models/predator_prey_7v2_{method}.zip
  - name: pp7v4_evade
    team: 7v4
    init_from: models/predator_prey_7v4_{method}.zip
