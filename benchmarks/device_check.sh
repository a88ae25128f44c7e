#!/usr/bin/env bash
# The checks that need a GPU, as one short run on a lent device machine (it has PyTorch but none of our other
# dependencies, and no network): the CUDA tests (-m gpu), then the policies' training throughput on the GPU and, on
# the same machine, on its CPU (benchmarks/policy_throughput.py, HalfCheetahVel, 8 envs stepping on the CPU).
#   here, once:   make device-wheels    (the Python 3.12 wheels it lacks, into .whl/, ~11 MB; .whl/ is git-ignored)
#   device tool:  run(command="bash benchmarks/device_check.sh", carry=[".whl"], timeout_s=540)
# Writes device_check.log, throughput_cuda.json and throughput_cpu.json to $OUT (the device tool brings them back).
set -uo pipefail
OUT=${OUT:-/tmp/device_check}
PY=${PY:-python3}
WHEELS=${WHEELS:-.whl}
mkdir -p "$OUT"
if [ -d "$WHEELS" ]; then
  "$PY" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site "$WHEELS"/*.whl || exit 1
  export PYTHONPATH=/tmp/site
fi
export PYTHONPATH=${PYTHONPATH:+$PYTHONPATH:}$PWD PYTHONUNBUFFERED=1 MUJOCO_GL=egl
{
  status=0
  nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv || true
  "$PY" -c "import torch, sb3_trmrl; print('torch', torch.__version__, 'cuda', torch.cuda.is_available(), 'sb3_trmrl', sb3_trmrl.__version__)"
  "$PY" -m pytest -q -p no:cacheprovider -m gpu -rs tests/test_policies.py || status=1
  for device in cuda cpu; do
    "$PY" benchmarks/policy_throughput.py --iterations 2 --device "$device" --methods trmrl trmrl_cpu ppo_mlp recurrent_ppo \
      --output "$OUT/throughput_$device.json" || status=1
  done
  exit $status
} 2>&1 | tee "$OUT/device_check.log"
exit "${PIPESTATUS[0]}"
