# sb3_trmrl RL-Zoo hyper-parameters: stock PPO + TrMRLPolicy, sized for a 2-core CPU.
#   python -m rl_zoo3.train --algo ppo --env TrMRL-PointGoal-v0 --gym-packages sb3_trmrl --conf-file zoo_configs/ppo.yml
#   sb3-trmrl train TrMRL-PointGoal-v0            (the same entries, plus checkpoints/resume/meta-evaluation)
# Each MuJoCo/MetaWorld entry collects one trial per env per PPO iteration (n_steps = trial length), as the
# paper's sampler does, except TrMRL-ML1-Reach-Fresh-v0 (ten one-episode trials). Budgets and what each entry does: docs/cli.md, "Zoo configs".
# The paper's own settings, mapped as closely as stock PPO allows, are in ppo_paper.yml.

TrMRL-PointGoal-v0:       # the main job (make main): beats the memoryless bound in every seed measured (README)
  policy: TrMRLPolicy
  n_envs: 8
  n_timesteps: !!float 2e5
  n_steps: 80              # two 40-step trials per env
  batch_size: 160
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.95
  gae_lambda: 0.95
  # value_function='shared': the value head reads the transformer (a value of the current token alone cannot tell
  # how far the hidden goal is); benchmarks/results/README.md, PointGoal
  policy_kwargs: "dict(preset='cpu', init_std=0.5, value_function='shared')"

TrMRL-HalfCheetahVel-v0: &cheetah
  policy: TrMRLPolicy
  n_envs: 20               # paper (20 tasks per iteration); with 8, 2 M steps learn in fewer seeds (benchmarks/results/README.md)
  n_timesteps: !!float 2e6
  n_steps: 400             # one 2 x 200-step trial per env
  batch_size: 400
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.9               # paper
  gae_lambda: 0.8          # paper
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True, norm_obs_keys=['transitions'])"
  policy_kwargs: "dict(preset='cpu', init_std=0.5)"

TrMRL-HalfCheetahDir-v0:
  <<: *cheetah
  n_envs: 8                # measured with 8 (benchmarks/results/README.md); 20 untested here
  policy_kwargs: "dict(preset='cpu', init_std=0.5, value_function='shared')"   # paper: shared value function

TrMRL-AntDir-v0:
  <<: *cheetah
  n_envs: 8                # measured with 8 (benchmarks/results/README.md); 20 untested here
  gamma: 0.92              # paper
  policy_kwargs: "dict(preset='cpu', init_std=0.5, value_function='shared', output_weights_scale=0.01)"

# MetaWorld: checked on Reach at 2 M and 5 M steps, where it does NOT learn (15 % held-out success at 2 M; the oracle
# reaches 95 % with these PPO settings): benchmarks/results/README.md. The 5 M budget below gives no gain over 2 M,
# on ML1's goals (20 % held-out success, one seed) nor with train_goals='fresh' (a deviation, one episode per trial, N = 5: 65 %, one seed).
TrMRL-ML1-Reach-v0: &metaworld
  policy: TrMRLPolicy
  n_envs: 4
  n_timesteps: !!float 5e6
  n_steps: 5000            # one 10 x 500-step trial per env
  batch_size: 500
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.9               # paper
  gae_lambda: 0.95         # paper
  clip_range: 0.2
  normalize: "dict(norm_obs=True, norm_reward=True, norm_obs_keys=['transitions'])"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  policy_kwargs: "dict(preset='paper_metaworld', init_std=1.0, output_weights_scale=0.01)"

# ML1-Reach meta-trained to adapt to new goals (the id's defaults: a fresh goal per trial, a 20-transition
# window, one episode per trial; two deviations, docs/environments.md, "Fresh ML1 goals"), the MetaWorld setup that learns
# here, at 2 M steps: 0.976, 0.918, 0.990 held-out success on all 50 goals under the paper's MetaWorld meta-test
# (sampled actions; 3 seeds), 0.85, 0.90, 0.85, 0.75, 0.90 with mean actions on 20 goals (5 seeds;
# benchmarks/results/README.md, ML1-Reach). Not comparable with published ML1 numbers, which meta-train on ML1's 50 goals.
TrMRL-ML1-Reach-Fresh-v0:
  <<: *metaworld
  n_timesteps: !!float 2e6
  n_steps: 5000            # ten 500-step trials per env

# Push: not shown to learn (TrMRL on ML1's own goals is not measured). With Reach-Fresh's three
# env kwargs (a deviation) at 2 M steps, 60 % held-out success from one push that hardly depends on the goal, as
# much as a memoryless MLP on the same fresh goals gets from nearly the same push (60 %; one seed each;
# benchmarks/results/README.md, ML1-Push).
TrMRL-ML1-Push-v0:
  <<: *metaworld

TrMRL-ML1-PickPlace-v0:
  <<: *metaworld

# Any MetaWorld v3 task: the zoo builds its evaluation env without yaml env_kwargs (a zoo quirk), so also
# pass them on the command line: --env-kwargs task_name:"'door-open-v3'" --eval-env-kwargs task_name:"'door-open-v3'"
TrMRL-ML1-v0:
  <<: *metaworld
  env_kwargs:
    task_name: door-open-v3

TrMRL-ML45-v0:
  <<: *metaworld
  n_envs: 9
  n_timesteps: !!float 2e7
