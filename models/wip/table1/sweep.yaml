name: table1
methods:
- macd
- transfer
seeds:
- 0
pick_episodes: 300
defaults:
  env: navigation
  config: navigation_{method}_finetune.yaml
  algo_kwargs:
    target_kept_fraction: 0.4
  timesteps: 3000000
cells:
- name: nav15
  team: 15
  init_from: models/wip/n6_r2/navigation_n6_{method}.zip
- name: nav20
  team: 20
  init_from: nav15
- name: nav29
  team: 29
  init_from: nav20
