#!/usr/bin/env bash
# Beta-LSTM training throughput on one thread (docs/performance.md, "Training
# throughput"): teleintent with the written-out LSTM (model.fused_lstm: true,
# the default), teleintent with torch::nn::LSTM (fused_lstm: false), and the
# PyTorch-Python loop of scripts/bench_train_reference.py, same architecture
# and hyperparameters (configs/models/beta_lstm.yaml: batch 512, look-back 7),
# ROUNDS rounds in turn. Figures: median over rounds of the median over epochs
# 2..E of ms per step (a step is one batch of 512 windows) and samples/s. The
# FLOP bound divides the step's GEMM FLOPs by the sgemm rate measured at the
# LSTM's recurrent shape (512 x 100 x 400) in the same run.
# Usage: scripts/bench_training.sh [EPOCHS=3] [ROUNDS=3] [OUT=experiments/bench/training]
set -euo pipefail
cd "$(dirname "$0")/.."
EPOCHS=${1:-3}
ROUNDS=${2:-3}
OUT=${3:-experiments/bench/training}
BIN=build/teleintent
PY=/usr/bin/python3
[ -x "$BIN" ] || { echo "bench_training: $BIN missing; build first (scripts/setup.sh)" >&2; exit 1; }
[ -f data/pick_place.h5 ] || "$BIN" simulate -q --config configs/sim/pick_place.yaml
rm -rf "$OUT/runs"
mkdir -p "$OUT/runs"
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
HAVE_TORCH=1
if ! "$PY" -c 'import torch' 2>/dev/null; then
  HAVE_TORCH=0
  echo "bench_training: $PY cannot import torch: the PyTorch-Python rows and the FLOP bound are skipped (install them with scripts/setup.sh --bench)" >&2
fi
for r in $(seq 1 "$ROUNDS"); do
  for f in true false; do
    echo "== round $r teleintent fused_lstm=$f" >&2
    "$BIN" train -q --config configs/models/beta_lstm.yaml --set data.file=data/pick_place.h5 --set train.epochs="$EPOCHS" \
      --set train.patience=100000 \
      --set compute_threads.intra_op=1 --set compute_threads.blas=1 --set model.fused_lstm=$f \
      --run-dir "$OUT/runs/r$r-fused_$f" >"$OUT/runs/r$r-fused_$f.out"
  done
  [ "$HAVE_TORCH" = 1 ] || continue
  echo "== round $r PyTorch-Python" >&2
  "$PY" scripts/bench_train_reference.py --epochs "$EPOCHS" --threads 1 >"$OUT/runs/r$r-python.json"
done
"$PY" - "$OUT" "$EPOCHS" "$ROUNDS" "$(git rev-parse --short HEAD 2>/dev/null || echo unknown)" <<'PYEOF'
import csv, json, statistics, sys, os, platform, datetime
out, epochs, rounds, commit = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
med = statistics.median
def cpp(name):
    ms, rate = [], []
    for r in range(1, rounds + 1):
        m = list(csv.DictReader(open(os.path.join(out, "runs", f"r{r}-{name}", "metrics.csv"))))
        use = m[1:] or m
        steps = int(m[0]["step"])
        ms.append(med(1000 * float(e["train_seconds"]) / steps for e in use))
        rate.append(med(float(e["rows"]) / float(e["train_seconds"]) for e in use))
    return med(ms), min(ms), max(ms), med(rate)
pyfiles = [os.path.join(out, "runs", f"r{r}-python.json") for r in range(1, rounds + 1)]
py = [json.load(open(f)) for f in pyfiles if os.path.exists(f)]
py_ms = [p["ms_per_step_median"] for p in py]
gflops = med(p["gflops_recurrent"] for p in py) if py else None
B, L, F, H = 512, 7, 7, 100
fwd = L * 2 * B * F * 4 * H + (L - 1) * 2 * B * H * 4 * H
bwd = (L - 1) * 2 * B * 4 * H * H * 2 + L * 2 * B * F * 4 * H  # dh and dW_hh per step, dW_ih
dense = 3 * 2 * B * (H * 50 + 50 * 20 + 20 * 2)
flops = fwd + bwd + dense
bound_ms = 1000 * flops / (gflops * 1e9) if gflops else None
rows = [("teleintent, written-out LSTM (fused_lstm: true)",) + cpp("fused_true"),
        ("teleintent, torch::nn::LSTM (fused_lstm: false)",) + cpp("fused_false")]
if py:
    rows.append(("PyTorch-Python (scripts/bench_train_reference.py)", med(py_ms), min(py_ms), max(py_ms),
                 med(p["samples_per_s_median"] for p in py)))
ref = rows[2][1] if py else None
lines = ["# Beta-LSTM training throughput, one thread", "",
         f"Produced by `scripts/bench_training.sh {epochs} {rounds}` at commit {commit} on {platform.node()} "
         f"({os.cpu_count()} cores), {datetime.date.today()}: batch 512, look-back 7, LSTM 100, dense 50/20/2, "
         f"Adam, clipping 1.0, 1 intra-op and 1 OpenBLAS thread. Median over {rounds} rounds of the median over "
         f"epochs 2..{epochs}; the range is over rounds.", "",
         "| path | ms per step | range | samples/s | vs PyTorch-Python | vs FLOP bound |", "|---|---|---|---|---|---|"]
for name, ms, lo, hi, rate in rows:
    vs_ref = f"{ref / ms:.2f}x faster" if ref else "n/a"
    vs_bound = f"{ms / bound_ms:.2f}x the bound" if bound_ms else "n/a"
    lines.append(f"| {name} | {ms:.1f} | {lo:.1f}-{hi:.1f} | {rate:.0f} | {vs_ref} | {vs_bound} |")
if not py:
    lines += ["", "PyTorch-Python rows and the FLOP bound skipped: /usr/bin/python3 cannot import torch "
              "(scripts/setup.sh --bench installs python3-torch)."]
else:
  lines += ["", f"FLOP bound: {flops / 1e6:.0f} MFLOP per step (forward {fwd / 1e6:.0f}, backward without the input "
          f"gradient {bwd / 1e6:.0f}, dense {dense / 1e6:.0f}) at the sgemm rate measured at 512 x 100 x 400, "
          f"{gflops:.1f} GFLOP/s -> {bound_ms:.1f} ms per step."]
open(os.path.join(out, "REPORT.md"), "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
PYEOF
