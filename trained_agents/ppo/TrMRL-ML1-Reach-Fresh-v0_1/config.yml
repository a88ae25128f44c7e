algo: ppo
env_id: TrMRL-ML1-Reach-Fresh-v0
hyperparams:
  batch_size: 500
  clip_range: 0.2
  gae_lambda: 0.95
  gamma: 0.9
  learning_rate: 0.0003
  monitor_kwargs: dict(info_keywords=('is_success',))
  n_envs: 4
  n_epochs: 10
  n_steps: 5000
  n_timesteps: 2000000.0
  normalize: dict(norm_obs=True, norm_reward=True, norm_obs_keys=['transitions'])
  policy: TrMRLPolicy
  policy_kwargs: dict(preset='paper_metaworld', init_std=1.0, output_weights_scale=0.01)
method: trmrl
n_timesteps: 2000000
point: 741f4e1657f4
seed: 0
