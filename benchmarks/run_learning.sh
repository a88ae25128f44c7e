#!/usr/bin/env bash
# The learning benchmarks of the README's results table, in the order they were run. Each line is
# resumable: re-running it skips finished runs and continues interrupted ones from their checkpoints;
# each line rewrites its JSON from every finished run it lists.
#
# The lines before "session 10" ran with the HalfCheetahVel entries of zoo_configs/ as of commit 0034ca5
# (n_envs 8 in ppo.yml, ppo_mlp.yml and ppo_oracle.yml): `git checkout 0034ca5 -- zoo_configs` before re-running them. Their
# HalfCheetahVel table is benchmarks/results/halfcheetahvel_envs8.json (it was halfcheetahvel.json until then).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
CHEETAH=(TrMRL-HalfCheetahVel-v0 --budget 2000000 --ood "velocity_range:(3,4)" --output benchmarks/results/halfcheetahvel_envs8.json)
$PY benchmarks/learning.py TrMRL-PointGoal-v0 --budget 200000 --runs trmrl:0 mlp:0 --output benchmarks/results/pointgoal.json
$PY benchmarks/learning.py "${CHEETAH[@]}" --runs trmrl:0 mlp:0 oracle:0
$PY benchmarks/learning.py "${CHEETAH[@]}" --runs trmrl:0,1 mlp:0,1 oracle:0
$PY benchmarks/learning.py "${CHEETAH[@]}" --runs trmrl:0,1 mlp:0,1 oracle:0,1
$PY benchmarks/learning.py "${CHEETAH[@]}" --runs trmrl:0,1,2 mlp:0,1,2 oracle:0,1,2
$PY benchmarks/learning.py TrMRL-PointGoal-v0 --budget 200000 --runs trmrl:0 mlp:0 rl2:0 --output benchmarks/results/pointgoal.json
$PY benchmarks/learning.py "${CHEETAH[@]}" --runs trmrl:0,1,2 mlp:0,1,2 oracle:0,1,2 rl2:0
$PY benchmarks/learning.py TrMRL-ML1-Reach-v0 --budget 2000000 --runs trmrl:0 mlp:0 --output benchmarks/results/ml1_reach.json
$PY benchmarks/closest_approach.py benchmarks/runs/trmrl/TrMRL-ML1-Reach-v0_0 --n-tasks 20 --output benchmarks/results/ml1_reach.closest.json
$PY benchmarks/closest_approach.py benchmarks/runs/mlp/TrMRL-ML1-Reach-v0_0 --n-tasks 20 --output benchmarks/results/ml1_reach.closest_mlp.json
$PY benchmarks/window_controller.py --output benchmarks/results/ml1_reach.window_controller.json
$PY benchmarks/metaworld_protocols.py benchmarks/runs/trmrl/TrMRL-ML1-Reach-v0_0 reach-v3 --protocol metalearning --output benchmarks/results/ml1_reach.metaworld_metalearning.json
$PY -m sb3_trmrl evaluate benchmarks/runs/trmrl/TrMRL-ML1-Reach-v0_0/model.zip TrMRL-ML1-Reach-v0 --stochastic --n-episodes 6 --output benchmarks/results/ml1_reach.stochastic_trmrl.json
$PY -m sb3_trmrl evaluate benchmarks/runs/mlp/TrMRL-ML1-Reach-v0_0/model.zip TrMRL-ML1-Reach-v0 --stochastic --n-episodes 6 --output benchmarks/results/ml1_reach.stochastic_mlp.json
$PY benchmarks/learning.py TrMRL-HalfCheetahDir-v0 --budget 2000000 --runs trmrl:0 mlp:0 --output benchmarks/results/halfcheetahdir.json
$PY benchmarks/learning.py TrMRL-AntDir-v0 --budget 2000000 --runs trmrl:0 mlp:0 --output benchmarks/results/antdir.json
$PY benchmarks/learning.py TrMRL-HalfCheetahDir-v0 --budget 2000000 --runs trmrl:0 mlp:0 oracle:0 --output benchmarks/results/halfcheetahdir.json
$PY benchmarks/learning.py TrMRL-AntDir-v0 --budget 2000000 --runs trmrl:0 mlp:0 oracle:0 --output benchmarks/results/antdir.json
$PY benchmarks/learning.py TrMRL-ML1-Reach-v0 --budget 2000000 --runs trmrl:0 mlp:0 oracle:0 --output benchmarks/results/ml1_reach.json
# RL² seed 1 (trained over two sessions, resumed from its 700k checkpoint):
$PY benchmarks/learning.py "${CHEETAH[@]}" --runs trmrl:0,1,2 mlp:0,1,2 oracle:0,1,2 rl2:0,1
# TrMRL seed 3 (over two sessions, resumed from its 100k checkpoint):
$PY benchmarks/learning.py "${CHEETAH[@]}" --runs trmrl:0,1,2,3 mlp:0,1,2 oracle:0,1,2 rl2:0,1
# ML1-Reach tuning attempts (stopped by hand at 785k, 1.04 M and 1.08 M steps) and the goal probe:
# .venv/bin/sb3-trmrl train TrMRL-ML1-Reach-v0 --timesteps 2000000 --params gamma:0.99 n_envs:10 n_steps:500 --eval-freq 100000 --eval-tasks 5 --log-folder benchmarks/runs_tune/g99_e10
# .venv/bin/sb3-trmrl train TrMRL-ML1-Reach-v0 --timesteps 2000000 --log-folder benchmarks/runs_tune/shared_vf --eval-freq 100000 --eval-tasks 5 --eval-episodes 2 --params "policy_kwargs:dict(preset='paper_metaworld', init_std=1.0, output_weights_scale=0.01, value_function='shared')"
# .venv/bin/sb3-trmrl train TrMRL-ML1-Reach-v0 --timesteps 2000000 --log-folder benchmarks/runs_tune/batch100 --eval-freq 100000 --eval-tasks 5 --eval-episodes 2 --params batch_size:100
$PY benchmarks/goal_probe.py benchmarks/runs/trmrl/TrMRL-ML1-Reach-v0_0 --train-episodes 18 --output benchmarks/results/ml1_reach.goal_probe.json
$PY benchmarks/goal_probe.py benchmarks/runs/trmrl/TrMRL-ML1-Reach-v0_0 --train-episodes 2 --train-benchmark-seeds 2 3 4 5 6 7 8 9 --output benchmarks/results/ml1_reach.goal_probe_450goals.json
# ML1-Reach meta-trained on fresh goals, one episode per trial (a deviation from MetaWorld's protocol).
# TrMRL seed 0 was trained with the first command and then moved to benchmarks/runs_fresh/trmrl/:
# .venv/bin/sb3-trmrl train TrMRL-ML1-Reach-v0 --timesteps 2000000 --log-folder benchmarks/runs_tune/fresh_k1 --save-freq 100000 --eval-freq 100000 --eval-tasks 5 --eval-episodes 2 --params "env_kwargs:{'train_goals': 'fresh', 'episodes_per_trial': 1}"
FRESH=(TrMRL-ML1-Reach-v0 --budget 2000000 --env-kwargs "train_goals:'fresh'" episodes_per_trial:1 --runs-folder benchmarks/runs_fresh --output benchmarks/results/ml1_reach_fresh.json)
$PY benchmarks/learning.py "${FRESH[@]}" --runs trmrl:0 mlp:0
$PY benchmarks/closest_approach.py benchmarks/runs_fresh/trmrl/TrMRL-ML1-Reach-v0_0 --n-tasks 20 --output benchmarks/results/ml1_reach_fresh.closest.json
$PY benchmarks/closest_approach.py benchmarks/runs_fresh/mlp/TrMRL-ML1-Reach-v0_0 --n-tasks 20 --output benchmarks/results/ml1_reach_fresh.closest_mlp.json
$PY benchmarks/learning.py "${FRESH[@]}" --runs trmrl:0,1 mlp:0
$PY benchmarks/closest_approach.py benchmarks/runs_fresh/trmrl/TrMRL-ML1-Reach-v0_1 --n-tasks 20 --output benchmarks/results/ml1_reach_fresh.closest_seed1.json
# Fresh goals at 5 M steps, resuming a copy of the 2 M runs so that the 2 M results stay reproducible
# (cp -r benchmarks/runs_fresh benchmarks/runs_fresh_5m first). TrMRL seed 0 (sessions 6-7); seed 1 and the MLP not run:
$PY benchmarks/learning.py TrMRL-ML1-Reach-v0 --budget 5000000 --env-kwargs "train_goals:'fresh'" episodes_per_trial:1 --runs-folder benchmarks/runs_fresh_5m --runs trmrl:0 --output benchmarks/results/ml1_reach_fresh_5m.json
$PY benchmarks/closest_approach.py benchmarks/runs_fresh_5m/trmrl/TrMRL-ML1-Reach-v0_0 --n-tasks 20 --output benchmarks/results/ml1_reach_fresh_5m.closest.json
# Fresh goals with a 20-transition window (sessions 7-8, resumed from its 1.4 M checkpoint):
$PY benchmarks/learning.py TrMRL-ML1-Reach-v0 --budget 2000000 --env-kwargs "train_goals:'fresh'" episodes_per_trial:1 n_transitions:20 --runs-folder benchmarks/runs_fresh_n20 --runs trmrl:0 --output benchmarks/results/ml1_reach_fresh_n20.json
# Its 1 M checkpoint against the 5-transition run's, same protocol and held-out goals (session 7):
$PY -m sb3_trmrl evaluate benchmarks/runs_fresh_n20/trmrl/TrMRL-ML1-Reach-v0_0/checkpoints/rl_model_1000000_steps.zip TrMRL-ML1-Reach-v0 --n-tasks 20 --n-episodes 6 --output benchmarks/results/ml1_reach_fresh_n20.checkpoint_1m.json
$PY -m sb3_trmrl evaluate benchmarks/runs_fresh/trmrl/TrMRL-ML1-Reach-v0_0/checkpoints/rl_model_1000000_steps.zip TrMRL-ML1-Reach-v0 --n-tasks 20 --n-episodes 6 --output benchmarks/results/ml1_reach_fresh_n5.checkpoint_1m.json
$PY -m sb3_trmrl evaluate benchmarks/runs_fresh_n20/trmrl/TrMRL-ML1-Reach-v0_0/checkpoints/rl_model_1400000_steps.zip TrMRL-ML1-Reach-v0 --n-tasks 20 --n-episodes 6 --output benchmarks/results/ml1_reach_fresh_n20.checkpoint_1400k.json
# Its checkpoints from 1 M to 2 M, each with the full meta-test, and where its final model's hand goes (session 8):
$PY benchmarks/checkpoint_curve.py benchmarks/runs_fresh_n20/trmrl/TrMRL-ML1-Reach-v0_0 --from-steps 1000000 --output benchmarks/results/ml1_reach_fresh_n20.checkpoints.json
$PY benchmarks/closest_approach.py benchmarks/runs_fresh_n20/trmrl/TrMRL-ML1-Reach-v0_0 --n-tasks 20 --output benchmarks/results/ml1_reach_fresh_n20.closest.json
# ML1's own 50 train goals with a 20-transition window (session 8; stopped by hand at 1 M, so it wrote no
# ml1_reach_n20.json), and its 1 M checkpoint against the 5-transition run's:
$PY benchmarks/learning.py TrMRL-ML1-Reach-v0 --budget 2000000 --env-kwargs n_transitions:20 --runs-folder benchmarks/runs_n20 --runs trmrl:0 --output benchmarks/results/ml1_reach_n20.json
$PY benchmarks/checkpoint_curve.py benchmarks/runs_n20/trmrl/TrMRL-ML1-Reach-v0_0 --from-steps 1000000 --to-steps 1000000 --output benchmarks/results/ml1_reach_n20.checkpoint_1m.json
$PY benchmarks/checkpoint_curve.py benchmarks/runs/trmrl/TrMRL-ML1-Reach-v0_0 --from-steps 1000000 --to-steps 1000000 --output benchmarks/results/ml1_reach.checkpoint_1m.json
# Fresh goals, 20 transitions, seed 1 (session 8):
$PY benchmarks/learning.py TrMRL-ML1-Reach-v0 --budget 2000000 --env-kwargs "train_goals:'fresh'" episodes_per_trial:1 n_transitions:20 --runs-folder benchmarks/runs_fresh_n20 --runs trmrl:0,1 --output benchmarks/results/ml1_reach_fresh_n20.json
$PY benchmarks/closest_approach.py benchmarks/runs_fresh_n20/trmrl/TrMRL-ML1-Reach-v0_1 --n-tasks 20 --output benchmarks/results/ml1_reach_fresh_n20.closest_seed1.json
$PY benchmarks/checkpoint_curve.py benchmarks/runs_fresh_n20/trmrl/TrMRL-ML1-Reach-v0_1 --from-steps 1400000 --output benchmarks/results/ml1_reach_fresh_n20.checkpoints_seed1.json
# Queued, not run yet: ML1-Reach at its entry's 5 M steps, resuming copies of the 2 M runs (mkdir -p benchmarks/runs_5m &&
# cp -r benchmarks/runs/{trmrl,mlp} benchmarks/runs_5m/ first; learning.py refuses to report a folder's model under another budget):
# $PY benchmarks/learning.py TrMRL-ML1-Reach-v0 --budget 5000000 --runs trmrl:0 mlp:0 --runs-folder benchmarks/runs_5m --output benchmarks/results/ml1_reach_5m.json
# HalfCheetahVel: how fast each 2 M run runs per held-out goal velocity, in range and OOD (session 9):
HCV_RUNS=(benchmarks/runs/trmrl/TrMRL-HalfCheetahVel-v0_{0,1,2,3} benchmarks/runs/oracle/TrMRL-HalfCheetahVel-v0_{0,1,2} benchmarks/runs/rl2/TrMRL-HalfCheetahVel-v0_{0,1} benchmarks/runs/mlp/TrMRL-HalfCheetahVel-v0_{0,1,2})
$PY benchmarks/velocity_tracking.py "${HCV_RUNS[@]}" --output benchmarks/results/halfcheetahvel.velocity.json
$PY benchmarks/velocity_tracking.py "${HCV_RUNS[@]}" --env-kwargs "velocity_range:(3,4)" --output benchmarks/results/halfcheetahvel.velocity_ood.json
# HalfCheetahVel variants of the cpu preset at 2 M steps (session 9; README, "Variants"):
$PY benchmarks/learning.py TrMRL-HalfCheetahVel-v0 --budget 2000000 --ood "velocity_range:(3,4)" --runs trmrl:0 --params "policy_kwargs:dict(preset='cpu', init_std=1.0)" --runs-folder benchmarks/runs_hcv_std1 --output benchmarks/results/halfcheetahvel_std1.json
$PY benchmarks/learning.py TrMRL-HalfCheetahVel-v0 --budget 2000000 --ood "velocity_range:(3,4)" --runs trmrl:0 --params ent_coef:0.005 --runs-folder benchmarks/runs_hcv_ent --output benchmarks/results/halfcheetahvel_ent.json
$PY benchmarks/learning.py TrMRL-HalfCheetahVel-v0 --budget 2000000 --ood "velocity_range:(3,4)" --runs oracle:0 --params gamma:0.98 --runs-folder benchmarks/runs_hcv_g98 --output benchmarks/results/halfcheetahvel_oracle_g98.json
$PY benchmarks/learning.py TrMRL-HalfCheetahVel-v0 --budget 2000000 --ood "velocity_range:(3,4)" --runs trmrl:0,1,2 --params n_envs:20 --runs-folder benchmarks/runs_hcv_envs20 --output benchmarks/results/halfcheetahvel_envs20.json
$PY benchmarks/learning.py TrMRL-HalfCheetahVel-v0 --budget 2000000 --ood "velocity_range:(3,4)" --runs oracle:0 --params n_envs:20 --runs-folder benchmarks/runs_hcv_envs20 --output benchmarks/results/halfcheetahvel_envs20_oracle.json
for s in 0 1 2; do $PY -m sb3_trmrl evaluate benchmarks/runs_hcv_envs20/trmrl/TrMRL-HalfCheetahVel-v0_$s/model.zip TrMRL-HalfCheetahVel-v0 --seed 1 --output /tmp/e$s.json; done  # -> halfcheetahvel_envs20.eval_seed1.json
$PY benchmarks/velocity_tracking.py benchmarks/runs_hcv_envs20/trmrl/TrMRL-HalfCheetahVel-v0_{0,1,2} benchmarks/runs_hcv_envs20/oracle/TrMRL-HalfCheetahVel-v0_0 benchmarks/runs_hcv_std1/trmrl/TrMRL-HalfCheetahVel-v0_0 benchmarks/runs_hcv_ent/trmrl/TrMRL-HalfCheetahVel-v0_0 benchmarks/runs_hcv_g98/oracle/TrMRL-HalfCheetahVel-v0_0 --output benchmarks/results/halfcheetahvel_variants.velocity.json
$PY benchmarks/compare_variants.py "ppo.yml=benchmarks/results/halfcheetahvel_envs8.json" "init_std 1.0=benchmarks/results/halfcheetahvel_std1.json" "ent_coef 0.005=benchmarks/results/halfcheetahvel_ent.json" "n_envs 20=benchmarks/results/halfcheetahvel_envs20.json" --output benchmarks/results/halfcheetahvel.variants.png
$PY benchmarks/learning.py TrMRL-HalfCheetahVel-v0 --budget 2000000 --ood "velocity_range:(3,4)" --runs mlp:0 --params n_envs:20 --runs-folder benchmarks/runs_hcv_envs20 --output benchmarks/results/halfcheetahvel_envs20_mlp.json
$PY benchmarks/learning.py TrMRL-HalfCheetahVel-v0 --budget 2000000 --ood "velocity_range:(3,4)" --runs oracle:0,1 --params n_envs:20 --runs-folder benchmarks/runs_hcv_envs20 --output benchmarks/results/halfcheetahvel_envs20_oracle.json
# session 10: ppo.yml's HalfCheetahVel entry (and the baselines') moves to n_envs 20; RL² was tried with 20 envs and
# batch_size 8000 (the whole rollout) but keeps 8 envs (ppo_lstm.yml says why). The remaining seeds at 20 envs, then one table from the pieces
# (session 9's run folders were gone, so learning.py could not rebuild it from runs):
ENVS20=(TrMRL-HalfCheetahVel-v0 --budget 2000000 --ood "velocity_range:(3,4)" --runs-folder benchmarks/runs_hcv_envs20)
$PY benchmarks/learning.py "${ENVS20[@]}" --runs rl2:0 --params n_envs:20 batch_size:8000 --output benchmarks/results/halfcheetahvel_envs20_rl2.json
$PY benchmarks/learning.py "${ENVS20[@]}" --runs mlp:1,2 oracle:2 --params n_envs:20 --output benchmarks/results/halfcheetahvel_envs20_baselines.json
$PY benchmarks/learning.py "${ENVS20[@]}" --runs trmrl:3 --params n_envs:20 --output benchmarks/results/halfcheetahvel_envs20_seed3.json
$PY benchmarks/learning.py "${ENVS20[@]}" --runs trmrl:4 --params n_envs:20 --output benchmarks/results/halfcheetahvel_envs20_seed4.json
$PY benchmarks/merge_reports.py benchmarks/results/halfcheetahvel_envs20{,_seed3,_seed4,_oracle,_mlp,_baselines}.json benchmarks/results/halfcheetahvel_envs8.json:rl2 --output benchmarks/results/halfcheetahvel.json
R=benchmarks/runs_hcv_envs20
$PY benchmarks/episode_differences.py $R/trmrl/TrMRL-HalfCheetahVel-v0_3 $R/rl2/TrMRL-HalfCheetahVel-v0_0 $R/oracle/TrMRL-HalfCheetahVel-v0_2 $R/mlp/TrMRL-HalfCheetahVel-v0_1 --eval-seeds 20 --output benchmarks/results/halfcheetahvel_envs20.episode_differences.json
$PY benchmarks/velocity_tracking.py $R/trmrl/TrMRL-HalfCheetahVel-v0_3 $R/oracle/TrMRL-HalfCheetahVel-v0_2 $R/rl2/TrMRL-HalfCheetahVel-v0_0 $R/mlp/TrMRL-HalfCheetahVel-v0_{1,2} --output benchmarks/results/halfcheetahvel_envs20.velocity.json
$PY benchmarks/compare_variants.py "8 envs (earlier ppo.yml)=benchmarks/results/halfcheetahvel_envs8.json" "init_std 1.0=benchmarks/results/halfcheetahvel_std1.json" "ent_coef 0.005=benchmarks/results/halfcheetahvel_ent.json" "n_envs 20 (ppo.yml)=benchmarks/results/halfcheetahvel.json" --output benchmarks/results/halfcheetahvel.variants.png
$PY benchmarks/episode_differences.py $R/trmrl/TrMRL-HalfCheetahVel-v0_4 --eval-seeds 20 --output benchmarks/results/halfcheetahvel_envs20.episode_differences_seed4.json
# session 11: a third seed of ML1-Reach on fresh goals with a 20-transition window (the setup that is now the id
# TrMRL-ML1-Reach-Fresh-v0; run as TrMRL-ML1-Reach-v0 with its three kwargs, like seeds 0 and 1, whose folders
# were gone), joined with seeds 0-1; its checkpoints and its final model on all 50 held-out goals:
FRESH20=(TrMRL-ML1-Reach-v0 --budget 2000000 --env-kwargs "train_goals:'fresh'" episodes_per_trial:1 n_transitions:20 --runs-folder benchmarks/runs_fresh_n20)
$PY benchmarks/learning.py "${FRESH20[@]}" --runs trmrl:2 --output benchmarks/results/ml1_reach_fresh_n20_seed2.json
$PY benchmarks/merge_reports.py benchmarks/results/ml1_reach_fresh_n20{,_seed2}.json --output benchmarks/results/ml1_reach_fresh_n20_all.json
$PY benchmarks/checkpoint_curve.py benchmarks/runs_fresh_n20/trmrl/TrMRL-ML1-Reach-v0_2 --from-steps 1400000 --output benchmarks/results/ml1_reach_fresh_n20.checkpoints_seed2.json
# all 50 held-out goals, one episode each (with the window cleared per episode and deterministic actions these
# runs repeat episode 1 exactly in episodes 2-6):
$PY benchmarks/checkpoint_curve.py benchmarks/runs_fresh_n20/trmrl/TrMRL-ML1-Reach-v0_2 --from-steps 1000000 --n-tasks 50 --n-episodes 1 --output benchmarks/results/ml1_reach_fresh_n20.checkpoints_50goals_seed2.json
$PY -m sb3_trmrl evaluate benchmarks/runs_fresh_n20/trmrl/TrMRL-ML1-Reach-v0_2/model.zip TrMRL-ML1-Reach-v0 --n-tasks 50 --n-episodes 1 --output benchmarks/results/ml1_reach_fresh_n20.final_50goals_seed2.json
# ML1-Push at 2 M steps (session 11): the oracle, to see whether the MetaWorld PPO settings solve Push with the goal
# given. Started as "--runs oracle:0 mlp:0"; the MLP was stopped a few minutes in (no time left in the session), so
# the JSON came from an oracle-only line ("--runs oracle:0"), now replaced by the session 12 line below (oracle + MLP).
# ML1-Reach fresh-goal seed 2: a validation curve on 50 goals drawn fresh from the training distribution (checkpoint selection
# without the held-out goals; session 11):
$PY benchmarks/checkpoint_curve.py benchmarks/runs_fresh_n20/trmrl/TrMRL-ML1-Reach-v0_2 --from-steps 1000000 --n-tasks 50 --n-episodes 1 --split train --output benchmarks/results/ml1_reach_fresh_n20.validation_50goals_seed2.json
# session 12: ML1-Reach fresh goals, seed 3, on the id itself, with best/ kept on 50 training-distribution goals
# (MetaEvalCallback on the train split every 100k steps; the held-out goals are never seen before the report).
# It was trained with "$PY -m sb3_trmrl train TrMRL-ML1-Reach-Fresh-v0 --seed 3 --save-freq 100000 --eval-freq 100000
# --eval-split train --eval-tasks 50 --eval-episodes 1 --log-folder benchmarks/runs_reach_fresh_val --no-progress
# --device cpu --verbose 0", the same train() call the learning.py line makes for a missing run; that line then
# reports the final model and best/ under the held-out protocol; last, both on all 50 held-out goals:
$PY benchmarks/learning.py TrMRL-ML1-Reach-Fresh-v0 --budget 2000000 --runs trmrl:3 --validation-tasks 50 --runs-folder benchmarks/runs_reach_fresh_val --output benchmarks/results/ml1_reach_fresh_validated.json
for m in model best/best_model; do $PY -m sb3_trmrl evaluate benchmarks/runs_reach_fresh_val/trmrl/TrMRL-ML1-Reach-Fresh-v0_3/$m.zip TrMRL-ML1-Reach-Fresh-v0 --n-tasks 50 --n-episodes 1 --output benchmarks/results/ml1_reach_fresh_validated.$(basename $m)_50goals_seed3.json; done
# the same with stochastic actions (not the protocol), and seed 2's final model likewise:
for m in model best/best_model; do $PY -m sb3_trmrl evaluate benchmarks/runs_reach_fresh_val/trmrl/TrMRL-ML1-Reach-Fresh-v0_3/$m.zip TrMRL-ML1-Reach-Fresh-v0 --n-tasks 50 --n-episodes 1 --stochastic --output benchmarks/results/ml1_reach_fresh_validated.$(basename $m)_50goals_stochastic_seed3.json; done
$PY -m sb3_trmrl evaluate benchmarks/runs_fresh_n20/trmrl/TrMRL-ML1-Reach-v0_2/model.zip TrMRL-ML1-Reach-v0 --n-tasks 50 --n-episodes 1 --stochastic --output benchmarks/results/ml1_reach_fresh_n20.final_50goals_stochastic_seed2.json
# ML1-Push memoryless MLP at 2 M steps (session 12), in the same report as the oracle:
$PY benchmarks/learning.py TrMRL-ML1-Push-v0 --budget 2000000 --runs oracle:0 mlp:0 --runs-folder benchmarks/runs_push --output benchmarks/results/ml1_push.json
# session 20: TrMRL on ML1-Push's own 50 goals at the same 2 M, into its own report (to be joined with the one above by
# merge_reports.py); ~150 steps/s here, trained in segments with --max-time (rerun until it exits 0; it exits 75 while
# unfinished): it stopped itself at 520k (session 20, --max-time 3300)
$PY benchmarks/learning.py TrMRL-ML1-Push-v0 --budget 2000000 --runs trmrl:0 --runs-folder benchmarks/runs_push --output benchmarks/results/ml1_push_trmrl.json --max-time 3300
# session 13: ML1-Reach fresh goals, seed 4 on the id (ppo.yml, monitored on 5 held-out goals as usual). Its report,
# like every MetaWorld report from now on, also holds the paper's MetaWorld meta-test (paper_metaworld_success:
# 10 held-out goals, 10 exploration + 10 evaluation episodes, sampled actions); seed 3's report was re-run for it:
$PY benchmarks/learning.py TrMRL-ML1-Reach-Fresh-v0 --budget 2000000 --runs trmrl:4 --runs-folder benchmarks/runs_reach_fresh_s4 --output benchmarks/results/ml1_reach_fresh_seed4.json
$PY benchmarks/merge_reports.py benchmarks/results/ml1_reach_fresh_validated.json benchmarks/results/ml1_reach_fresh_seed4.json --output benchmarks/results/ml1_reach_fresh_seeds34.json
# seed 2 (its run predates the id: TrMRL-ML1-Reach-v0 with the id's kwargs, read from its run folder) under that protocol:
$PY -m sb3_trmrl evaluate benchmarks/runs_fresh_n20/trmrl/TrMRL-ML1-Reach-v0_2/model.zip TrMRL-ML1-Reach-v0 --protocol paper_metaworld --output benchmarks/results/ml1_reach_fresh_n20.final_paper_metaworld_seed2.json
# and the three final models under the paper's MetaWorld protocol on all 50 held-out goals:
$PY -m sb3_trmrl evaluate benchmarks/runs_reach_fresh_s4/trmrl/TrMRL-ML1-Reach-Fresh-v0_4/model.zip TrMRL-ML1-Reach-Fresh-v0 --protocol paper_metaworld --n-tasks 50 --output benchmarks/results/ml1_reach_fresh.final_paper_metaworld_50goals_seed4.json
$PY -m sb3_trmrl evaluate benchmarks/runs_reach_fresh_val/trmrl/TrMRL-ML1-Reach-Fresh-v0_3/model.zip TrMRL-ML1-Reach-Fresh-v0 --protocol paper_metaworld --n-tasks 50 --output benchmarks/results/ml1_reach_fresh.final_paper_metaworld_50goals_seed3.json
$PY -m sb3_trmrl evaluate benchmarks/runs_fresh_n20/trmrl/TrMRL-ML1-Reach-v0_2/model.zip TrMRL-ML1-Reach-v0 --protocol paper_metaworld --n-tasks 50 --output benchmarks/results/ml1_reach_fresh.final_paper_metaworld_50goals_seed2.json
# the memoryless MLP baseline on the id (session 13), both tests:
$PY benchmarks/learning.py TrMRL-ML1-Reach-Fresh-v0 --budget 2000000 --runs mlp:0 --runs-folder benchmarks/runs_reach_fresh_s4 --output benchmarks/results/ml1_reach_fresh_mlp.json
# session 14: TrMRL on ML1-Push with fresh goals (Reach-Fresh's kwargs); stopped with Ctrl-C after its 800k checkpoint
# (127 env steps/s here; 2 M ~4.4 h), rerunning resumes it. Its 800k checkpoint under both meta-tests:
$PY benchmarks/learning.py TrMRL-ML1-Push-v0 --budget 2000000 --env-kwargs "train_goals:'fresh'" episodes_per_trial:1 n_transitions:20 --runs trmrl:0 --runs-folder benchmarks/runs_push_fresh --output benchmarks/results/ml1_push_fresh.json
$PY -m sb3_trmrl evaluate benchmarks/runs_push_fresh/trmrl/TrMRL-ML1-Push-v0_0/checkpoints/rl_model_800000_steps.zip TrMRL-ML1-Push-v0 --features --output benchmarks/runs_push_fresh/trmrl/TrMRL-ML1-Push-v0_0/meta_test.json
cp benchmarks/runs_push_fresh/trmrl/TrMRL-ML1-Push-v0_0/meta_test.json benchmarks/results/ml1_push_fresh.checkpoint_800k.json
$PY -m sb3_trmrl evaluate benchmarks/runs_push_fresh/trmrl/TrMRL-ML1-Push-v0_0/checkpoints/rl_model_800000_steps.zip TrMRL-ML1-Push-v0 --protocol paper_metaworld --output benchmarks/results/ml1_push_fresh.checkpoint_800k_paper_metaworld.json
$PY -m sb3_trmrl plot benchmarks/runs_push_fresh/trmrl/TrMRL-ML1-Push-v0_0
# session 15: the same run resumed from 800k (rerunning the learning.py line above), stopped after its 1.5 M
# checkpoint (93-130 env steps/s here), which was meta-tested; where the puck ends up, at 800k and 1.5 M:
R=benchmarks/runs_push_fresh/trmrl/TrMRL-ML1-Push-v0_0
$PY -m sb3_trmrl evaluate $R/checkpoints/rl_model_1500000_steps.zip TrMRL-ML1-Push-v0 --features --output $R/meta_test.json
cp $R/meta_test.json benchmarks/results/ml1_push_fresh.checkpoint_1500k.json
$PY -m sb3_trmrl evaluate $R/checkpoints/rl_model_1500000_steps.zip TrMRL-ML1-Push-v0 --protocol paper_metaworld --output benchmarks/results/ml1_push_fresh.checkpoint_1500k_paper_metaworld.json
$PY benchmarks/closest_approach.py $R --n-tasks 20 --model $R/checkpoints/rl_model_1500000_steps.zip --output benchmarks/results/ml1_push_fresh.checkpoint_1500k.closest.json
$PY benchmarks/closest_approach.py $R --n-tasks 20 --model $R/checkpoints/rl_model_800000_steps.zip --output benchmarks/results/ml1_push_fresh.checkpoint_800k.closest.json
$PY benchmarks/closest_approach.py $R --n-tasks 1 --model $R/checkpoints/rl_model_1500000_steps.zip --output benchmarks/results/ml1_push_fresh.checkpoint_1500k.closest_1task.json
$PY -m sb3_trmrl plot $R
cp $R/plots/learning_curve.png benchmarks/results/ml1_push_fresh.learning.png
# session 16: resumed from 1.6 M (the learning.py line above) to 2 M (1.6-2 M in 3977 s, ~100 steps/s); it then
# evaluated the final model (ml1_push_fresh.json, its plots). Where the puck ends up at 2 M:
$PY benchmarks/closest_approach.py $R --n-tasks 20 --output benchmarks/results/ml1_push_fresh.closest.json
$PY benchmarks/closest_approach.py $R --n-tasks 1 --output benchmarks/results/ml1_push_fresh.closest_1task.json
# the memoryless MLP on the same fresh goals, the yardstick (started in session 16, stopped at 800k and 1 M, finished in
# session 17: 9031 s of training at 209-263 steps/s; the line writes both methods into ml1_push_fresh.json), then
# where its puck ends up:
$PY benchmarks/learning.py TrMRL-ML1-Push-v0 --budget 2000000 --env-kwargs "train_goals:'fresh'" episodes_per_trial:1 n_transitions:20 --runs trmrl:0 mlp:0 --runs-folder benchmarks/runs_push_fresh --output benchmarks/results/ml1_push_fresh.json
$PY benchmarks/closest_approach.py benchmarks/runs_push_fresh/mlp/TrMRL-ML1-Push-v0_0 --n-tasks 20 --output benchmarks/results/ml1_push_fresh.mlp.closest.json
# session 17: TrMRL on ML1-Reach's own 50 goals at ppo.yml's 5 M budget (the entry as shipped, never run to 5 M);
# 180-260 steps/s on this machine (~6.3 h), trained in segments: stopped by hand after its 600k, 800k (session 17) and
# 1.1 M and 1.3 M (session 18) checkpoints, then with --max-time (the line below, rerun until it exits 0; it exits 75
# while unfinished), which also checkpoints after the policy update: it stopped itself at 2.52 M (session 18, ~200
# steps/s) and at 3.9 M and 4.12 M (session 19, --max-time 7800
# then 1320: 165-176 steps/s, up to 14 % CPU steal); it finished in session 20 (--max-time 8400, 4.12 M -> 5 M
# at ~210 steps/s, then its evaluation: under 5 min), 25866 s of training in all, and wrote ml1_reach_5m.*
$PY benchmarks/learning.py TrMRL-ML1-Reach-v0 --budget 5000000 --runs trmrl:0 --runs-folder benchmarks/runs_reach_5m --output benchmarks/results/ml1_reach_5m.json --max-time 2h
