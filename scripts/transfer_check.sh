#!/usr/bin/env bash
# Scores trained runs on data from a second, independently written simulator
# (scripts/independent_sim/, docs/transfer.md): written from BRIEF.md §2-3 and
# the thesis alone, by an author who never read src/teleintent/sim, with scene
# choices and operator styles of its own. It answers whether a learned model
# beats its baseline on data that no part of this project was tuned on.
#   1. generates OUT/a_brief.h5 (300 episodes, seed 11), OUT/a_mixed.h5 (300,
#      seed 12, six styles of its own), OUT/b_brief.h5 and OUT/b_mixed.h5
#      (10 scenes = 80 episodes each, seeds 21, 22), unless present;
#   2. runs `teleintent eval` on each (split all) with the newest runs of
#      RUNS_DIR (beta_lstm + blended_mlp, lstm_mdn), run folders under RUNS_DIR;
#   3. prints each evaluation's headline lines, and writes them with the
#      commit and the command to OUT/TRANSFER-{both|target|grasp}.md (written
#      whole, then renamed).
# Needs /usr/bin/python3 with numpy and h5py (scripts/setup.sh --bench).
# Usage: scripts/transfer_check.sh OUT [RUNS_DIR [target|grasp|both]]
#   RUNS_DIR default experiments/runs; the third argument (default both)
#   limits it to one task: its files are generated and scored, the others not.
set -euo pipefail
usage="usage: scripts/transfer_check.sh OUT [RUNS_DIR [target|grasp|both]]"
[ $# -ge 1 ] && [ $# -le 3 ] || { echo "$usage" >&2; exit 2; }
[ -n "$1" ] && [ -n "${2-x}" ] || { echo "transfer_check: expected a folder, got ''" >&2; exit 2; }
TASKS=${3:-both}
case "$TASKS" in target | grasp | both) ;; *) echo "transfer_check: task: expected target, grasp or both, got '$TASKS'" >&2; exit 2 ;; esac
want() { [ "$TASKS" = both ] || [ "$TASKS" = "$1" ]; }
ROOT=$(cd "$(dirname "$0")/.." && pwd)
OUT=$(realpath -m -- "$1")                              # relative to where it is called from
RUNS=$(realpath -m -- "${2:-$ROOT/experiments/runs}")
cd "$ROOT"
BIN=build/teleintent
PY=/usr/bin/python3
[ -x "$BIN" ] || { echo "transfer_check: $BIN missing; build first (scripts/setup.sh)" >&2; exit 1; }
"$PY" -c 'import numpy, h5py' 2>/dev/null ||
  { echo "transfer_check: $PY lacks numpy or h5py (scripts/setup.sh --bench installs them)" >&2; exit 1; }
[ -d "$RUNS" ] || { echo "transfer_check: $RUNS: not a folder of runs" >&2; exit 2; }
mkdir -p "$OUT"

make_file() {  # SCRIPT NAME SEED STYLE SIZE_FLAG SIZE
  [ -f "$OUT/$2.h5" ] && return 0
  "$PY" "scripts/independent_sim/$1.py" --out "$OUT/$2.h5" --seed "$3" --style "$4" "$5" "$6" >"$OUT/$2.log" 2>&1 ||
    { echo "transfer_check: generating $OUT/$2.h5 failed, see $OUT/$2.log" >&2; exit 1; }
}
if want target; then
  make_file pick_place a_brief 11 brief --episodes 300
  make_file pick_place a_mixed 12 mixed --episodes 300
fi
if want grasp; then
  make_file grasp b_brief 21 brief --scenes 10
  make_file grasp b_mixed 22 mixed --scenes 10
fi

score() {  # CONFIG NAME FILE
  echo "== $(basename "$3")"
  "$BIN" eval --config "$1" --threads 2 --set runs_dir="$RUNS" --set name="$2" --set eval.file="$3" \
    --set eval.split=all --set eval.plots=false >"$OUT/$2.log" 2>&1 ||
    { echo "transfer_check: eval of $3 failed, see $OUT/$2.log" >&2; exit 1; }
  grep -E '(info scoring|^episodes|^LSTM model |^Baseline method |^Blended model|^Network|^Ray baseline|^palm cosine|^network - ray|^report)' "$OUT/$2.log"
}
trap 'rm -f "$OUT/TRANSFER-$TASKS.md.tmp"' EXIT   # a failed evaluation leaves no partial report
{
  echo "# Transfer to an independently written simulator"
  echo
  echo "Command: scripts/transfer_check.sh $*"
  echo "Commit: $(git rev-parse --short=12 HEAD 2>/dev/null || echo unknown)$(git diff --quiet HEAD 2>/dev/null || echo ' (with local changes)')"
  echo "Runs: $RUNS (newest beta_lstm, blended_mlp, lstm_mdn); docs/transfer.md says what this is."
  kinds=()
  want target && kinds+=(beta_lstm blended_mlp)
  want grasp && kinds+=(lstm_mdn)
  for kind in "${kinds[@]}"; do
    run=$(find "$RUNS" -maxdepth 1 -type d -name "$kind-*" | sort | tail -n 1)
    [ -n "$run" ] || { echo "- no $kind run in $RUNS"; continue; }
    echo "- $(basename "$run"): trained at commit $(cat "$run/git_commit.txt" 2>/dev/null || echo unknown)"
  done
  echo
  echo '```'
  if want target; then
    score configs/eval/pick_place.yaml transfer_a_brief "$OUT/a_brief.h5"
    score configs/eval/pick_place.yaml transfer_a_mixed "$OUT/a_mixed.h5"
  fi
  if want grasp; then
    score configs/eval/grasp.yaml transfer_b_brief "$OUT/b_brief.h5"
    score configs/eval/grasp.yaml transfer_b_mixed "$OUT/b_mixed.h5"
  fi
  echo '```'
} >"$OUT/TRANSFER-$TASKS.md.tmp"
mv "$OUT/TRANSFER-$TASKS.md.tmp" "$OUT/TRANSFER-$TASKS.md"
cat "$OUT/TRANSFER-$TASKS.md"
