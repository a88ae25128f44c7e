# Memoryless baseline: stock PPO MlpPolicy on the current state s_t only (CurrentTokenWrapper(state_only=True)).
# Same PPO settings and budgets as ppo.yml.


TrMRL-PointGoal-v0:
  n_envs: 8
  n_timesteps: !!float 2e5
  n_steps: 80
  batch_size: 160
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.95
  gae_lambda: 0.95
  policy: MlpPolicy
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper:
        state_only: true

TrMRL-HalfCheetahVel-v0:
  n_envs: 20
  n_timesteps: !!float 2e6
  n_steps: 400
  batch_size: 400
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.9
  gae_lambda: 0.8
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True)"
  policy: MlpPolicy
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper:
        state_only: true

TrMRL-HalfCheetahDir-v0:
  n_envs: 8
  n_timesteps: !!float 2e6
  n_steps: 400
  batch_size: 400
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.9
  gae_lambda: 0.8
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True)"
  policy: MlpPolicy
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper:
        state_only: true

TrMRL-AntDir-v0:
  n_envs: 8
  n_timesteps: !!float 2e6
  n_steps: 400
  batch_size: 400
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.92
  gae_lambda: 0.8
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True)"
  policy: MlpPolicy
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper:
        state_only: true

TrMRL-ML1-Reach-v0:
  n_envs: 4
  n_timesteps: !!float 5e6
  n_steps: 5000
  batch_size: 500
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.9
  gae_lambda: 0.95
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True)"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  policy: MlpPolicy
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper:
        state_only: true

# Fresh goals, one episode per trial (the id's defaults): as ppo.yml, 2 M steps
TrMRL-ML1-Reach-Fresh-v0:
  n_envs: 4
  n_timesteps: !!float 2e6
  n_steps: 5000
  batch_size: 500
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.9
  gae_lambda: 0.95
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True)"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  policy: MlpPolicy
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper:
        state_only: true

TrMRL-ML1-Push-v0:
  n_envs: 4
  n_timesteps: !!float 5e6
  n_steps: 5000
  batch_size: 500
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.9
  gae_lambda: 0.95
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True)"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  policy: MlpPolicy
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper:
        state_only: true

TrMRL-ML1-PickPlace-v0:
  n_envs: 4
  n_timesteps: !!float 5e6
  n_steps: 5000
  batch_size: 500
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.9
  gae_lambda: 0.95
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True)"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  policy: MlpPolicy
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper:
        state_only: true

TrMRL-ML1-v0:
  n_envs: 4
  n_timesteps: !!float 5e6
  n_steps: 5000
  batch_size: 500
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.9
  gae_lambda: 0.95
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True)"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  env_kwargs:
    task_name: door-open-v3
  policy: MlpPolicy
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper:
        state_only: true

TrMRL-ML45-v0:
  n_envs: 9
  n_timesteps: !!float 2e7
  n_steps: 5000
  batch_size: 500
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.9
  gae_lambda: 0.95
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True)"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  policy: MlpPolicy
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper:
        state_only: true
