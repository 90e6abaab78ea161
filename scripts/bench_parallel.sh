#!/usr/bin/env bash
# Data-parallel training throughput on this machine (docs/performance.md,
# "Data-parallel training"): the Beta-LSTM of configs/models/beta_lstm.yaml
# (batch 512) on the default dataset, EPOCHS epochs in each of three set-ups,
# run one after the other in this one invocation:
#   1 rank x 1 thread, 1 rank x 2 threads (intra_op 2 with blas 1, and both
#   2, which oversubscribes 2 cores), 2 ranks x 1 thread (--nproc 2); and
#   1 rank x 1 thread and 2 ranks x 1 thread again with torch::nn::LSTM
#   (model.fused_lstm: false), whose steps cost 1.8x more compute.
# Training samples per second are rows / train_seconds of each epoch
# (metrics.csv; validation and checkpoints excluded). The four set-ups run in
# turn, ROUNDS times (so that drift on the machine hits all of them alike);
# each figure is the median over rounds of the median over epochs 2..E, with
# the range over rounds. All-reduce time comes from the comm_seconds column.
# Usage: scripts/bench_parallel.sh [EPOCHS=4] [ROUNDS=3] [OUT=experiments/bench/parallel]
set -euo pipefail
cd "$(dirname "$0")/.."
EPOCHS=${1:-4}
ROUNDS=${2:-3}
OUT=${3:-experiments/bench/parallel}
BIN=build/teleintent
PY=/usr/bin/python3
[ -x "$BIN" ] || { echo "bench_parallel: $BIN missing; build first (scripts/setup.sh)" >&2; exit 1; }
[ -f data/pick_place.h5 ] || "$BIN" simulate -q --config configs/sim/pick_place.yaml
rm -rf "$OUT/runs"
mkdir -p "$OUT/runs"
common=(train -q --config configs/models/beta_lstm.yaml --set data.file=data/pick_place.h5 --set train.epochs="$EPOCHS" --set train.patience=100000)
run() {  # name, extra args...
  local name=$1
  shift
  echo "== $name" >&2
  "$BIN" "${common[@]}" --run-dir "$OUT/runs/$name" "$@" >"$OUT/runs/$name.out"
}
for r in $(seq 1 "$ROUNDS"); do
  run "r$r-1rank_1thread" --set compute_threads.intra_op=1 --set compute_threads.blas=1
  run "r$r-1rank_2threads" --set compute_threads.intra_op=2 --set compute_threads.blas=1
  run "r$r-1rank_2x2threads" --set compute_threads.intra_op=2 --set compute_threads.blas=2
  run "r$r-2ranks_1thread" --nproc 2
  run "r$r-1rank_1thread_nnlstm" --set compute_threads.intra_op=1 --set compute_threads.blas=1 --set model.fused_lstm=false
  run "r$r-2ranks_1thread_nnlstm" --nproc 2 --set model.fused_lstm=false
done
"$PY" - "$OUT" "$EPOCHS" "$ROUNDS" "$(git rev-parse --short HEAD 2>/dev/null || echo unknown)" <<'PYEOF'
import csv, statistics, sys, os, platform, datetime
out, epochs, rounds, commit = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
med = statistics.median
rows = []
for name, label in [("1rank_1thread", "1 rank x 1 thread"), ("1rank_2threads", "1 rank x 2 threads (intra_op 2, blas 1)"),
                    ("1rank_2x2threads", "1 rank x 2 threads (intra_op 2, blas 2)"),
                    ("2ranks_1thread", "2 ranks x 1 thread (--nproc 2)"),
                    ("1rank_1thread_nnlstm", "1 rank x 1 thread, torch::nn::LSTM"),
                    ("2ranks_1thread_nnlstm", "2 ranks x 1 thread, torch::nn::LSTM")]:
    rate, step, comm = [], [], []
    for r in range(1, rounds + 1):
        with open(os.path.join(out, "runs", f"r{r}-{name}", "metrics.csv")) as f:
            m = list(csv.DictReader(f))
        use = m[1:] if len(m) > 1 else m
        steps = int(m[0]["step"])  # steps per epoch
        rate.append(med(float(e["rows"]) / float(e["train_seconds"]) for e in use))
        step.append(med(float(e["train_seconds"]) / steps for e in use))
        comm.append(med(float(e["comm_seconds"]) / float(e["train_seconds"]) for e in use))
    rows.append((label, med(rate), min(rate), max(rate), med(step), med(comm)))
base = rows[0][1]
lines = ["# Data-parallel training throughput", "",
         f"Produced by `scripts/bench_parallel.sh {epochs} {rounds}` at commit {commit} on {platform.node()} "
         f"({os.cpu_count()} cores), {datetime.date.today()}. Beta-LSTM of configs/models/beta_lstm.yaml "
         f"(hidden 100, look-back 7, batch 512) on data/pick_place.h5. Each figure: median over {rounds} rounds "
         f"of the median over epochs 2..{epochs}; the range is over rounds.", "",
         "| set-up | samples/s (median) | range over rounds | ratio to 1 rank x 1 thread (same LSTM) | ms per step | all-reduce share |",
         "|---|---|---|---|---|---|"]
for k, (label, rate, lo, hi, step, comm) in enumerate(rows):
    b = rows[4][1] if k >= 4 else base  # the torch::nn::LSTM rows against their own 1-rank run
    lines.append(f"| {label} | {rate:.0f} | {lo:.0f}-{hi:.0f} | {rate / b:.2f}x | {1000 * step:.1f} | {100 * comm:.1f} % |")
lines.append("")
lines.append(f"2 ranks x 1 thread vs 1 rank x 2 threads (intra_op 2, blas 1): {rows[3][1] / rows[1][1]:.2f}x. "
             "The all-reduce share is the time a rank spends inside the gradient and metric all-reduces, "
             "waiting for the slower rank included.")
open(os.path.join(out, "REPORT.md"), "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
PYEOF
