# Why does navigation N=15 stall? (issue "Table I"). The Table I chain's N=15 cells (table1.yaml) stay at 10-20%
# validation success over their first 2M steps, MACD-RL and TRANSFER alike. Each cell here changes one thing
# against the chain's TRANSFER cell (the same start models/wip/n6_r2, config, seed and 3M-step schedule) and
# stops after 12 minutes; compare its evaluations.jsonl with runs/sweeps/table1/nav15_transfer_s0's at the same
# timesteps (python studies/n15_probe.py).
#   python train.py --sweep studies/sweeps/n15_probe.yaml --workers 2
name: n15_probe
methods: [transfer]
seeds: [0]
pick_episodes: 50
defaults:
  env: navigation
  team: 15
  config: navigation_{method}_finetune.yaml
  init_from: models/wip/n6_r2/navigation_n6_{method}.zip
  timesteps: 3000000                 # the chain's schedule; the run ends after 12 minutes
  max_minutes: 12
  table: false
cells:
  - name: ratio_agent                # clip each agent's probability ratio, not the team's (a product of 15)
    algo_kwargs: {ratio_mode: agent}
  - name: cov                        # a training-only bonus of 0.5 x the fraction of landmarks covered, each step
    coverage_bonus: 0.5              # (the success bonus needs all 15 covered at once)
  - name: ep10                       # 10 PPO epochs per rollout, as the shipped N=6 models' fine-tuning (the first
    algo_kwargs: {n_epochs: 10}      # chain, from those models, learns N=15 three times as fast)
  - name: ent0                       # no entropy bonus: the start model's policy is twice as random per agent
    algo_kwargs: {ent_coef: 0.0}     # (0.6 nats) as the shipped one's (0.35), and a success needs all 15 at once
