algo: ppo
env: TrMRL-ML1-Reach-Fresh-v0
env_kwargs: null
seed: 0
