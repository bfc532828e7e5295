# studies/design_n15: navigation N=15 from scratch, 15 minutes; cell 'sets_agent_sum_transfer': the current design with the agents' clipped objectives summed, not averaged (a test of the shared-trunk suspicion)
env: navigation
env_kwargs:
  n_agents: 15
method: transfer
seed: 0
n_envs: 32
total_timesteps: 6000000
policy_kwargs:
  hidden_dim: 64
  cognition_dim: 16
  n_heads: 4
  n_hops: 2
  tau: 1.0
  critic: agent
algo_kwargs:
  n_steps: 128
  batch_size: 1024
  n_epochs: 4
  learning_rate: lin_1.0e-3
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  cd_coef: 0.05
  agent_objective: sum
eval_freq: 100000
eval_episodes: 50
checkpoint_freq: 250000
curriculum: null
curriculum_threshold: 0.8
normalize_reward: true
success_bonus: 10.0
torch_threads: 1
max_minutes: 15
