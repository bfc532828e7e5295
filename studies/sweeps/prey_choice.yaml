# Which prey makes communication matter (the Table II issue, item 3): the current design's learner, from scratch with
# the package's predator-prey configs, at the smallest and a crowded team, against the default fleeing prey and the
# documented harder "evade" prey, for TRANSFER (attention over every predator in range) and "none" (the same network
# with self-loops only). Chosen on the validation evaluations of these cells (best_model.json / sweep_cell.json:
# 300 validation episodes), before any Table II cell is computed: the prey on which "none" needs clearly more steps
# than TRANSFER (Welch 5%) in both teams, the default prey if both do. MACD-RL is left out on purpose: the prey is
# chosen on the baseline and the ablation, so that the choice cannot favour the filter.
#   python train.py --sweep studies/sweeps/prey_choice.yaml --workers 2
#   python studies/prey_choice.py --score        # the rule on 300 validation episodes per cell (RESULTS "prey_choice")
name: prey_choice
methods: [transfer, none]
seeds: [0]
pick_episodes: 300
defaults:
  env: predator_prey
  config: predator_prey_{method}.yaml
  timesteps: 600000
cells:
  - name: pp3v1_flee
    team: 3v1
  - name: pp3v1_evade
    team: 3v1
    env_kwargs: {prey_policy: evade}
  - name: pp7v2_flee
    team: 7v2
  - name: pp7v2_evade
    team: 7v2
    env_kwargs: {prey_policy: evade}
