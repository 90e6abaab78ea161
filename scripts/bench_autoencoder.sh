#!/usr/bin/env bash
# Autoencoder training step (docs/performance.md, "Autoencoder training
# step"): seconds per step of 64 seven-frame windows on 2 threads (the
# shipped config trains on 32; the bench keeps 64 to compare), for the
# shipped net (configs/models/autoencoder.yaml), the same at the lean net's
# full widths, and the first, thesis-literal net that old runs used (raw
# depth, 5x5 stride-2 first layer, 7 decoded masks, MSE, no micro-batches),
# each one epoch of a 16-scene grasp file (30 steps; the figure is the
# epoch's training seconds / steps), ROUNDS rounds in turn; then the
# PyTorch-Python reference of the shipped net (scripts/bench_autoencoder_reference.py)
# with its FLOP count and the sgemm rate measured in the same run.
# Every variant but `shipped_skips` runs without the decoder's skip connections
# (model.skips=false); `shipped_skips` is the shipped config as shipped (with
# them). The PyTorch-Python reference runs both: pytorch.json without skips,
# pytorch_skips.json with them (--skips), each against its teleintent row.
# Usage: scripts/bench_autoencoder.sh [ROUNDS=1] [OUT=experiments/bench/autoencoder]
set -euo pipefail
cd "$(dirname "$0")/.."
ROUNDS=${1:-1}
OUT=${2:-experiments/bench/autoencoder}
BIN=build/teleintent
[ -x "$BIN" ] || { echo "bench_autoencoder: $BIN missing; build first (scripts/setup.sh)" >&2; exit 1; }
mkdir -p "$OUT"
rm -rf "$OUT/runs"
DATA="$OUT/g16.h5"
[ -f "$DATA" ] || "$BIN" simulate -q --config configs/sim/grasp.yaml --set sim.scenes=16 --set sim.splits.test_scenes=2 \
  --set sim.splits.val_scenes=2 --out "$DATA"
FIRST=(--set data.input=depth --set data.flip=false --set data.shift_px=0 --set model.space_to_depth=false
       --set model.batch_norm=false --set model.coords=false --set model.feature_relu=true --set model.decode_last=false
       --set model.frame_chunk=0 --set model.loss=mse --set model.c1=16 --set model.c2=32 --set model.c3=64 --set model.c4=64)
FULL=(--set model.c1=16 --set model.c2=32 --set model.c3=64 --set model.c4=64)
for r in $(seq 1 "$ROUNDS"); do
  for v in shipped shipped_skips full_width first_net; do
    case $v in
      shipped) extra=() ;;
      shipped_skips) extra=(--set model.skips=true) ;;
      full_width) extra=("${FULL[@]}") ;;
      first_net) extra=("${FIRST[@]}") ;;
    esac
    echo "== round $r $v" >&2
    "$BIN" train -q --config configs/models/autoencoder.yaml --set data.file="$DATA" --set train.epochs=1 --set train.batch_size=64 --threads 2 \
      --set model.skips=false "${extra[@]}" --run-dir "$OUT/runs/r$r-$v" >/dev/null
  done
done
HAVE_TORCH=1
/usr/bin/python3 -c 'import torch' 2>/dev/null || HAVE_TORCH=0
{
  echo "variant,round,steps,train_seconds,seconds_per_step"
  for d in "$OUT"/runs/r*; do
    n=$(basename "$d"); r=${n%%-*}; v=${n#*-}
    tail -1 "$d/metrics.csv" | awk -F, -v v="$v" -v r="${r#r}" '{printf "%s,%s,%d,%.2f,%.4f\n", v, r, $2, $8, $8 / $2}'
  done
} >"$OUT/teleintent.csv"
cat "$OUT/teleintent.csv"
if [ "$HAVE_TORCH" = 1 ]; then
  OMP_NUM_THREADS=2 /usr/bin/python3 scripts/bench_autoencoder_reference.py --threads 2 | tee "$OUT/pytorch.json"
  OMP_NUM_THREADS=2 /usr/bin/python3 scripts/bench_autoencoder_reference.py --threads 2 --skips | tee "$OUT/pytorch_skips.json"
  OMP_NUM_THREADS=2 /usr/bin/python3 scripts/bench_autoencoder_reference.py --threads 2 --first-net --channels 16,32,64,64 \
    --steps 5 | tee "$OUT/pytorch_first_net.json"
else
  echo "bench_autoencoder: /usr/bin/python3 cannot import torch: the PyTorch-Python rows are skipped (scripts/setup.sh --bench)" >&2
fi
echo "commit $(git rev-parse --short HEAD 2>/dev/null || echo unknown)" >"$OUT/commit.txt"
