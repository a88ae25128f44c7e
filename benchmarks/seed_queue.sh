#!/usr/bin/env bash
# The plain training runs that add seeds to the results record and train the shipped agents (trained_agents/),
# one learning.py call per run, each writing its own piece (benchmarks/merge_reports.py joins the pieces into an
# env's report). One torch thread, so that a second core stays free; every line is resumable (a finished run is
# skipped, a killed one continues from its last checkpoint, 100k steps apart). Start it in the background:
#   nohup benchmarks/seed_queue.sh > seed_queue.out 2>&1 &
set -u
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
OUT=benchmarks/results
export OMP_NUM_THREADS=1
run() {  # ENV_ID BUDGET METHOD:SEED RUNS_FOLDER OUTPUT [more learning.py args]
    local env=$1 budget=$2 run=$3 folder=$4 output=$5
    shift 5
    echo "== $(date -u +%FT%TZ) $env $run"
    $PY benchmarks/learning.py "$env" --budget "$budget" --runs "$run" --runs-folder "$folder" --output "$output" "$@" \
        || echo "== $env $run failed with status $?"
}
run TrMRL-PointGoal-v0 200000 trmrl:0 benchmarks/runs_pointgoal $OUT/pointgoal/agent_seed0.json
run TrMRL-HalfCheetahVel-v0 2000000 trmrl:0 benchmarks/runs_halfcheetahvel $OUT/halfcheetahvel/trmrl_seed0.json \
    --ood "velocity_range:(3,4)"
# HalfCheetahVel's baselines had 3 seeds: against TrMRL's 5, no test can go below p = 0.036, 0.107 after Holm
for seed in 3 4; do
    for method in mlp oracle; do
        run TrMRL-HalfCheetahVel-v0 2000000 $method:$seed benchmarks/runs_halfcheetahvel \
            $OUT/halfcheetahvel/${method}_seed$seed.json --ood "velocity_range:(3,4)"
    done
done
run TrMRL-HalfCheetahDir-v0 2000000 trmrl:1 benchmarks/runs_halfcheetahdir $OUT/halfcheetahdir/trmrl_seed1.json
run TrMRL-AntDir-v0 2000000 trmrl:1 benchmarks/runs_antdir $OUT/antdir/trmrl_seed1.json
run TrMRL-HalfCheetahDir-v0 2000000 trmrl:2 benchmarks/runs_halfcheetahdir $OUT/halfcheetahdir/trmrl_seed2.json
run TrMRL-AntDir-v0 2000000 trmrl:2 benchmarks/runs_antdir $OUT/antdir/trmrl_seed2.json
for seed in 1 2; do
    for method in mlp oracle; do
        run TrMRL-HalfCheetahDir-v0 2000000 $method:$seed benchmarks/runs_halfcheetahdir \
            $OUT/halfcheetahdir/${method}_seed$seed.json
        run TrMRL-AntDir-v0 2000000 $method:$seed benchmarks/runs_antdir $OUT/antdir/${method}_seed$seed.json
    done
done
run TrMRL-ML1-Reach-Fresh-v0 2000000 trmrl:0 benchmarks/runs_reach_fresh $OUT/ml1_reach/agent_seed0.json
echo "== $(date -u +%FT%TZ) done"
