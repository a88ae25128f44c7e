# ML1-Reach meta-trained to adapt to new goals: ppo.yml's MetaWorld entry with two deviations from the paper
# and MetaWorld (README, Results and Deviations):
#   - train_goals: fresh  a new goal per trial instead of ML1's 50 train goals (held-out goals stay ML1's 50);
#                          with ML1's 50, the observed object position lets the policy memorise them instead
#   - n_transitions: 20   the paper uses 5; 20 makes the goal estimate precise enough for the 5 cm radius
# and one episode per trial (more goals per PPO iteration). Measured (20 held-out goals x 6 episodes):
#   at 2 M steps, final models 0.85 (seed 0) and 0.90 (seed 1) held-out success; checkpoints 1.4-2 M
#   0.90-0.95 (seed 0) and 0.60-0.85 (seed 1), so >= 90 % is not yet robust;
#   with ML1's 50 goals instead, 0.25 at 1 M (memorising); with 5 transitions, 0.65 at 2 M and at 5 M.
# Results trained this way are not comparable with published ML1 numbers (those meta-train on the 50 goals).
#   sb3-trmrl train TrMRL-ML1-Reach-v0 --conf-file zoo_configs/ppo_ml1_fresh.yml
# The zoo builds its evaluation env without yaml env_kwargs (a zoo quirk): with rl_zoo3.train pass them again,
#   --eval-env-kwargs n_transitions:20 episodes_per_trial:1 train_goals:"'fresh'"
# (or --eval-freq -1), or its evaluation env's observation space will not match the model's.

TrMRL-ML1-Reach-v0:
  policy: TrMRLPolicy
  n_envs: 4
  n_timesteps: !!float 2e6
  n_steps: 5000            # ten 500-step trials per env
  batch_size: 500
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.9               # paper
  gae_lambda: 0.95         # paper
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True, norm_obs_keys=['transitions'])"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  policy_kwargs: "dict(preset='paper_metaworld', init_std=1.0, output_weights_scale=0.01)"
  env_kwargs:
    train_goals: fresh
    episodes_per_trial: 1
    n_transitions: 20
