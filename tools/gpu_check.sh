#!/usr/bin/env bash
# The GPU speed check of issue 13, in under 8 minutes on one H100:
#   1. tools/bench.py --device cuda --bf16 --channels-last (model and precision sections)
#   2. the same with --compile (model section; cut off by its timeout if compiling is slow)
#   3. a 300-step training of the paper's shapes (+experiment=kitti_paper: FlowNetS width 1,
#      11-frame windows of 1280x384, batch 4) on generated synthetic street data, bf16-mixed
#   4. achieved TFLOP/s of each against the device's dense bf16 peak (benchmarks.gpu_report)
#
#   tools/gpu_check.sh [--dry-run]
#
# Results go to $OUT (or ./gpu_check_out): bench_cuda.jsonl, bench_compile.jsonl,
# train_check.json and each step's log. Every step has its own timeout (the sum stays under
# 8 minutes) and a failed or cut-off step does not stop the later ones; the exit status is
# that of the report (1 when no step produced a record).
# --dry-run runs the same steps on the CPU at tiny sizes (quick bench, 4 training steps,
# no compile): it checks the plumbing in a minute, not the speed.
# PRETRAINED (default scratch) is the encoder's model.encoder.pretrained value.
set -u -o pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
OUT=${OUT:-gpu_check_out}
mkdir -p "$OUT"
export WANDB_MODE=${WANDB_MODE:-offline}
export VO_CACHE_DIR=${VO_CACHE_DIR:-$OUT/cache}
export VO_OUTPUT_DIR=${VO_OUTPUT_DIR:-$OUT/runs}
PRETRAINED=${PRETRAINED:-scratch}

if [[ "${1:-}" == "--dry-run" ]]; then
  BENCH=(--quick --device cpu)
  COMPILE_T=0
  TRAIN=(--dry-run --steps 4 --warmup 1)
  TRAIN_OVERRIDES=()
  T_BENCH=300 T_TRAIN=300
else
  BENCH=(--device cuda --bf16 --channels-last)
  COMPILE_T=110
  TRAIN=(--steps 300 --warmup 20)
  # Four 80-frame street sequences (one held out) rendered at the network's 1280x384 on the
  # machine's cores; the decoded-frame cache and 8 workers keep the loader ahead of the GPU.
  TRAIN_OVERRIDES=(
    +experiment=kitti_paper data=synthetic trainer=gpu "model.encoder.pretrained=$PRETRAINED"
    data.sequences=4 data.frames=80 data.held_out=1 data.num_workers=8 data.cache.enabled=true
  )
  T_BENCH=150 T_TRAIN=180
fi

step() {  # step NAME SECONDS CMD...: run with a timeout, log to $OUT/NAME.log, report status
  local name=$1 limit=$2
  shift 2
  local start=$SECONDS
  timeout --kill-after=10 "$limit" "$@" 2>"$OUT/$name.log"
  local rc=$?
  echo "== $name: exit $rc after $((SECONDS - start)) s (limit $limit s; log $OUT/$name.log)" >&2
  [[ $rc -eq 124 ]] && echo "   cut off by its timeout: its records so far are kept" >&2
  return 0
}

echo "== device" >&2
nvidia-smi --query-gpu=name,memory.total,clocks.max.sm,power.limit --format=csv 2>&1 >&2 || true
$PY -c "import torch; print('torch', torch.__version__, 'cuda', torch.version.cuda, \
'available', torch.cuda.is_available(), torch.cuda.get_device_name(0) \
if torch.cuda.is_available() else '')" >&2

step bench_cuda "$T_BENCH" $PY tools/bench.py "${BENCH[@]}" --only model,precision \
  >"$OUT/bench_cuda.jsonl"
if [[ $COMPILE_T -gt 0 ]]; then
  step bench_compile "$COMPILE_T" $PY tools/bench.py "${BENCH[@]}" --compile --only model \
    >"$OUT/bench_compile.jsonl"
fi
step train_check "$T_TRAIN" $PY -m benchmarks.train_check "${TRAIN[@]}" "${TRAIN_OVERRIDES[@]}" \
  >"$OUT/train_check.json"

echo "== achieved TFLOP/s" >&2
$PY -m benchmarks.gpu_report "$OUT/bench_cuda.jsonl" "$OUT/bench_compile.jsonl" \
  "$OUT/train_check.json"
