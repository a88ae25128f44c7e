algo: ppo
env: TrMRL-PointGoal-v0
env_kwargs: null
seed: 0
