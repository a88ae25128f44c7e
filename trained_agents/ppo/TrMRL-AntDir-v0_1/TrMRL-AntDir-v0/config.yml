batch_size: 400
clip_range: 0.2
gae_lambda: 0.8
gamma: 0.92
learning_rate: 0.0003
n_envs: 8
n_epochs: 10
n_steps: 400
n_timesteps: 2000000.0
normalize: dict(norm_obs=True, norm_reward=True, norm_obs_keys=['transitions'])
policy: TrMRLPolicy
policy_kwargs: dict(preset='cpu', init_std=0.5, value_function='shared', output_weights_scale=0.01)
