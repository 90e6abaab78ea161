#!/usr/bin/env bash
# The handover arbitration's parameters (docs/assist.md, "Decisive
# handover"): `teleintent assist` on configs/assist/zoo.yaml with only the
# handover arbitration, once per SETTING (a space-separated list of
# assist.arbitration.KEY=VALUE, or "default"). Prints one line per setting and
# row: the time saved against none over the zoo with the 95 % CI of the
# seconds saved, its mean alpha and its collision count; the run folders stay
# under OUT. Without RUN (a blended_mlp run) only the oracle row runs.
# Usage: scripts/assist_handover_sweep.sh OUT RUN|- SETTING...
#   scripts/assist_handover_sweep.sh /tmp/h - default veto_speed=0.1 handover_dwell_s=1.0
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 3 ] || { echo "usage: scripts/assist_handover_sweep.sh OUT RUN|- SETTING..." >&2; exit 2; }
OUT=$1 RUN=$2
shift 2
BIN=build/teleintent
[ -x "$BIN" ] || { echo "assist_handover_sweep: $BIN missing; build first (scripts/setup.sh)" >&2; exit 1; }
if [ "$RUN" = - ]; then
  rows=(--set 'assist.predictors=[none, oracle]')
else
  [ -d "$RUN" ] || { echo "assist_handover_sweep: $RUN: not a run folder" >&2; exit 2; }
  rows=(--set "assist.blended_run=$RUN")
fi
mkdir -p "$OUT"
i=0
for setting in "$@"; do
  i=$((i + 1))
  d="$OUT/s$i"
  rm -rf "$d"
  sets=()
  if [ "$setting" != default ]; then
    for kv in $setting; do
      case "$kv" in
        *=*) sets+=(--set "assist.arbitration.$kv") ;;
        *) echo "assist_handover_sweep: '$kv': expected KEY=VALUE or default" >&2; exit 2 ;;
      esac
    done
  fi
  "$BIN" assist --config configs/assist/zoo.yaml --threads 2 --set runs_dir="$d" "${rows[@]}" \
    --set 'assist.arbitrations=[handover]' --set assist.plots=false "${sets[@]}" >"$d.log" 2>&1 ||
    { echo "assist_handover_sweep: assist failed, see $d.log" >&2; exit 1; }
  /usr/bin/python3 - "$d"/*/assist_results.json "$setting" <<'PY'
import json
import sys

j = json.load(open(sys.argv[1]))
for r in j["rows"][1:]:
    lo, hi = r["time_saved_vs_none_s"]["ci"]
    print(f"{sys.argv[2]:40s} {r['predictor']:9s} {100 * r['time_saved_fraction']:+.1f} % [{lo:+.2f}, {hi:+.2f} s]"
          f" alpha {r['mean_alpha']:.2f} coll {r['collisions']} (none {j['rows'][0]['collisions']})")
PY
done
echo "commit $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
