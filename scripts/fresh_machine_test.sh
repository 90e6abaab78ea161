#!/usr/bin/env bash
# Runs the README's two commands on a clean Debian 12 package set: a chroot
# made with mmdebstrap (variant "apt": Essential packages plus apt, fewer than
# a fresh machine image has), with only a clone of this repository's
# committed HEAD copied in. It proves that scripts/setup.sh installs
# everything the main job and the tests need; a used machine hides packages
# installed by hand.
#
#   sudo scripts/fresh_machine_test.sh [DIR]      (default /var/tmp/teleintent-fresh)
#
# Needs root and mmdebstrap (apt-get install mmdebstrap; development only).
# The chroot uses this machine's apt sources, so it gets the same package
# versions. With FRESH_CCACHE=1 the host's ccache folder is bind-mounted, so
# unchanged translation units are cache hits (a missing header still fails:
# ccache falls back to the preprocessor when a recorded header is absent).
# Prints the wall time of each command; the chroot is removed at the end
# unless KEEP=1.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd -P)
dir=${1:-/var/tmp/teleintent-fresh}
[ "$(id -u)" -eq 0 ] || { echo "fresh_machine_test.sh: needs root (chroot, mounts)" >&2; exit 2; }
command -v mmdebstrap >/dev/null || { echo "fresh_machine_test.sh: mmdebstrap not found (apt-get install mmdebstrap)" >&2; exit 2; }
[ ! -e "$dir" ] || { echo "fresh_machine_test.sh: $dir exists; remove it first" >&2; exit 2; }

mounts=()
cleanup() {
  for ((i = ${#mounts[@]} - 1; i >= 0; i--)); do umount -l "${mounts[i]}" 2>/dev/null || true; done
  [ "${KEEP:-0}" = 1 ] || rm -rf --one-file-system "$dir"
}
trap cleanup EXIT
bind() { mkdir -p "$2"; mount --bind "$1" "$2"; mounts+=("$2"); }

t0=$(date +%s)
sources=/etc/apt/sources.list.d/debian.sources
[ -f "$sources" ] || sources=/etc/apt/sources.list
mmdebstrap --variant=apt --quiet bookworm "$dir" - <"$sources"
cp /etc/hosts /etc/resolv.conf "$dir/etc/"
t1=$(date +%s)
echo "[fresh] chroot made in $((t1 - t0)) s: $(chroot "$dir" dpkg-query -W | wc -l) packages"

mkdir -p "$dir/work"
git clone --quiet --no-local "$repo" "$dir/work/main"
bind /proc "$dir/proc"; bind /sys "$dir/sys"; bind /dev "$dir/dev"; bind /dev/pts "$dir/dev/pts"
if [ "${FRESH_CCACHE:-0}" = 1 ] && [ -d /root/.cache/ccache ]; then
  bind /root/.cache/ccache "$dir/root/.cache/ccache"
fi

in_chroot() {
  chroot "$dir" /usr/bin/env -i HOME=/root PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    LANG=C.UTF-8 CI=true bash -c 'cd /work/main && "$@"' bash "$@"
}
s=$(date +%s); in_chroot scripts/main.sh; m=$(( $(date +%s) - s ))
echo "[fresh] scripts/main.sh: $m s"
s=$(date +%s); in_chroot scripts/test.sh; t=$(( $(date +%s) - s ))
echo "[fresh] scripts/test.sh: $t s"
s=$(date +%s); in_chroot scripts/check_deps.sh; c=$(( $(date +%s) - s ))
echo "[fresh] OK: chroot $((t1 - t0)) s, main.sh $m s, test.sh $t s, check_deps.sh $c s"
