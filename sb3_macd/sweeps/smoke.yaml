# A tiny sweep that exercises everything train.py --sweep does, in a few minutes on 2 cores (tests/test_sweeps.py):
# both scenarios, both methods, two seeds, and a warm start from another cell (nav4 waits for nav3).
#   python train.py --sweep sb3_macd/sweeps/smoke.yaml --workers 2
#   python evaluate.py --sweep runs/sweeps/smoke --episodes 20
name: smoke
methods: [macd, transfer]
seeds: [0, 1]
pick_episodes: 5
defaults:
  timesteps: 2048
  n_envs: 4
  eval_freq: 1024
  eval_episodes: 5
  checkpoint_freq: 1024
  policy_kwargs: {hidden_dim: 16, cognition_dim: 4, n_heads: 2, n_hops: 1}
  algo_kwargs: {n_steps: 64, batch_size: 128, n_epochs: 2}
cells:
  - name: nav3
    env: navigation
    team: 3
    env_kwargs: {max_steps: 25}
  - name: nav4
    env: navigation
    team: 4
    env_kwargs: {max_steps: 25}
    init_from: nav3
  - name: pp2v1
    env: predator_prey
    team: 2v1
    env_kwargs: {max_steps: 25}
