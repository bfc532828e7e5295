# The faster recipe (issue "Table I"): navigation N=6 from scratch, curriculum 3 -> 6, judged by wall-clock
# minutes to 95% validation success at N=6 (50 episodes, every 100k steps), capped at 30 minutes of training.
# One recipe per cell, both methods side by side with one torch thread each (--workers 2), seed 0; each cell
# changes one thing against the one before it. The table: python studies/recipe.py (RESULTS.md "The recipe").
#   python train.py --sweep studies/sweeps/recipe_n6.yaml --workers 2      # resume: the same command
name: recipe_n6
methods: [macd, transfer]
seeds: [0]
pick_episodes: 100
defaults:
  env: navigation
  config: recipe_n6/navigation_{method}.yaml  # the stage-1 recipe before this study: 32 envs x 128 steps, minibatch 1024, 10 epochs
  timesteps: 20000000                # never reached: the run ends at 95% or after 30 minutes
  stop_success: 0.95
  max_minutes: 30
  table: false
cells:
  - name: base                       # the shipped recipe
  - name: ep4                        # 4 PPO epochs per rollout, as the paper's Algorithm 1
    algo_kwargs: {n_epochs: 4}
  - name: ep4_cov                    # ... and a training-only bonus of 0.5 x the fraction of landmarks covered, each
    algo_kwargs: {n_epochs: 4}       # step (the success bonus alone says nothing until all six are covered)
    coverage_bonus: 0.5
  - name: ep4_detach_msg             # MACD-RL: ep4 with the edges' gradient kept off the cognitions (their
    methods: [macd]                  # posteriors collapsed onto the prior in base and ep4, and the filter with them)
    algo_kwargs: {n_epochs: 4, target_kept_fraction: null, target_messages: 2.5}  # and a budget of 2.5 messages
    policy_kwargs: {detach_kl: true} # per agent, never binding at N=3 (at most 2 others in range)
  - name: ep4_detach_msg_beta        # ... and the VAE's prior term weighted 0.1 (a beta-VAE), so that encoding the
    methods: [macd]                  # observations pays
    algo_kwargs: {n_epochs: 4, target_kept_fraction: null, target_messages: 2.5, cd_kl_weight: 0.1}
    policy_kwargs: {detach_kl: true}
  - name: ep4_cur60                  # ... (no coverage bonus) moving on to N=6 at 60% success at N=3 instead of 80%
    algo_kwargs: {n_epochs: 4}
    curriculum_threshold: 0.6
  - name: ep4_roll64                 # ... (80%) with 64 envs x 64 steps and a minibatch of 2048
    methods: [transfer]              # (MACD-RL: on its fixed recipe, the cell below)
    n_envs: 64
    algo_kwargs: {n_epochs: 4, n_steps: 64, batch_size: 2048}
  - name: beta_roll64                # MACD-RL: ep4_detach_msg_beta with 64 envs x 64 steps and a minibatch of 2048
    methods: [macd]
    n_envs: 64
    algo_kwargs: {n_epochs: 4, n_steps: 64, batch_size: 2048, target_kept_fraction: null, target_messages: 2.5,
                  cd_kl_weight: 0.1}
    policy_kwargs: {detach_kl: true}
  - name: ep4_lin1e3                 # ... (32 x 128) with a learning rate from 1e-3 decaying linearly to 0 at 4M
    methods: [transfer]              # steps (about 30 minutes of ep4)
    algo_kwargs: {n_epochs: 4, learning_rate: lin_1.0e-3}
    timesteps: 4000000
  - name: beta_lin1e3                # MACD-RL: ep4_detach_msg_beta with that learning rate
    methods: [macd]
    algo_kwargs: {n_epochs: 4, learning_rate: lin_1.0e-3, target_kept_fraction: null, target_messages: 2.5,
                  cd_kl_weight: 0.1}
    policy_kwargs: {detach_kl: true}
    timesteps: 4000000
  - name: ep4_lin1e3_6m              # ... the same learning rate decaying to 0 at 6M steps instead of 4M (the 4M runs
    methods: [transfer]              # ended at 18 minutes, still learning)
    algo_kwargs: {n_epochs: 4, learning_rate: lin_1.0e-3}
    timesteps: 6000000
  - name: beta_lin1e3_6m             # MACD-RL: the same on its fixed recipe
    methods: [macd]
    algo_kwargs: {n_epochs: 4, learning_rate: lin_1.0e-3, target_kept_fraction: null, target_messages: 2.5,
                  cd_kl_weight: 0.1}
    policy_kwargs: {detach_kl: true}
    timesteps: 6000000
  - name: ep4_detach                 # MACD-RL: ep4 with detach_kl alone (stopped after 7 minutes for the cell above;
    methods: [macd]                  # resumes from its checkpoint)
    algo_kwargs: {n_epochs: 4}
    policy_kwargs: {detach_kl: true}
