#!/usr/bin/python3
"""Damages a file with random bytes, seed after seed, and counts how a command ends on each copy.

    scripts/damage_search.py FILE [--seeds N] [--bytes B] [--span K] [--timeout S] [--direct] -- COMMAND ...

Copy `seed` of FILE has B bytes (default 8) at offsets in [0, K) (default: the
whole file) overwritten as `r = random.Random(seed)`, then B times
`b[r.randrange(0, K)] = r.randrange(256)`. COMMAND runs on each copy, as an
argument vector (no shell), with `{}` replaced by the copy's path; a copy that
runs past S seconds (default 20) counts as `hang`. With --direct the command
runs with TELEINTENT_DIRECT_READ=1, so the file is read in the process itself
(as before the isolated reader: docs/safety.md). Prints the count of each exit
status and the seeds of every status other than 0, 2, 3 and 4 (1 is an
unexpected error, not a bad-input status; a signal is 128 + N, as
a shell reports it), one line each. Copies are written to a temporary folder
and removed.

Example (docs/safety.md, "Known limits"):

    scripts/damage_search.py tests/fixtures/bag/small.bag --seeds 300 --direct -- \\
        build/teleintent import rosbag --spec tests/fixtures/bag/spec.yaml {} --out /tmp/damage_out.h5
"""
import argparse
import collections
import os
import random
import subprocess
import sys
import tempfile


def main():
    if "--" not in sys.argv:
        sys.exit("damage_search.py: expected '-- COMMAND ...' after the options (see --help)")
    cut = sys.argv.index("--")
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("file")
    p.add_argument("--seeds", type=int, default=100)
    p.add_argument("--bytes", type=int, default=8)
    p.add_argument("--span", type=int, default=0, help="offsets in [0, SPAN); 0: the whole file")
    p.add_argument("--timeout", type=float, default=20.0)
    p.add_argument("--direct", action="store_true", help="TELEINTENT_DIRECT_READ=1")
    a = p.parse_args(sys.argv[1:cut])
    command = sys.argv[cut + 1:]
    if not command or "{}" not in command:
        sys.exit("damage_search.py: the command must name the damaged copy as {}")
    if a.seeds < 1 or a.bytes < 1 or a.span < 0 or a.timeout <= 0:
        sys.exit("damage_search.py: --seeds and --bytes must be >= 1, --span >= 0, --timeout > 0")
    with open(a.file, "rb") as f:
        src = f.read()
    span = a.span or len(src)
    if span > len(src):
        sys.exit(f"damage_search.py: --span {span} is past the end of {a.file} ({len(src)} bytes)")
    env = dict(os.environ)
    env["TELEINTENT_DIRECT_READ"] = "1" if a.direct else "0"
    counts, odd = collections.Counter(), collections.defaultdict(list)
    ext = os.path.splitext(a.file)[1]
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(a.seeds):
            r = random.Random(seed)
            b = bytearray(src)
            for _ in range(a.bytes):
                b[r.randrange(0, span)] = r.randrange(256)
            path = os.path.join(tmp, f"seed{seed}{ext}")
            with open(path, "wb") as f:
                f.write(b)
            argv = [path if x == "{}" else x for x in command]
            try:
                rc = subprocess.run(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                    timeout=a.timeout).returncode
                status = str(128 - rc if rc < 0 else rc)
            except subprocess.TimeoutExpired:
                status = "hang"
            counts[status] += 1
            if status not in ("0", "2", "3", "4"):  # 1: an unexpected error, not a bad-input status
                odd[status].append(seed)
            os.remove(path)
    print(f"{a.file}: {a.seeds} seeds, {a.bytes} bytes each in [0, {span})" + (", direct read" if a.direct else ""))
    for status, n in sorted(counts.items()):
        print(f"exit {status}: {n}" + (f" (seeds {' '.join(map(str, odd[status]))})" if status in odd else ""))


if __name__ == "__main__":
    main()
