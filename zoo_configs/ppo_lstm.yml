# RL² baseline: sb3-contrib RecurrentPPO (zoo algo ppo_lstm) over the same tokens [s_t, a_{t-1}, r_{t-1}, done_{t-1}],
# one token per step (n_transitions 1) with memory across the whole trial (memory="trial"; the LSTM is reset only
# at trial ends, which are the gymnasium episode ends). Same settings and budgets as ppo.yml, except one minibatch
# per epoch (batch_size = n_steps * n_envs): RecurrentPPO's per-minibatch cost is a Python loop over time, so this
# is ~4x faster for it (728 vs 168 steps/s on HalfCheetahVel, benchmarks/results/throughput/policy.json).
# HalfCheetahVel keeps 8 envs (ppo.yml has 20): at 2 M steps RL² scored -166.8 on episode 1 with 20 envs and
# batch_size 8000 (one seed, benchmarks/results/halfcheetahvel/rl2_envs20.json) against -130.0 and -122.1 with
# these settings, so the baseline keeps its better configuration.


TrMRL-PointGoal-v0:
  n_envs: 8
  n_timesteps: !!float 2e5
  n_steps: 80
  batch_size: 640            # the whole rollout: RecurrentPPO's favourable setting (benchmarks/results/throughput/policy.json)
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.95
  gae_lambda: 0.95
  policy: MlpLstmPolicy
  env_kwargs:
    n_transitions: 1
    memory: trial
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper
  policy_kwargs: "dict(lstm_hidden_size=256, ortho_init=False)"

TrMRL-HalfCheetahVel-v0:
  n_envs: 8
  n_timesteps: !!float 2e6
  n_steps: 400
  batch_size: 3200            # the whole rollout: RecurrentPPO's favourable setting (benchmarks/results/throughput/policy.json)
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.9
  gae_lambda: 0.8
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True)"
  policy: MlpLstmPolicy
  env_kwargs:
    n_transitions: 1
    memory: trial
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper
  policy_kwargs: "dict(lstm_hidden_size=256, ortho_init=False)"

TrMRL-HalfCheetahDir-v0:
  n_envs: 8
  n_timesteps: !!float 2e6
  n_steps: 400
  batch_size: 3200            # the whole rollout: RecurrentPPO's favourable setting (benchmarks/results/throughput/policy.json)
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.9
  gae_lambda: 0.8
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True)"
  policy: MlpLstmPolicy
  env_kwargs:
    n_transitions: 1
    memory: trial
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper
  policy_kwargs: "dict(lstm_hidden_size=256, ortho_init=False)"

TrMRL-AntDir-v0:
  n_envs: 8
  n_timesteps: !!float 2e6
  n_steps: 400
  batch_size: 3200            # the whole rollout: RecurrentPPO's favourable setting (benchmarks/results/throughput/policy.json)
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.92
  gae_lambda: 0.8
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True)"
  policy: MlpLstmPolicy
  env_kwargs:
    n_transitions: 1
    memory: trial
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper
  policy_kwargs: "dict(lstm_hidden_size=256, ortho_init=False)"

TrMRL-ML1-Reach-v0:
  n_envs: 4
  n_timesteps: !!float 5e6
  n_steps: 5000
  batch_size: 20000            # the whole rollout: RecurrentPPO's favourable setting (benchmarks/results/throughput/policy.json)
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.9
  gae_lambda: 0.95
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True)"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  policy: MlpLstmPolicy
  env_kwargs:
    n_transitions: 1
    memory: trial
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper
  policy_kwargs: "dict(lstm_hidden_size=256, ortho_init=False)"

# Fresh goals, one episode per trial (the id's defaults): as ppo.yml, 2 M steps. With one-episode trials the
# LSTM is reset every episode in training, so it has no memory across episodes to carry into the meta-test's
# 6-episode trials: only its episode 1 is comparable there.
TrMRL-ML1-Reach-Fresh-v0:
  n_envs: 4
  n_timesteps: !!float 2e6
  n_steps: 5000
  batch_size: 20000            # the whole rollout: RecurrentPPO's favourable setting (benchmarks/results/throughput/policy.json)
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.9
  gae_lambda: 0.95
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True)"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  policy: MlpLstmPolicy
  env_kwargs:
    n_transitions: 1
    memory: trial
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper
  policy_kwargs: "dict(lstm_hidden_size=256, ortho_init=False)"

TrMRL-ML1-Push-v0:
  n_envs: 4
  n_timesteps: !!float 5e6
  n_steps: 5000
  batch_size: 20000            # the whole rollout: RecurrentPPO's favourable setting (benchmarks/results/throughput/policy.json)
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.9
  gae_lambda: 0.95
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True)"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  policy: MlpLstmPolicy
  env_kwargs:
    n_transitions: 1
    memory: trial
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper
  policy_kwargs: "dict(lstm_hidden_size=256, ortho_init=False)"

TrMRL-ML1-PickPlace-v0:
  n_envs: 4
  n_timesteps: !!float 5e6
  n_steps: 5000
  batch_size: 20000            # the whole rollout: RecurrentPPO's favourable setting (benchmarks/results/throughput/policy.json)
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.9
  gae_lambda: 0.95
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True)"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  policy: MlpLstmPolicy
  env_kwargs:
    n_transitions: 1
    memory: trial
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper
  policy_kwargs: "dict(lstm_hidden_size=256, ortho_init=False)"

TrMRL-ML1-v0:
  n_envs: 4
  n_timesteps: !!float 5e6
  n_steps: 5000
  batch_size: 20000            # the whole rollout: RecurrentPPO's favourable setting (benchmarks/results/throughput/policy.json)
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.9
  gae_lambda: 0.95
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True)"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  policy: MlpLstmPolicy
  env_kwargs:
    task_name: door-open-v3
    n_transitions: 1
    memory: trial
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper
  policy_kwargs: "dict(lstm_hidden_size=256, ortho_init=False)"

TrMRL-ML45-v0:
  n_envs: 9
  n_timesteps: !!float 2e7
  n_steps: 5000
  batch_size: 45000            # the whole rollout: RecurrentPPO's favourable setting (benchmarks/results/throughput/policy.json)
  n_epochs: 10
  learning_rate: !!float 0.0003
  gamma: 0.9
  gae_lambda: 0.95
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True)"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  policy: MlpLstmPolicy
  env_kwargs:
    n_transitions: 1
    memory: trial
  env_wrapper:
    - sb3_trmrl.wrappers.CurrentTokenWrapper
  policy_kwargs: "dict(lstm_hidden_size=256, ortho_init=False)"
