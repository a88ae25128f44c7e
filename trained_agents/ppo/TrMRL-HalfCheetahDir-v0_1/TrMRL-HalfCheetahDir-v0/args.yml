algo: ppo
env: TrMRL-HalfCheetahDir-v0
env_kwargs: null
seed: 1
