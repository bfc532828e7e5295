# The paper's Tables I and II as one sweep: navigation N = 6, 15, 20, 29 and predator-prey 3v1, 5v2, 7v2, 7v4,
# MACD-RL and TRANSFER each, with the same recipe, budget and checkpoint rule for both methods.
#   python train.py --sweep sb3_macd/sweeps/paper.yaml --workers 2            # one machine (resume: the same command)
#   python evaluate.py --sweep runs/sweeps/paper --plot runs/sweeps/paper/curves.png
# Each cell starts from the model its init_from cell chose (pick_episodes validation episodes; models/README.md).
# The predator-prey chain is the recipe of the shipped models/predator_prey_*; navigation N=6 is the shipped
# two-stage recipe (models/README.md) with today's filter from the start, so it needs no third stage, and with
# stage 1 as the recipe study left configs/navigation_<method>.yaml (4 epochs, learning rate 1e-3 decaying to 0 over
# 6M steps; MACD-RL: beta-VAE, detach_kl, a message budget; benchmarks/RESULTS.md, "The recipe"), which the shipped
# N=6 models predate
# (models/<name>.stage1.yaml); the larger teams warm-start from the next smaller one.
name: paper
methods: [macd, transfer]
seeds: [0]
pick_episodes: 300
cells:
  # Table I: cooperative navigation
  - name: nav6_stage1         # curriculum 3 -> 6 (stage 2 only is a table row: a stage of a chain)
    env: navigation
    config: navigation_{method}.yaml
    timesteps: 6000000
  - name: nav6
    env: navigation
    team: 6
    config: navigation_{method}_finetune.yaml
    init_from: nav6_stage1
    timesteps: 3500000
  - name: nav15
    env: navigation
    team: 15
    config: navigation_{method}_finetune.yaml
    algo_kwargs: {target_kept_fraction: 0.4}   # the filter's default at N >= 15 (N=6: no budget)
    init_from: nav6
    timesteps: 3000000
  - name: nav20
    env: navigation
    team: 20
    config: navigation_{method}_finetune.yaml
    algo_kwargs: {target_kept_fraction: 0.4}   # the filter's default at N >= 15 (N=6: no budget)
    init_from: nav15
    timesteps: 3000000
  - name: nav29
    env: navigation
    team: 29
    config: navigation_{method}_finetune.yaml
    algo_kwargs: {target_kept_fraction: 0.4}   # the filter's default at N >= 15 (N=6: no budget)
    init_from: nav20
    timesteps: 3000000
  # Table II: predator-prey (3v1 from scratch, then each team from the one before; 600k steps a cell)
  - name: pp3v1
    env: predator_prey
    team: 3v1
    config: predator_prey_{method}.yaml
    timesteps: 600000
  - name: pp5v2
    env: predator_prey
    team: 5v2
    config: predator_prey_{method}.yaml
    init_from: pp3v1
    timesteps: 600000
  - name: pp7v2
    env: predator_prey
    team: 7v2
    config: predator_prey_{method}.yaml
    init_from: pp5v2
    timesteps: 600000
  - name: pp7v4
    env: predator_prey
    team: 7v4
    config: predator_prey_{method}.yaml
    init_from: pp7v2
    timesteps: 600000
