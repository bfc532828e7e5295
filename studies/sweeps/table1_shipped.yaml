# Table I beyond N=6, second chain: navigation N = 15, 20, 29 for MACD-RL and TRANSFER from the shipped N=6 models
# (models/navigation_n6_<method>.zip) instead of table1.yaml's models/wip/n6_r2. Everything else is table1.yaml's:
# navigation_<method>_finetune.yaml, the same budgets and checkpoint rule for both methods, MACD-RL holding the kept
# fraction of in-range edges at 0.4. Why: the start model mattered more than any recipe change at N=15
# (benchmarks/RESULTS.md, "Why N=15 stalls": 32.2% mean validation success over the first 1M steps from the shipped
# N=6 TRANSFER against 10.6% from n6_r2), and the re-shipped N=6 MACD-RL (the filter's stage with the beta-VAE)
# runs zero-shot at N=15 at 41% against the table1 chain's trained 28%.
#   python train.py --sweep studies/sweeps/table1_shipped.yaml --workers 2      # resume: the same command
#   python evaluate.py --sweep runs/sweeps/table1_shipped
name: table1_shipped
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
    timesteps: 1500000
  - name: nav29
    team: 29
    init_from: nav20
    timesteps: 1000000
