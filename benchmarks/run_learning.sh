#!/usr/bin/env bash
# The commands behind benchmarks/results/README.md, one per result file, with zoo_configs/ as they are. Each line is
# resumable (a finished run is skipped, an interrupted one continues from its checkpoint) and rewrites its JSON from
# every finished run it lists. They take from minutes (PointGoal) to days (all of them) on 2 cores: run the one you need.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
OUT=benchmarks/results

# A line with --max-time exits with status 75 at its time limit, with a checkpoint: run it again until it is done.
resumable() {
    local status
    while true; do
        "$@" && return 0 || status=$?
        [ "$status" -eq 75 ] || return "$status"
        echo "run_learning.sh: time limit reached, resuming" >&2
    done
}

# PointGoal: make main's settings, 5 seeds
$PY benchmarks/learning.py TrMRL-PointGoal-v0 --budget 200000 --runs trmrl:0,1,2,3,4 --runs-folder benchmarks/runs_pointgoal \
    --output $OUT/pointgoal/trmrl.json
# HalfCheetahVel: TrMRL, the baselines and the out-of-distribution test
$PY benchmarks/learning.py TrMRL-HalfCheetahVel-v0 --budget 2000000 --runs trmrl:0,1,2,3,4 mlp:0,1,2 oracle:0,1,2 rl2:0,1 \
    --ood "velocity_range:(3,4)" --runs-folder benchmarks/runs_halfcheetahvel --output $OUT/halfcheetahvel/main.json
# HalfCheetahDir and AntDir
$PY benchmarks/learning.py TrMRL-HalfCheetahDir-v0 --budget 2000000 --runs trmrl:0 mlp:0 oracle:0 \
    --runs-folder benchmarks/runs_halfcheetahdir --output $OUT/halfcheetahdir/main.json
$PY benchmarks/learning.py TrMRL-AntDir-v0 --budget 2000000 --runs trmrl:0 mlp:0 oracle:0 \
    --runs-folder benchmarks/runs_antdir --output $OUT/antdir/main.json
# ML1-Reach on ML1's own goals (2 M, and the entry's 5 M) and on fresh goals
$PY benchmarks/learning.py TrMRL-ML1-Reach-v0 --budget 2000000 --runs trmrl:0 mlp:0 oracle:0 \
    --runs-folder benchmarks/runs_reach --output $OUT/ml1_reach/ml1_goals_2m.json
resumable $PY benchmarks/learning.py TrMRL-ML1-Reach-v0 --budget 5000000 --runs trmrl:0 --max-time 2.5h \
    --runs-folder benchmarks/runs_reach_5m --output $OUT/ml1_reach/ml1_goals_5m.json
$PY benchmarks/learning.py TrMRL-ML1-Reach-Fresh-v0 --budget 2000000 --runs trmrl:0,1,2 \
    --runs-folder benchmarks/runs_reach_fresh --output $OUT/ml1_reach/fresh_seeds012.json
$PY benchmarks/learning.py TrMRL-ML1-Reach-Fresh-v0 --budget 2000000 --runs trmrl:3,4 \
    --runs-folder benchmarks/runs_reach_fresh --output $OUT/ml1_reach/fresh_seeds34.json
$PY benchmarks/learning.py TrMRL-ML1-Reach-Fresh-v0 --budget 2000000 --runs mlp:0 \
    --runs-folder benchmarks/runs_reach_fresh --output $OUT/ml1_reach/fresh_mlp.json
# ML1-Push: oracle and MLP on ML1's goals, TrMRL and the MLP on fresh goals
$PY benchmarks/learning.py TrMRL-ML1-Push-v0 --budget 2000000 --runs oracle:0 mlp:0 \
    --runs-folder benchmarks/runs_push --output $OUT/ml1_push/ml1_goals_2m.json
resumable $PY benchmarks/learning.py TrMRL-ML1-Push-v0 --budget 2000000 --runs trmrl:0 mlp:0 --max-time 2.5h \
    --env-kwargs "train_goals:'fresh'" episodes_per_trial:1 n_transitions:20 \
    --runs-folder benchmarks/runs_push_fresh --output $OUT/ml1_push/fresh_2m.json
# The ablation studies (Appendix D): each call works through its grid (resumable, shareable), then writes its report;
# the references are the HalfCheetahVel section's memoryless and oracle MLPs (halfcheetahvel/main.json, 2 M steps)
for study in tfixup window heads; do
    $PY -m sb3_trmrl ablate $study TrMRL-HalfCheetahVel-v0 --seeds 0,1 --budget 1000000 \
        --log-folder benchmarks/runs_ablations --storage benchmarks/runs_ablations/ablations.log
    $PY -m sb3_trmrl ablate $study TrMRL-HalfCheetahVel-v0 --seeds 0,1 --budget 1000000 \
        --log-folder benchmarks/runs_ablations --storage benchmarks/runs_ablations/ablations.log \
        --report $OUT/ablations/${study}_halfcheetahvel.json \
        --reference "memoryless MLP, 2 M steps=-204.9" --reference "oracle MLP (sees the velocity), 2 M steps=-128.0"
done
# The layers study and the Reach-Fresh window study: their grids are in the committed journals of
# $OUT/ablations/storage/ (each report rebuilds from its journal alone); two copies of benchmarks/ablation_worker.sh,
# one torch thread each, ran them side by side (12 layers on this 2-core machine: 2 x 210 env steps/s against 296
# for one worker with two threads) and wrote the reports; points were queued largest first by hand, e.g.
#   AblationStudy(...).open().enqueue_trial({"variant": "12", "seed": 0})
PY=$PY benchmarks/ablation_worker.sh &
PY=$PY benchmarks/ablation_worker.sh
wait
# Seeds added by benchmarks/seed_queue.sh (one learning.py piece per run), then the statistics of the main tables
# (TrMRL against each baseline per env, benchmarks/results/main_statistics.json) from every report and piece
benchmarks/seed_queue.sh
# HalfCheetahDir's and AntDir's seeds as one report each (their adaptation plots: mean and std over seeds)
D=$OUT/halfcheetahdir
$PY benchmarks/merge_reports.py $D/main.json $D/{trmrl_seed1,trmrl_seed2,trmrl_seed3}.json \
    $D/{mlp_seed1,mlp_seed2,mlp_seed3,mlp_seed4,oracle_seed1,oracle_seed2}.json --output $D/all_seeds.json
A=$OUT/antdir
$PY benchmarks/merge_reports.py $A/main.json $A/{trmrl_seed1,trmrl_seed2}.json $A/{mlp_seed1,mlp_seed2,mlp_seed3,oracle_seed1,oracle_seed2}.json \
    --output $A/all_seeds.json
H=$OUT/halfcheetahvel
$PY benchmarks/main_statistics.py --output $OUT/main_statistics.json --env PointGoal $OUT/pointgoal/trmrl.json \
    --env HalfCheetahVel $H/main.json $H/mlp_seed3.json $H/oracle_seed3.json $H/mlp_seed4.json $H/oracle_seed4.json $H/rl2_seed2.json \
    --env HalfCheetahDir $D/all_seeds.json \
    --env AntDir $A/all_seeds.json
