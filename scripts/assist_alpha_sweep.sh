#!/usr/bin/env bash
# Oracle assistance against the robot's share (docs/assist.md, "What the
# blend costs"): `teleintent assist` on configs/assist/zoo.yaml with only the
# `none` and `oracle` rows (no trained run needed) and the ramp arbitration,
# for each assist.arbitration.alpha_max in ALPHAS, with and without the
# operator-yield factor (yield_to_operator). Prints one line per setting: the
# oracle's time saved against none over the zoo and for each style, with the
# 95 % CI of the seconds saved, its mean alpha and its collision count; the
# run folders stay under OUT.
# Usage: scripts/assist_alpha_sweep.sh [OUT=experiments/assist_alpha_sweep] [ALPHAS="0.1 0.25 0.5 0.7 0.85 1.0"]
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-experiments/assist_alpha_sweep}
ALPHAS=${2:-0.1 0.25 0.5 0.7 0.85 1.0}
BIN=build/teleintent
[ -x "$BIN" ] || { echo "assist_alpha_sweep: $BIN missing; build first (scripts/setup.sh)" >&2; exit 1; }
mkdir -p "$OUT"
for yield in true false; do
  for a in $ALPHAS; do
    d="$OUT/yield_${yield}_alpha_${a}"
    rm -rf "$d"
    "$BIN" assist --config configs/assist/zoo.yaml --threads 2 --set runs_dir="$d" \
      --set 'assist.predictors=[none, oracle]' --set 'assist.arbitrations=[ramp]' \
      --set assist.arbitration.alpha_max="$a" --set assist.arbitration.yield_to_operator="$yield" >"$d.log" 2>&1 ||
      { echo "assist_alpha_sweep: assist failed, see $d.log" >&2; exit 1; }
    /usr/bin/python3 - "$d"/*/assist_results.json "$yield" "$a" <<'PY'
import json
import sys

j = json.load(open(sys.argv[1]))
out = [f"yield {sys.argv[2]:5s} alpha_max {sys.argv[3]:4s}"]
for style in ["all"] + list(j["per_style"]):
    rows = j["rows"] if style == "all" else j["per_style"][style]
    o = next(r for r in rows if r["predictor"] == "oracle")
    lo, hi = o["time_saved_vs_none_s"]["ci"]
    out.append(f"{style} {100 * o['time_saved_fraction']:+.1f} % [{lo:+.2f}, {hi:+.2f} s] alpha {o['mean_alpha']:.2f}"
               f" coll {o['collisions']}")
print(" | ".join(out))
PY
  done
done
echo "commit $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
