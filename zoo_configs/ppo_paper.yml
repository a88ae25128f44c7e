# The paper's hyper-parameters (the README commands of the official repository, luckeciano/transformers-metarl,
# branch trmrl-torch), mapped onto stock SB3 PPO as closely as it allows. One PPO iteration = meta_batch_size trials
# (n_envs = meta_batch_size, n_steps = trial length), as in the paper's sampler.
#
# What stock PPO cannot map (kept as close as possible, listed in docs/deviations.md):
#  - Two AdamW optimisers (policy lr, value lr) and two update passes (policy epochs, then value epochs):
#    SB3 has one optimiser and one combined loss (policy + vf_coef * value). We use one AdamW
#    (weight_decay 0.01, eps 1e-8) whose value-function parameters learn at value_lr_scale x the policy's rate
#    (HalfCheetahVel: 2.5e-4 / 3e-5); a shared transformer learns at the policy's rate.
#  - Gaussian-NLL value loss with a learned value std: SB3 uses MSE (vf_coef 0.5).
#  - The geometric lr decay (e.g. HalfCheetahVel x0.1 between iterations 100 and 750) is the decay_ schedule
#    below (sb3_trmrl.schedules.GeometricDecaySchedule); one schedule drives both parameter groups, so
#    HalfCheetahVel's value rate decays too, where the paper's stays constant.
#  - Value targets are SB3's GAE(lambda) returns, not Monte-Carlo returns-to-go.
#  - SB3 clips actions to the Box bounds before env.step; the paper's code does not.
# No advantage normalisation, no gradient clipping (max_grad_norm .inf), entropy 0, as in the paper.

TrMRL-HalfCheetahVel-v0: &cheetah
  policy: TrMRLPolicy
  n_envs: 20               # meta_batch_size
  n_timesteps: !!float 2e7 # 2500 iterations x 8000 steps
  n_steps: 400             # one trial: 2 episodes x 200 steps
  batch_size: 256
  n_epochs: 10
  learning_rate: decay_3e-5_0.1_100_750_2500   # x0.1 over iterations 100-750 of 2500
  gamma: 0.9
  gae_lambda: 0.8
  clip_range: 0.1
  ent_coef: 0.0
  normalize_advantage: false
  max_grad_norm: .inf
  policy_kwargs: "dict(preset='paper_mujoco', init_std=0.2, value_function='current_token', output_weights_scale=1.0, value_lr_scale=2.5e-4 / 3e-5, optimizer_class=th.optim.AdamW, optimizer_kwargs=dict(weight_decay=0.01, eps=1e-8))"

TrMRL-HalfCheetahDir-v0:
  <<: *cheetah
  n_timesteps: !!float 4e7 # 5000 iterations
  learning_rate: decay_3e-5_1e-4_100_3700_5000  # x1e-4 over iterations 100-3700
  clip_range: 0.2
  policy_kwargs: "dict(preset='paper_mujoco', init_std=0.5, value_function='shared', output_weights_scale=1.0, optimizer_class=th.optim.AdamW, optimizer_kwargs=dict(weight_decay=0.01, eps=1e-8))"

TrMRL-AntDir-v0:
  <<: *cheetah
  n_timesteps: !!float 4e7
  learning_rate: decay_3e-5_1e-4_500_3500_5000  # x1e-4 over iterations 500-3500
  gamma: 0.92
  clip_range: 0.2
  env_kwargs:
    direction_mode: angle  # the paper code's +-1 radian directions; rl_zoo3.train builds its evaluation env
                           # without yaml env_kwargs: add --eval-env-kwargs direction_mode:"'angle'" there
  policy_kwargs: "dict(preset='paper_mujoco', init_std=0.5, value_function='shared', output_weights_scale=0.01, optimizer_class=th.optim.AdamW, optimizer_kwargs=dict(weight_decay=0.01, eps=1e-8))"

TrMRL-ML1-Reach-v0: &metaworld
  policy: TrMRLPolicy
  n_envs: 25               # meta_batch_size
  n_timesteps: !!float 5e7 # the paper's plots stop near 50 M steps
  n_steps: 5000            # one trial: 10 episodes x 500 steps
  batch_size: 32
  n_epochs: 10
  learning_rate: !!float 5e-5
  gamma: 0.9
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  normalize_advantage: false
  max_grad_norm: .inf
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  policy_kwargs: "dict(preset='paper_metaworld', init_std=1.0, value_function='current_token', output_weights_scale=0.01, optimizer_class=th.optim.AdamW, optimizer_kwargs=dict(weight_decay=0.01, eps=1e-8))"

# The paper's settings on the fresh-goal Reach id (its defaults are two deviations: fresh goals, N = 20)
TrMRL-ML1-Reach-Fresh-v0:
  <<: *metaworld
  n_steps: 500             # one trial: the id's one episode x 500 steps

TrMRL-ML1-Push-v0:
  <<: *metaworld

TrMRL-ML1-PickPlace-v0:
  <<: *metaworld

TrMRL-ML1-v0:
  <<: *metaworld
  env_kwargs:
    task_name: door-open-v3

TrMRL-ML45-v0:
  <<: *metaworld
  n_envs: 45               # the paper's meta_batch_size 25 cannot sample ML45 (open question §9.3)
