#!/usr/bin/python3
"""Would an ensemble of target models beat its members? A development check.

    scripts/target_ensemble.py FILE RUNS_DIR [RUNS_DIR ...]

FILE is a schema-v1 pick_place file; each RUNS_DIR holds one trained pair
(its newest blended_mlp-* run and the Beta-LSTM run it names), e.g. the same
recipe trained at several seeds. Every pair replays every episode of FILE
through `teleintent predict` (argument vector, no shell); the script then
prints the reach-phase correct rate (argmax per step from the start until the
first step with grab >= 0.5, mean over episodes, as `eval`'s Table 4.3) of
the goal-posterior baseline, of each member's LSTM and blended output, and of
the ensembles that average the members' probabilities (arithmetic mean) or
their log-probabilities (geometric pool), each with its paired difference
against the baseline in points. No bootstrap: it answers whether an ensemble
moves the mean at all, not how sure that is. It counts `eval`'s reach with
the raw grab, so its single-model figures can differ from `eval`'s by about
0.1 point. Refuses, with one line and exit 1, a missing binary, a failed
replay, or a file without episodes. The binary is build/teleintent, or
$TELEINTENT_BIN where set. Needs numpy and h5py (scripts/setup.sh
--bench).
"""
import glob
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.environ.get("TELEINTENT_BIN") or os.path.join(ROOT, "build", "teleintent")  # the tests name theirs


def fail(msg):
    sys.exit(f"target_ensemble: {msg}")


try:
    import h5py
    import numpy as np
except ImportError as e:
    fail(f"needs numpy and h5py ({e}); scripts/setup.sh --bench installs them")


def episodes(path):
    """{episode: (target, reach steps)} from FILE."""
    try:
        with h5py.File(path, "r") as f:
            out = {}
            for name, g in f["episodes"].items():
                grab = g["hand/grab"][:]
                hit = np.nonzero(grab >= 0.5)[0]
                out[name] = (int(g.attrs["target"]), int(hit[0]) if len(hit) else len(grab))
    except (OSError, KeyError) as e:
        fail(f"{path}: not a readable pick_place file ({e})")
    if not out:
        fail(f"{path}: no episodes")
    return out


def replay(path, runs_dir):
    """{episode: (p_lstm, p_blended, p_baseline) arrays (steps, K)} of one pair."""
    runs = sorted(glob.glob(os.path.join(runs_dir, "blended_mlp-*")))
    if not runs:
        fail(f"{runs_dir}: no blended_mlp-* run")
    r = subprocess.run([BIN, "predict", "--run", runs[-1], "--input", path], capture_output=True, text=True)
    if r.returncode != 0:
        last = (r.stderr.strip().splitlines() or ["no message"])[-1]
        fail(f"predict --run {runs[-1]} --input {path} failed (exit {r.returncode}): {last}")
    rows = {}
    for line in r.stdout.splitlines():
        j = json.loads(line)
        rows.setdefault(j["episode"], []).append((j["p_lstm"], j["p_blended"], j["p_baseline"]))
    return {e: tuple(np.array([s[i] for s in v]) for i in range(3)) for e, v in rows.items()}


def rate(info, probs):
    """Per-episode reach correct fraction of probs[episode] (steps, K) or log-probabilities."""
    return np.array([np.mean(np.argmax(probs[e][:n], 1) == t) for e, (t, n) in sorted(info.items())])


def main():
    if len(sys.argv) < 3:
        fail("usage: scripts/target_ensemble.py FILE RUNS_DIR [RUNS_DIR ...]")
    if not os.access(BIN, os.X_OK):
        fail(f"{BIN} missing; build first (scripts/setup.sh)")
    path, dirs = sys.argv[1], sys.argv[2:]
    info = episodes(path)
    pairs = [replay(path, d) for d in dirs]
    for d, p in zip(dirs, pairs):
        if set(p) != set(info):
            fail(f"{d}: predict replayed {len(p)} episodes of {len(info)}")
    tiny = 1e-12  # log of a probability the fused path rounds to 0
    rows = {"baseline": rate(info, {e: pairs[0][e][2] for e in info})}
    for k, (d, p) in enumerate(zip(dirs, pairs)):
        label = os.path.basename(os.path.normpath(d))
        if f"lstm {label}" in rows:  # two folders of one name: each keeps its own line
            label += f" #{k + 1}"
        rows[f"lstm {label}"] = rate(info, {e: p[e][0] for e in info})
        rows[f"blended {label}"] = rate(info, {e: p[e][1] for e in info})
    for i, what in ((0, "lstm"), (1, "blended")):
        rows[f"{what} ensemble, mean"] = rate(info, {e: np.mean([p[e][i] for p in pairs], 0) for e in info})
        rows[f"{what} ensemble, geometric"] = rate(
            info, {e: np.sum([np.log(np.maximum(p[e][i], tiny)) for p in pairs], 0) for e in info})
    base = rows["baseline"]
    print(f"{path}: {len(info)} episodes, {len(dirs)} members; reach-phase correct rate (%), minus the baseline")
    for name, v in rows.items():
        diff = "" if name == "baseline" else f"  {100 * (v - base).mean():+.1f}"
        print(f"  {name:<34} {100 * v.mean():5.1f}{diff}")


if __name__ == "__main__":
    main()
