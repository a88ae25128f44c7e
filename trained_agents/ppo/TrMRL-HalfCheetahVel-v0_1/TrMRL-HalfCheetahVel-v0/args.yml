algo: ppo
env: TrMRL-HalfCheetahVel-v0
env_kwargs: null
seed: 0
