# Table I beyond N=6: navigation N = 15, 20, 29 for MACD-RL and TRANSFER, a chain from the shipped N=6 models
# (the same config, budget and checkpoint rule for both methods). MACD-RL holds the kept fraction of in-range
# edges at 0.4 here, the filter's default at N >= 15 (benchmarks/RESULTS.md, "The filter's trade-off"); the N=6
# fine-tune config holds 0.6. The fine-tune configs train both methods with 4 PPO epochs per rollout (RESULTS.md,
# "The recipe"), and MACD-RL with the beta-VAE and detach_kl; the N=15 cells ran their first 1.25M (MACD-RL) and
# 1.75M (TRANSFER) steps with 10 epochs and, for MACD-RL, the paper's VAE loss, and continue from there.
#   python train.py --sweep sb3_macd/sweeps/table1.yaml --workers 2      # resume: the same command
#   python evaluate.py --sweep runs/sweeps/table1
name: table1
methods: [macd, transfer]
seeds: [0]
pick_episodes: 300
defaults:
  env: navigation
  config: navigation_{method}_finetune.yaml
  algo_kwargs: {target_kept_fraction: 0.4}
  timesteps: 3000000
cells:
  - name: nav15
    team: 15
    init_from: models/navigation_n6_{method}.zip
  - name: nav20
    team: 20
    init_from: nav15
  - name: nav29
    team: 29
    init_from: nav20
