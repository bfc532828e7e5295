# Navigation N=6 MACD-RL, the filter's stage again (issue "the filter must filter": >= 95% success and <= 20 steps
# with visibly fewer edges). The shipped model's stage 3 held the expected kept fraction at 0.6 with a Lagrange
# multiplier: 100% / 21.22 steps, kept 0.58. In the trade-off study (benchmarks/RESULTS.md, "The filter's
# trade-off", nav6) the monotone f without a budget kept as few edges (0.56) in fewer steps (19.69 against 21.97 and
# 22.28 with budgets of 0.5 and 0.4). This cell is that setting for 1M steps, from the same pre-filter stage-2
# model as the shipped stage 3, with today's fine-tune config; the model by the checkpoint rule (300 validation
# episodes). TRANSFER's recipe does not change (the shipped TRANSFER model had the same stage without a filter).
#   python train.py --sweep studies/sweeps/n6_filter.yaml --workers 1
#   python tools/pick.py runs/sweeps/n6_filter/stage3_nobudget_macd_s0 <name> --stages <stages 1-2 train.json>
name: n6_filter
methods: [macd]
seeds: [0]
pick_episodes: 300
defaults:
  env: navigation
  team: 6
  config: navigation_{method}_finetune.yaml
  init_from: studies/records/filter/start/navigation_n6_{method}.zip
  timesteps: 1000000
  table: false
cells:
  - name: stage3_nobudget
    algo_kwargs: {target_kept_fraction: null}
