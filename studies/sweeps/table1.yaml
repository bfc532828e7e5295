# (Replaced in models/ by table1_shipped.yaml, the same chain from the shipped N=6 models, which did better at N=15;
# this chain's results are kept in benchmarks/paper/table1/from_n6_r2/.)
# Table I beyond N=6: navigation N = 15, 20, 29 for MACD-RL and TRANSFER, a chain from N=6 models trained with the
# recipe study's recipe (the same config, budget and checkpoint rule for both methods): models/wip/n6_r2/, stage 1
# the recipe cells ep4_lin1e3_6m / beta_lin1e3_6m (30 minutes at most), stage 2 navigation_<method>_finetune.yaml
# for 3.5M steps (models/wip/README.md). MACD-RL holds the kept fraction of in-range edges at 0.4 here, the
# filter's default at N >= 15 (benchmarks/RESULTS.md, "The filter's trade-off"); the N=6 start's fine-tune held
# 0.6 (the config then; it now has no budget at N=6). The fine-tune configs train both methods with 4 PPO epochs, and MACD-RL with the beta-VAE and detach_kl.
# (A first chain from the shipped N=6 models was stopped at N=15: MACD-RL's cognitions had collapsed there and did
# not recover with the beta-VAE; RESULTS.md, "Table I".)
# Budgets: 3M steps at N=15, 1.5M at N=20, 1M at N=29 (the same for both methods): what one 3-hour session's two
# cores finish after N=15 (about 1,000 / 750 / 500 env-steps per second at N = 15 / 20 / 29, two runs side by side).
#   python train.py --sweep studies/sweeps/table1.yaml --workers 2      # resume: the same command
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
    init_from: models/wip/n6_r2/navigation_n6_{method}.zip
  - name: nav20
    team: 20
    init_from: nav15
    timesteps: 1500000
  - name: nav29
    team: 29
    init_from: nav20
    timesteps: 1000000
