# Issue 23's open question, at the chain's budget: do the first design's 4 observation slots stop below the entity
# sets once they get as many steps? design_n15_alone gave each change 20 minutes, where 4 slots (about 4x the
# env-steps/s) led: per-agent credit MACD-RL 68%, TRANSFER 46% best validation success. The Table I chain's N=15 cell
# (entity sets, per-agent credit) ran 4M steps. This is that cell with the 4 slots: the same config, budget,
# filter (no kept-fraction target) and checkpoint rule as studies/sweeps/table1_current.yaml's nav15, per-agent credit, warm-started
# from the shipped first-design N=6 model of each method (4 slots; its team critic starts fresh), for both methods.
# A study: it chooses the observation, not a shipped model.
#   python train.py --sweep studies/sweeps/slots_n15_long.yaml --workers 2 --threads 1     # resume: the same command
#   python evaluate.py --sweep runs/sweeps/slots_n15_long --seed 500000                  # validation seeds
name: slots_n15_long
methods: [macd, transfer]
seeds: [0]
pick_episodes: 300
defaults:
  env: navigation
  config: navigation_{method}_finetune.yaml
  eval_freq: 100000
  checkpoint_freq: 100000
cells:
  - name: slots4_nav15
    team: 15
    table: false
    env_kwargs: {k_agents: 4, k_landmarks: 4}
    policy_kwargs: {obs_layout: null}
    init_from: models/navigation_n6_{method}.zip
    timesteps: 4000000
