#!/usr/bin/env bash
# The plain training runs that add seeds to the results record and train the shipped agents (trained_agents/),
# one learning.py call per run, each writing its own piece (benchmarks/merge_reports.py joins the pieces into an
# env's report). One torch thread, so that a second core stays free; every line is resumable (a finished run is
# skipped, a killed one continues from its last checkpoint, 100k steps apart). Start it in the background:
#   nohup benchmarks/seed_queue.sh > seed_queue.out 2>&1 &
# Arguments, if any, are glob patterns on "ENV_ID METHOD:SEED": only the runs that match one of them run
# (benchmarks/seed_queue.sh '*Dir-v0 mlp:[12]' '*Dir-v0 oracle:[12]' '*Dir-v0 trmrl:2'); OMP_NUM_THREADS=2 gives a
# run both cores when nothing else runs.
set -u
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
OUT=benchmarks/results
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
FILTERS=("$@")
run() {  # ENV_ID BUDGET METHOD:SEED RUNS_FOLDER OUTPUT [more learning.py args]
    local env=$1 budget=$2 run=$3 folder=$4 output=$5
    shift 5
    if [ ${#FILTERS[@]} -gt 0 ]; then
        local keep=0 filter
        for filter in "${FILTERS[@]}"; do [[ "$env $run" == $filter ]] && keep=1; done
        [ $keep = 1 ] || return 0
    fi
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
# HalfCheetahDir, then AntDir: a third seed of every method (the baselines first: they are the cheap ones), then
# the seeds the exact test needs for TrMRL > MLP at Holm p < 0.05 over the env's two claims: 4 TrMRL seeds against
# 5 MLP seeds (2 / C(9, 4) = 0.016, doubled by Holm 0.032; 4 against 4 can reach only 0.057)
for env in HalfCheetahDir AntDir; do
    folder=benchmarks/runs_$(echo $env | tr '[:upper:]' '[:lower:]')
    piece=$OUT/$(echo $env | tr '[:upper:]' '[:lower:]')
    for seed in 1 2; do
        for method in mlp oracle; do
            run TrMRL-$env-v0 2000000 $method:$seed $folder $piece/${method}_seed$seed.json
        done
    done
    run TrMRL-$env-v0 2000000 trmrl:2 $folder $piece/trmrl_seed2.json
    for seed in 3 4; do
        run TrMRL-$env-v0 2000000 mlp:$seed $folder $piece/mlp_seed$seed.json
    done
    run TrMRL-$env-v0 2000000 trmrl:3 $folder $piece/trmrl_seed3.json
done
# AntDir's oracle > TrMRL is a large effect too (d 3.7 at 3 seeds): with TrMRL > MLP at 4 against 5 (the family's
# smaller p), Holm needs only 4 oracle seeds against TrMRL's 4 (0.029 < 0.05); seed 4 adds power
for seed in 3 4; do
    run TrMRL-AntDir-v0 2000000 oracle:$seed benchmarks/runs_antdir $OUT/antdir/oracle_seed$seed.json
done
# RL² on HalfCheetahVel had 2 seeds: a third, ~3.8 core-hours (ppo_lstm.yml's 8 envs)
run TrMRL-HalfCheetahVel-v0 2000000 rl2:2 benchmarks/runs_halfcheetahvel $OUT/halfcheetahvel/rl2_seed2.json \
    --ood "velocity_range:(3,4)"
# The oracle MLP still gains at 2 M steps (its 100k-step meta-tests: -141 at 1.1 M, -120 at 2 M, seed 3): one seed
# trained 10 M steps in a folder of its own shows where its curve levels off
run TrMRL-HalfCheetahVel-v0 10000000 oracle:0 benchmarks/runs_halfcheetahvel_10m $OUT/halfcheetahvel/oracle_10m_seed0.json \
    --ood "velocity_range:(3,4)"
run TrMRL-ML1-Reach-Fresh-v0 2000000 trmrl:0 benchmarks/runs_reach_fresh $OUT/ml1_reach/agent_seed0.json
echo "== $(date -u +%FT%TZ) done"
