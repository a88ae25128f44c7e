#!/bin/bash
# One worker of the layers study (HalfCheetahVel) and then of the window study (ML1-Reach-Fresh), the two ablation
# grids whose journals are committed in benchmarks/results/ablations/storage/. On a 2-core machine start two:
#   nohup benchmarks/ablation_worker.sh > worker1.out 2>&1 &
#   nohup benchmarks/ablation_worker.sh > worker2.out 2>&1 &
# Each runs one point per process (so that every point runs the newest code) with one torch thread (two such
# workers finish more points per hour than one with two threads), until its grid has no untried or queued point;
# then it writes the grid's report (run_learning.sh has the same commands). On the last grid it first waits (--wait)
# while the other worker runs its last point, and takes that point over if its worker dies, so that the report holds
# the whole grid. A kill costs the point in flight its progress since its last checkpoint, or all of it where the run
# folders are lost: the journal keeps the rest.
set -u
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
STORE=benchmarks/results/ablations/storage
export OMP_NUM_THREADS=1
work() {  # STUDY ENV_ID BUDGET JOURNAL [--wait]
    local last retry=--retry-failed  # the first call queues again the points a stop left failed; later ones do not,
    while true; do                    # so that a point that always fails stops after its retries
        last=$($PY -m sb3_trmrl ablate "$1" "$2" --seeds 0,1 --budget "$3" --log-folder benchmarks/runs_ablations \
            --storage "$4" --max-points 1 $retry ${5:-} 2>&1 | tee /dev/stderr | tail -n 1)
        retry=
        case "$last" in *"this call ran 0"*) return 0 ;; *"this call ran"*) ;; *) return 1 ;; esac
    done
}
work layers TrMRL-HalfCheetahVel-v0 1000000 $STORE/layers_halfcheetahvel.log || exit 1
$PY -m sb3_trmrl ablate layers TrMRL-HalfCheetahVel-v0 --seeds 0,1 --budget 1000000 --log-folder benchmarks/runs_ablations \
    --storage $STORE/layers_halfcheetahvel.log --report benchmarks/results/ablations/layers_halfcheetahvel.json \
    --reference "memoryless MLP, 2 M steps=-204.9" --reference "oracle MLP (sees the velocity), 2 M steps=-128.0"
work window TrMRL-ML1-Reach-Fresh-v0 500000 $STORE/window_reach_fresh.log --wait || exit 1
$PY -m sb3_trmrl ablate window TrMRL-ML1-Reach-Fresh-v0 --seeds 0,1 --budget 500000 --log-folder benchmarks/runs_ablations \
    --storage $STORE/window_reach_fresh.log --report benchmarks/results/ablations/window_reach_fresh.json \
    --reference "memoryless MLP, 2 M steps=0.15"  # ml1_reach/fresh_mlp.json
