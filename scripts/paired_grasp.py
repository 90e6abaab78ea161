#!/usr/bin/python3
"""Paired difference of two grasp evaluations over the same episodes.

    scripts/paired_grasp.py A/results.json METHOD_A B/results.json METHOD_B

Each results.json is what `teleintent eval --config configs/eval/grasp.yaml`
writes; METHOD is a key of its `methods` (mixture_mean, top_component,
mask_posterior, ray_baseline). Prints, for the whole episode and before
contact, the mean over episodes of A's per-episode correct rate minus B's,
with a 95 % percentile bootstrap interval over episodes (A's `bootstrap` seed
and resamples; Python's generator, so the interval is not the C++ one's to
the digit). Refuses, with one line and exit 1, files that are not grasp
evaluations, a missing method, or two evaluations of different episodes.
Standard library only.
"""
import json
import random
import sys


def fail(msg):
    sys.exit(f"paired_grasp: {msg}")


def load(path, method):
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except (OSError, ValueError) as e:
        fail(f"{path}: cannot read a JSON document ({e})")
    if not isinstance(doc, dict) or "episode_names" not in doc or "methods" not in doc:
        fail(f"{path}: expected a grasp evaluation's results.json with episode_names (written since 2026-12-21)")
    m = doc["methods"].get(method)
    if m is None:
        fail(f"{path}: no method '{method}' (has: {', '.join(doc['methods'])})")
    n = len(doc["episode_names"])
    for k in ("episode_all", "episode_before"):
        if len(m.get(k, [])) != n:
            fail(f"{path}: methods.{method}.{k} does not have one rate per episode ({n})")
    return doc, m


def interval(d, seed, resamples):
    rng = random.Random(seed)
    n = len(d)
    means = sorted(sum(d[rng.randrange(n)] for _ in range(n)) / n for _ in range(resamples))
    return sum(d) / n, means[int(0.025 * (resamples - 1))], means[int(0.975 * (resamples - 1))]


def main(argv):
    if len(argv) != 5:
        fail("usage: paired_grasp.py A/results.json METHOD_A B/results.json METHOD_B")
    a, ma = load(argv[1], argv[2])
    b, mb = load(argv[3], argv[4])
    if a["episode_names"] != b["episode_names"]:
        fail(f"{argv[1]} and {argv[3]} scored different episodes")
    boot = a.get("bootstrap", {})
    seed, resamples = int(boot.get("seed", 1)), int(boot.get("resamples", 2000))
    print(f"{argv[2]} ({argv[1]}) - {argv[4]} ({argv[3]}), {len(a['episode_names'])} episodes, "
          f"{resamples} resamples")
    for label, k in (("all episode", "episode_all"), ("before contact", "episode_before")):
        d = [x - y for x, y in zip(ma[k], mb[k])]
        est, lo, hi = interval(d, seed, resamples)
        print(f"{label:15s} {100 * est:+.1f} points [{100 * lo:+.1f}, {100 * hi:+.1f}]")


if __name__ == "__main__":
    main(sys.argv)
