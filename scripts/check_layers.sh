#!/usr/bin/env bash
# The layer rule of docs/development.md#architecture, checked in CI: a file in
# src/teleintent/<layer>/ includes only headers of the layers below it (and
# its own), and a layer's CMake target links only those layers' targets. In
# particular eval/, runtime/ and ros/ read trained runs through runs/, never
# train/. Prints every forbidden include or link and exits 1 if there is any.
#
#   scripts/check_layers.sh
set -euo pipefail
cd "$(dirname "$0")/.."

# layer: the layers it may use (besides itself)
declare -A ALLOWED=(
  [core]=""
  [data]="core"
  [sim]="core data"
  [dist]="core"
  [baselines]="core data"
  [models]="core"
  [runs]="core data dist baselines models"
  [train]="core data dist baselines models runs"
  [eval]="core data dist baselines models runs"
  [runtime]="core data dist baselines models runs"
  [sweep]="core data"
  [assist]="core data sim dist baselines models runs runtime eval"
  [ros]="core data sim dist baselines models runs runtime eval assist"
)

bad=0
for dir in src/teleintent/*/; do
  layer=$(basename "$dir")
  if [ -z "${ALLOWED[$layer]+x}" ]; then
    echo "check_layers: $dir is not a known layer (add it to scripts/check_layers.sh and docs/development.md)"
    bad=1
    continue
  fi
  ok=" $layer ${ALLOWED[$layer]} "
  # includes
  while IFS=: read -r file line text; do
    used=$(sed -n 's#.*"teleintent/\([a-z_]*\)/.*#\1#p' <<<"$text")
    case "$ok" in *" $used "*) ;; *)
      echo "check_layers: $file:$line: $layer/ includes $used/ ($text); $layer/ may include only: ${ALLOWED[$layer]:-nothing else}"
      bad=1 ;;
    esac
  done < <(grep -nE '^\s*#\s*include\s+"teleintent/' -r "$dir" --include='*.h' --include='*.cpp' || true)
  # CMake links to other layers' targets
  if [ -f "$dir/CMakeLists.txt" ]; then
    for target in $(grep -oE 'teleintent_[a-z_]+' "$dir/CMakeLists.txt" | sort -u); do
      used=${target#teleintent_}
      case "$used" in torch_pch|"$layer"|"${layer}_layer") continue ;; esac
      [ -d "src/teleintent/$used" ] || continue
      case "$ok" in *" $used "*) ;; *)
        echo "check_layers: $dir/CMakeLists.txt: $target is linked or used; $layer/ may use only: ${ALLOWED[$layer]:-nothing else}"
        bad=1 ;;
      esac
    done
  fi
done
if [ "$bad" -ne 0 ]; then
  echo "check_layers: FAIL"
  exit 1
fi
echo "check_layers: OK: every layer includes and links only the layers below it"
