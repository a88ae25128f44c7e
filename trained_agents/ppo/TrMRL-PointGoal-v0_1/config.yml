algo: ppo
env_id: TrMRL-PointGoal-v0
hyperparams:
  batch_size: 160
  gae_lambda: 0.95
  gamma: 0.95
  learning_rate: 0.0003
  n_envs: 8
  n_epochs: 10
  n_steps: 80
  n_timesteps: 200000.0
  policy: TrMRLPolicy
  policy_kwargs: dict(preset='cpu', init_std=0.5, value_function='shared')
method: trmrl
n_timesteps: 200000
seed: 0
