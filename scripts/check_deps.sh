#!/usr/bin/env bash
# Proves that scripts/setup.sh's package list is complete for what the build
# and the commands really use (run by .ci/run after the build).
#
#   scripts/check_deps.sh [--build DIR] [--setup FILE] [--fuzz DIR] [--sanitize DIR]
#
# With --fuzz DIR (the clang build of scripts/fuzz.sh) it also checks that
# build's headers and executables, clang++-14 and the libFuzzer runtime
# against PKGS + FUZZ_PKGS (`setup.sh --fuzz`). With --sanitize DIR (the
# ASan/UBSan build of scripts/sanitize.sh) it checks that build's headers and
# test executables (libasan, libubsan) against PKGS, like the main build.
#
# It collects
#   - every system header the build used (the compiler's dependency files,
#     *.d, under the build folder),
#   - every shared library the built executables link (ldd),
#   - the programs the project runs (gnuplot, roscore, time, git,
#     /usr/bin/python3),
#   - the Python modules that scripts/*.py and scripts/*/*.py import (benchmark/development group),
# maps each file to its Debian package (dpkg's file lists, as `dpkg -S` does),
# and fails, naming them, if a package is neither listed in setup.sh nor reached
# from a listed one through Depends/Pre-Depends only. Recommends are not
# followed: setup.sh installs with --no-install-recommends, so a package that
# only a Recommends reaches is missing on a fresh machine (libsensor-msgs-dev
# was such a one). The core group (PKGS) must cover headers, libraries and
# programs; the Python modules of the benchmark scripts may also come from
# BENCH_PKGS (`setup.sh --bench`).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=build
SETUP=scripts/setup.sh
FUZZ_BUILD=""
SAN_BUILD=""
while [ $# -gt 0 ]; do
  case "$1" in
    --build) BUILD_DIR=$2; shift 2 ;;
    --setup) SETUP=$2; shift 2 ;;
    --fuzz) FUZZ_BUILD=$2; shift 2 ;;
    --sanitize) SAN_BUILD=$2; shift 2 ;;
    -h|--help) sed -n '2,28p' "$0"; exit 0 ;;
    *) echo "check_deps.sh: unknown argument '$1' (expected --build DIR, --setup FILE, --fuzz DIR or --sanitize DIR)" >&2; exit 2 ;;
  esac
done
[ -d "$BUILD_DIR" ] || { echo "check_deps.sh: build folder '$BUILD_DIR' not found (run scripts/setup.sh first)" >&2; exit 2; }
[ -f "$SETUP" ] || { echo "check_deps.sh: '$SETUP' not found" >&2; exit 2; }
for tool in dpkg apt-cache ldd; do
  command -v "$tool" >/dev/null || { echo "check_deps.sh: '$tool' not found" >&2; exit 2; }
done

# The lists as setup.sh declares them: only its array assignments are
# evaluated, nothing is installed. An older setup.sh without BENCH_PKGS works too.
PKGS=(); BENCH_PKGS=(); FUZZ_PKGS=()
eval "$(sed -n -e '/^PKGS=(/,/^)/p' -e '/^BENCH_PKGS=(/,/^)/p' -e '/^FUZZ_PKGS=(/,/^)/p' "$SETUP")"
[ -z "$FUZZ_BUILD" ] || [ -d "$FUZZ_BUILD" ] || { echo "check_deps.sh: fuzz build folder '$FUZZ_BUILD' not found (scripts/fuzz.sh --replay builds it)" >&2; exit 2; }
[ -z "$SAN_BUILD" ] || [ -d "$SAN_BUILD" ] || { echo "check_deps.sh: sanitizer build folder '$SAN_BUILD' not found (scripts/sanitize.sh builds it)" >&2; exit 2; }
[ ${#PKGS[@]} -gt 0 ] || { echo "check_deps.sh: no PKGS=( ... ) list in $SETUP" >&2; exit 2; }

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# Packages reached from a list through Depends/Pre-Depends (virtual packages
# through their providers, which apt-cache prints and recurses into).
closure() {
  apt-cache depends --recurse --no-recommends --no-suggests --no-conflicts --no-breaks \
    --no-replaces --no-enhances "$@" 2>/dev/null |
    sed -n -e 's/^\([a-z0-9][^ :]*\).*/\1/p' -e 's/^ \{4\}\([a-z0-9][^ :]*\).*/\1/p' | sort -u
}
closure "${PKGS[@]}" >"$work/core.reach"
printf '%s\n' "${PKGS[@]}" >>"$work/core.reach"
closure "${PKGS[@]}" "${BENCH_PKGS[@]}" >"$work/bench.reach"
printf '%s\n' "${PKGS[@]}" "${BENCH_PKGS[@]}" >>"$work/bench.reach"
: >"$work/fuzz.reach"
if [ -n "$FUZZ_BUILD" ]; then
  closure "${PKGS[@]}" "${FUZZ_PKGS[@]}" >"$work/fuzz.reach"
  printf '%s\n' "${PKGS[@]}" "${FUZZ_PKGS[@]}" >>"$work/fuzz.reach"
fi
if [ "$(wc -l <"$work/core.reach")" -le ${#PKGS[@]} ]; then
  echo "check_deps.sh: apt-cache found no dependencies (run 'apt-get update' first)" >&2
  exit 2
fi

# 1. Headers: absolute paths outside the source and build trees in *.d files
# (of the main build and the sanitizer build).
src_root=$(pwd -P)
for b in "$BUILD_DIR" $SAN_BUILD; do
  find "$b" -name '*.d' -type f -print0 |
    xargs -0 -r cat | tr ' \\' '\n\n' | sed -n 's/:$//; /^\//p' |
    grep -v -e "^$src_root/" -e "^$(cd "$b" && pwd -P)/" || true
done | sort -u >"$work/headers"
[ -s "$work/headers" ] || { echo "check_deps.sh: no dependency files (*.d) under $BUILD_DIR: build it first" >&2; exit 2; }

# 2. Shared libraries of every executable the build made.
: >"$work/libs"
while IFS= read -r -d '' exe; do
  [ "$(od -An -tx1 -N4 "$exe" | tr -d ' ')" = 7f454c46 ] || continue
  ldd "$exe" 2>/dev/null | sed -n 's/.*=> \(\/[^ ]*\).*/\1/p; s/^[[:space:]]*\(\/[^ ]*\) (.*/\1/p' >>"$work/libs"
  if ldd "$exe" 2>/dev/null | grep -q 'not found'; then
    echo "check_deps.sh: $exe links a library that is not installed:" >&2
    ldd "$exe" | grep 'not found' >&2
    exit 1
  fi
done < <(find "$BUILD_DIR" -maxdepth 2 -type f -perm -u+x ! -name '*.sh' -print0
         [ -z "$SAN_BUILD" ] || find "$SAN_BUILD/tests" -maxdepth 2 -type f -perm -u+x \( -name teleintent_tests -o -name 'fuzz_replay_*' \) -print0)
sort -u -o "$work/libs" "$work/libs"

# 2b. The fuzz build: its headers and executables, the compiler and libFuzzer's runtime.
: >"$work/fuzz"
if [ -n "$FUZZ_BUILD" ]; then
  find "$FUZZ_BUILD" -name '*.d' -type f -print0 | xargs -0 -r cat | tr ' \\' '\n\n' | sed -n 's/:$//; /^\//p' |
    grep -v -e "^$src_root/" -e "^$(cd "$FUZZ_BUILD" && pwd -P)/" >>"$work/fuzz" || true
  while IFS= read -r -d '' exe; do
    ldd "$exe" 2>/dev/null | sed -n 's/.*=> \(\/[^ ]*\).*/\1/p' >>"$work/fuzz"
  done < <(find "$FUZZ_BUILD/tests/fuzz" -maxdepth 1 -type f -perm -u+x -name 'fuzz_*' -print0)
  cxx=$(type -P clang++-14 || true)
  [ -n "$cxx" ] || { echo "check_deps: FAIL: clang++-14 is not installed (FUZZ_PKGS)"; exit 1; }
  echo "$cxx" >>"$work/fuzz"
  echo "$("$cxx" -print-resource-dir)/lib/linux/libclang_rt.fuzzer-x86_64.a" >>"$work/fuzz"
  sort -u -o "$work/fuzz" "$work/fuzz"
fi

# 3. Programs the project runs (plots, the ROS test master, timing, run
# provenance, CMake's Python and the ROS tools' interpreter).
: >"$work/programs"
for prog in gnuplot roscore time git /usr/bin/python3; do
  p=$(type -P "$prog" || true)
  if [ -z "$p" ]; then echo "check_deps: FAIL: program '$prog' is not installed"; exit 1; fi
  echo "$p" >>"$work/programs"
done

# 4. Python modules imported by scripts/*.py and scripts/*/*.py (benchmarks,
#    fixtures, references, the independent simulator).
: >"$work/pymods"
if [ -x /usr/bin/python3 ]; then
  /usr/bin/python3 - scripts/*.py scripts/*/*.py >"$work/pymods" <<'PY'
import ast, importlib.util, sys
mods = set()
for path in sys.argv[1:]:
    tree = ast.parse(open(path, encoding="utf-8").read(), path)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            mods.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            mods.add(node.module.split(".")[0])
for m in sorted(mods):
    if m in sys.builtin_module_names:
        continue
    spec = importlib.util.find_spec(m)
    if spec is None or not spec.origin:
        print(f"note: Python module '{m}' is not importable; scripts/setup.sh --bench installs "
          "the benchmark packages (not checked)", file=sys.stderr)
    elif spec.origin not in ("built-in", "frozen"):
        print(spec.origin)
PY
fi

# File -> package, from dpkg's own file lists (what `dpkg -S` reads), trying
# the path, its resolved form and its merged-/usr twin.
awk 'FNR==1 { n = FILENAME; sub(/.*\//, "", n); sub(/\.list$/, "", n); sub(/:.*/, "", n) } { print $0 "\t" n }' \
  /var/lib/dpkg/info/*.list >"$work/owners"
resolve() {  # group file -> "group path pkg-or-dash"
  [ -s "$2" ] || return 0
  # one realpath for the whole list (not a process per file)
  paste "$2" <(tr '\n' '\0' <"$2" | xargs -0 realpath -m --) | awk -F'\t' -v g="$1" '
    function twin(p) { return substr(p, 1, 5) == "/usr/" ? substr(p, 5) : "/usr" p }
    NR == FNR { own[$1] = $2; next }
    { n = split($1 "\t" $2 "\t" twin($1) "\t" twin($2), c, "\t"); p = "-"
      for (i = 1; i <= n; i++) if (c[i] in own) { p = own[c[i]]; break }
      print g "\t" $1 "\t" p }' "$work/owners" -
}
{
  resolve core "$work/headers"
  resolve core "$work/libs"
  resolve core "$work/programs"
  resolve bench "$work/pymods"
  resolve fuzz "$work/fuzz"
} >"$work/map"

# A package is fine when its group's closure reaches it.
fail=0
awk -F'\t' -v core="$work/core.reach" -v bench="$work/bench.reach" -v fuzz="$work/fuzz.reach" '
  BEGIN { while ((getline l < core) > 0) c[l] = 1; while ((getline l < bench) > 0) b[l] = 1
          while ((getline l < fuzz) > 0) f[l] = 1 }
  { ok = ($3 != "-") && ($1 == "core" ? ($3 in c) : $1 == "fuzz" ? ($3 in f) : ($3 in b))
    if (!ok) { key = $1 "\t" $3; if (!(key in first)) { first[key] = $2; order[++n] = key } cnt[key]++ } }
  END { for (i = 1; i <= n; i++) { split(order[i], k, "\t"); print k[1] "\t" k[2] "\t" cnt[order[i]] "\t" first[order[i]] } }
' "$work/map" >"$work/bad"

headers=$(wc -l <"$work/headers"); libs=$(wc -l <"$work/libs")
pkgs=$(awk -F'\t' '$3 != "-" { print $3 }' "$work/map" | sort -u | wc -l)
echo "check_deps: $headers system headers, $libs shared libraries, $(wc -l <"$work/programs") programs, $(wc -l <"$work/pymods") Python modules, $(wc -l <"$work/fuzz") fuzz-build files -> $pkgs packages; setup.sh lists ${#PKGS[@]} (+${#BENCH_PKGS[@]} bench, +${#FUZZ_PKGS[@]} fuzz)"
if [ -s "$work/bad" ]; then
  while IFS=$'\t' read -r group pkg count example; do
    if [ "$pkg" = "-" ]; then
      echo "  UNOWNED ($group): $example and $((count - 1)) more belong to no Debian package (installed by hand?)"
    else
      list="scripts/setup.sh PKGS"; [ "$group" = bench ] && list="scripts/setup.sh PKGS or BENCH_PKGS"
      [ "$group" = fuzz ] && list="scripts/setup.sh PKGS or FUZZ_PKGS"
      echo "  MISSING ($group): $pkg ($count files, e.g. $example) is not in $list nor reached through Depends"
    fi
  done <"$work/bad"
  names=$(awk -F'\t' '$2 != "-" { print $2 }' "$work/bad" | sort -u | tr '\n' ' ')
  echo "check_deps: FAIL: not installed by scripts/setup.sh: ${names:-unowned files only}"
  exit 1
fi
echo "check_deps: OK: every package used is installed by scripts/setup.sh"
