#!/usr/bin/env bash
# The GPU check: one prepared script of at most ~8 minutes for a machine with a CUDA GPU and PyTorch
# (it needs no network: the package is used from this tree, src/ on PYTHONPATH).
#
#   bash benchmarks/gpu_check.sh            # DEVICE=cpu bash benchmarks/gpu_check.sh: a dry run here
#
# 1. the tests marked cuda (tests/test_cuda.py: the world on CUDA plays the CPU's game, no host sync
#    in env.step, a run group on CUDA, evaluate --device cuda);
# 2. the world's throughput at E = 1 .. 65,536 worlds;
# 3. the grouped update at S = 1 .. 20 runs (run groups), float32 and bfloat16;
# 4. the estimate of `reproduce all --budget paper` on this card.
# Every step has its own time limit, so one that hangs does not take the others with it; the logs
# and the JSON lines go to $OUT (default /tmp/gpu_check).
set -uo pipefail
cd "$(dirname "$0")/.."
DEVICE=${DEVICE:-cuda}
PY=${PYTHON:-python3}
OUT=${OUT:-/tmp/gpu_check}
mkdir -p "$OUT"
export PYTHONPATH="$PWD/src${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1
step() {  # step NAME SECONDS COMMAND...: run with a time limit, log to $OUT/NAME.log, report
    local name=$1 limit=$2; shift 2
    echo "== $name (at most ${limit}s): $*"
    timeout "$limit" "$@" 2>&1 | tee "$OUT/$name.log"
    echo "== $name: exit ${PIPESTATUS[0]}"
}
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv 2>/dev/null || echo "no nvidia-smi"
$PY -c "import torch; print('torch', torch.__version__, 'cuda', torch.cuda.is_available(), torch.cuda.get_device_name() if torch.cuda.is_available() else '')"
if [ "$DEVICE" = cuda ]; then
    step tests 120 $PY -m pytest -q -p no:cacheprovider -m cuda tests/test_cuda.py tests/test_env_sync.py
    SIZES=1,64,1024,4096,16384,65536; RUN_GROUPS=1,2,5,10,20; ESTIMATE=(--figures all)
else  # a dry run of the script's steps on this machine, small
    step tests 60 $PY -m pytest -q -p no:cacheprovider -m cuda tests/test_cuda.py tests/test_env_sync.py
    SIZES=1,64; RUN_GROUPS=1,2; ESTIMATE=(--figures fig6 --seeds 2)
fi
step env 120 $PY benchmarks/env_throughput.py --device "$DEVICE" --sizes "$SIZES" --no-peers --seconds 1 --rounds 1
step group_update 150 $PY benchmarks/group_update.py --device "$DEVICE" --seeds "$RUN_GROUPS" --rounds 1
step paper_estimate 150 $PY benchmarks/paper_estimate.py --device "$DEVICE" --workers 1 --steps 10 --updates 3 "${ESTIMATE[@]}"
grep -h '^{' "$OUT"/*.log > "$OUT/summary.jsonl" 2>/dev/null
echo "logs and JSON lines in $OUT"
