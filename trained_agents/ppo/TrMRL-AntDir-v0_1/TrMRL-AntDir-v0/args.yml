algo: ppo
env: TrMRL-AntDir-v0
env_kwargs: null
seed: 1
