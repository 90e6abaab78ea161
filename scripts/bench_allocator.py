#!/usr/bin/env python3
"""Allocator bench (docs/performance.md, "Allocator").

Runs the grasp and target stages that allocate most, each under glibc's
default malloc settings (TELEINTENT_MALLOC=system) and under teleintent's
own (TELEINTENT_MALLOC=tuned, the default), alternating within each round
so that both see the same load of this VM. Each child's wall time, user and
system CPU seconds, minor page faults and peak RSS come from wait4(2).

  /usr/bin/python3 scripts/bench_allocator.py [--rounds 3] [--out experiments/bench/allocator]
      [--stages simulate_grasp,train_autoencoder,...]   (default: all five)

A stage reads the runs of the stages before it in the same round:
train_lstm_mdn_mask_prior needs train_autoencoder, eval_grasp_mask_prior both.

Writes OUT/allocator.csv (one row per run), OUT/summary.csv (medians per
stage and variant, with tuned / system ratios) and OUT/provenance.txt (the
command, commit and time), and prints the summary.
"""
import argparse
import csv
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "build", "teleintent")
VARIANTS = ("system", "tuned")
STAGES = ("simulate_grasp", "train_autoencoder", "train_lstm_mdn_mask_prior", "eval_grasp_mask_prior",
          "train_beta_lstm")
NEEDS = {"train_lstm_mdn_mask_prior": ("train_autoencoder",),
         "eval_grasp_mask_prior": ("train_autoencoder", "train_lstm_mdn_mask_prior")}


def run(cmd, variant):
    """Runs cmd with TELEINTENT_MALLOC=variant; returns its measurements."""
    env = dict(os.environ, TELEINTENT_MALLOC=variant)
    env.pop("GLIBC_TUNABLES", None)  # would override both variants
    # stderr goes to a file, not a pipe: a child that logs more than a pipe
    # holds would block on it while we wait for it to exit
    with tempfile.TemporaryFile() as errfile:
        start = time.monotonic()
        proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=errfile)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.monotonic() - start
        proc.returncode = os.waitstatus_to_exitcode(status)
        errfile.seek(0)
        err = errfile.read().decode(errors="replace")
    if proc.returncode != 0:
        sys.exit("bench_allocator: %s failed (%d): %s" % (" ".join(cmd), proc.returncode, err.strip()[-400:]))
    return {"wall_s": wall, "user_s": usage.ru_utime, "sys_s": usage.ru_stime,
            "minor_faults": usage.ru_minflt, "peak_rss_mb": usage.ru_maxrss / 1024.0}


def stage_commands(out, tag):
    """The timed commands of one run, in order (later ones read earlier runs)."""
    runs = os.path.join(out, "runs", tag)
    grasp = os.path.join(out, "grasp16.h5")
    target = os.path.join(out, "pick_place.h5")
    common = ["--threads", "2", "-q", "--set", "runs_dir=" + runs]
    return [
        ("simulate_grasp", [BIN, "simulate", "--config", "configs/sim/grasp.yaml", *common,
                            "--set", "sim.scenes=16", "--set", "sim.splits.test_scenes=2",
                            "--set", "sim.splits.val_scenes=2", "--out", os.path.join(runs, "grasp16.h5")]),
        ("train_autoencoder", [BIN, "train", "--config", "configs/models/autoencoder.yaml", *common,
                               "--set", "data.file=" + grasp, "--set", "train.epochs=1"]),
        ("train_lstm_mdn_mask_prior", [BIN, "train", "--config", "configs/models/lstm_mdn.yaml", *common,
                                       "--set", "name=lstm_mdn_mask_prior", "--set", "model.encoder=true",
                                       "--set", "model.scene=mask", "--set", "model.heads=0",
                                       "--set", "model.mask_prior=true", "--set", "train.epochs=2"]),
        ("eval_grasp_mask_prior", [BIN, "eval", "--config", "configs/eval/grasp.yaml", "--threads", "2",
                                   "--set", "runs_dir=" + runs, "--set", "eval.mdn_run=latest:lstm_mdn_mask_prior",
                                   "--set", "eval.plots=false"]),
        ("train_beta_lstm", [BIN, "train", "--config", "configs/models/beta_lstm.yaml", *common,
                             "--set", "data.file=" + target, "--set", "train.epochs=2"]),
    ]


def prepare(out):
    if not os.access(BIN, os.X_OK):
        sys.exit("bench_allocator: %s missing; build first (scripts/setup.sh)" % BIN)
    os.makedirs(out, exist_ok=True)
    shutil.rmtree(os.path.join(out, "runs"), ignore_errors=True)
    for name, args in (("grasp16.h5", ["configs/sim/grasp.yaml", "--set", "sim.scenes=16",
                                        "--set", "sim.splits.test_scenes=2", "--set", "sim.splits.val_scenes=2"]),
                       ("pick_place.h5", ["configs/sim/pick_place.yaml"])):
        path = os.path.join(out, name)
        if not os.path.exists(path):
            subprocess.run([BIN, "simulate", "-q", "--config", *args, "--set", "run_folder=false", "--out", path],
                           cwd=ROOT, check=True)


def summarise(rows):
    keys = ("wall_s", "user_s", "sys_s", "minor_faults", "peak_rss_mb")
    out = []
    for stage in dict.fromkeys(r["stage"] for r in rows):
        med = {v: {k: statistics.median(r[k] for r in rows if r["stage"] == stage and r["variant"] == v)
                   for k in keys} for v in VARIANTS}
        row = {"stage": stage}
        for k in keys:
            row["system_" + k] = round(med["system"][k], 2)
            row["tuned_" + k] = round(med["tuned"][k], 2)
            row["ratio_" + k] = round(med["tuned"][k] / med["system"][k], 3) if med["system"][k] else ""
        out.append(row)
    return out


def write_csv(path, rows):
    with open(path + ".tmp", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)
    os.replace(path + ".tmp", path)


def provenance(out):
    commit = subprocess.run(["git", "describe", "--always", "--dirty", "--abbrev=12"], cwd=ROOT,
                            capture_output=True, text=True).stdout.strip() or "unknown"
    path = os.path.join(out, "provenance.txt")
    with open(path + ".tmp", "w") as f:
        f.write("command: /usr/bin/python3 scripts/bench_allocator.py %s\n" % " ".join(sys.argv[1:]))
        f.write("commit: %s\n" % commit)
        f.write("finished: %s\n" % time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()))
    os.replace(path + ".tmp", path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", default=os.path.join(ROOT, "experiments", "bench", "allocator"))
    ap.add_argument("--stages", default=",".join(STAGES), help="comma-separated subset of " + ",".join(STAGES))
    a = ap.parse_args()
    stages = a.stages.split(",")
    for s in stages:
        if s not in STAGES:
            ap.error("--stages: unknown stage '%s' (expected some of %s)" % (s, ",".join(STAGES)))
        for n in NEEDS.get(s, ()):
            if n not in stages:
                ap.error("--stages: %s reads the run of %s; add it" % (s, n))
    if a.rounds < 1:
        ap.error("--rounds: expected at least 1, got %d" % a.rounds)
    out = os.path.abspath(a.out)
    prepare(out)
    rows = []
    for r in range(1, a.rounds + 1):
        # alternate which variant goes first, so neither always follows the other
        order = VARIANTS if r % 2 else tuple(reversed(VARIANTS))
        for v in order:
            for stage, cmd in stage_commands(out, "r%d-%s" % (r, v)):
                if stage not in stages:
                    continue
                m = run(cmd, v)
                rows.append({"round": r, "variant": v, "stage": stage, **{k: round(x, 3) for k, x in m.items()}})
                print("round %d %-6s %-26s wall %6.1f s  user %6.1f  sys %5.2f  faults %8d  rss %6.0f MB" %
                      (r, v, stage, m["wall_s"], m["user_s"], m["sys_s"], m["minor_faults"], m["peak_rss_mb"]),
                      flush=True)
    write_csv(os.path.join(out, "allocator.csv"), rows)
    summary = summarise(rows)
    write_csv(os.path.join(out, "summary.csv"), summary)
    provenance(out)
    for s in summary:
        print("%-26s wall %.3fx  user %.3fx  sys %.3fx  faults %.3fx  rss %.3fx" %
              (s["stage"], s["ratio_wall_s"], s["ratio_user_s"], s["ratio_sys_s"], s["ratio_minor_faults"],
               s["ratio_peak_rss_mb"]))


if __name__ == "__main__":
    main()
