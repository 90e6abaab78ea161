#!/usr/bin/env python3
"""A plain, independently written Beta-LSTM in PyTorch-Python: the yardstick
of issue 15 that the shipped recipe (configs/models/beta_lstm.yaml) must
match on operators it never saw. Debian's python3-torch, python3-h5py and
python3-numpy (scripts/setup.sh --bench); a development-time tool, never a
runtime dependency.

The reference, as the issue defines it: the thesis's 7 features (grab, hand
velocity, hand position minus the episode's first sample; standardised with
the training rows' mean and sd), look-back windows of 7 samples (the first
sample repeated before the start), LSTM 100 -> dense 50 -> 20 -> 2 with ReLU
and dropout 0.1, the m/k head (m = sigmoid, k = 2 + (k_max - 2) sigmoid,
alpha = 1 + m (k - 2), beta = 1 + (1 - m)(k - 2)), loss = NLL of the Beta
density at the target object's line coordinate u on every step, Adam 1e-3,
batch 512, early stopping on validation NLL (patience 15, at most 150
epochs), trained on every train-split episode (val for early stopping).

Scoring is the project's (BRIEF §5): per step, the object whose cell (the
line between the midpoints to its neighbours) holds the most Beta mass; the
mean over episodes of each episode's correct fraction from the start until
grab >= 0.5. Prints one JSON object: the test split of the training file and,
for each --score file, its episodes per operator_style (all episodes).

  /usr/bin/python3 scripts/reference_beta_lstm.py --train data/pick_place.h5 \\
      --score data/pick_place_zoo.h5 --out experiments/reference/beta_lstm.json
"""
import argparse
import json
import os
import sys
import time

import h5py
import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_train_reference import BetaLstm  # noqa: E402  (the same network as the training benchmark)

K_MAX = 100.0
LOOKBACK = 7


def names_of(f, split):
    if split == "all":
        return list(f["episodes"].keys())
    return [n.decode() if isinstance(n, bytes) else n for n in f["splits/" + split][()]]


def attr_str(g, key, default=""):
    if key not in g.attrs:
        return default
    v = g.attrs[key]
    return v.decode() if isinstance(v, bytes) else str(v)


def load(path, split):
    """Episodes of `split`: features (T, 7), target u, objects' u, reach end, style."""
    eps = []
    with h5py.File(path, "r") as f:
        for n in names_of(f, split):
            g = f["episodes"][n]
            pos = g["hand/position"][()].astype(np.float64)
            grab = g["hand/grab"][()].astype(np.float64)
            x = np.concatenate([grab[:, None], g["hand/velocity"][()], pos - pos[:1]], 1)
            line = g["scene/line"][()].astype(np.float64)
            d = line[1, :2] - line[0, :2]
            obj = g["scene/objects"][()].astype(np.float64)
            u = ((obj[:, :2] - line[0, :2]) @ d) / (d @ d)
            target = int(g.attrs["target"])
            above = np.nonzero(grab >= 0.5)[0]
            reach = int(above[0]) if len(above) else len(grab)
            eps.append({"x": x, "m": float(np.clip(u[target], 1e-4, 1 - 1e-4)), "u": u, "target": target,
                        "reach": max(1, reach), "style": attr_str(g, "operator_style")})
    return eps


def windows(x, mean, sd):
    z = ((x - mean) / sd).astype(np.float32)
    T = len(z)
    idx = np.clip(np.arange(T)[:, None] - (LOOKBACK - 1) + np.arange(LOOKBACK)[None, :], 0, T - 1)
    return z[idx]  # (T, L, 7)


def tensors(eps, mean, sd):
    xs = [windows(e["x"], mean, sd) for e in eps]
    ms = [np.full(len(e["x"]), e["m"], np.float32) for e in eps]
    return torch.from_numpy(np.concatenate(xs)), torch.from_numpy(np.concatenate(ms))


def head(z):
    m = torch.sigmoid(z[:, 0])
    k = 2.0 + (K_MAX - 2.0) * torch.sigmoid(z[:, 1])
    return 1.0 + m * (k - 2.0), 1.0 + (1.0 - m) * (k - 2.0)


def nll(z, target_u):
    a, b = head(z)
    return -torch.distributions.Beta(a, b).log_prob(target_u).mean()


def train(train_eps, val_eps, seed, max_epochs, patience):
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    rows = np.concatenate([e["x"] for e in train_eps])
    mean, sd = rows.mean(0), rows.std(0) + 1e-6
    xt, mt = tensors(train_eps, mean, sd)
    xv, mv = tensors(val_eps, mean, sd)
    net = BetaLstm(7, 100, 50, 20, 0.1)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    best, best_state, since, epochs = float("inf"), None, 0, 0
    for epoch in range(max_epochs):
        net.train()
        perm = torch.from_numpy(rng.permutation(len(xt)))
        for i in range(0, len(perm), 512):
            j = perm[i:i + 512]
            opt.zero_grad()
            loss = nll(net(xt[j]), mt[j])
            loss.backward()
            opt.step()
        net.eval()
        with torch.no_grad():
            v = float(sum(nll(net(xv[i:i + 4096]), mv[i:i + 4096]) * len(xv[i:i + 4096])
                          for i in range(0, len(xv), 4096)) / len(xv))
        epochs = epoch + 1
        if v < best - 1e-6:
            best, best_state, since = v, {k: t.clone() for k, t in net.state_dict().items()}, 0
        else:
            since += 1
            if since >= patience:
                break
    net.load_state_dict(best_state)
    net.eval()
    return net, mean, sd, {"epochs": epochs, "best_val_nll": best}


def cell_edges(u):
    order = np.argsort(u, kind="stable")
    lo, hi = np.zeros(len(u)), np.ones(len(u))
    for r, i in enumerate(order):
        if r > 0:
            lo[i] = np.clip(0.5 * (u[order[r - 1]] + u[i]), 0, 1)
        if r + 1 < len(u):
            hi[i] = np.clip(0.5 * (u[i] + u[order[r + 1]]), 0, 1)
    return lo, hi


# Cell masses by the midpoint rule on a fine grid (no SciPy needed; the
# argmax over cells is what is scored, and 4000 cells of width 2.5e-4 decide it).
GRID = (np.arange(4000) + 0.5) / 4000


def correct_rate(net, mean, sd, eps):
    rates = []
    grid = torch.from_numpy(GRID)[None, :]
    with torch.no_grad():
        for e in eps:
            a, b = head(net(torch.from_numpy(windows(e["x"][:e["reach"]], mean, sd))))
            dens = torch.distributions.Beta(a.double()[:, None], b.double()[:, None]).log_prob(grid).exp().numpy()
            lo, hi = cell_edges(e["u"])
            p = np.stack([dens[:, (GRID >= l) & (GRID < h)].sum(1) for l, h in zip(lo, hi)], 1)
            rates.append(float(np.mean(p.argmax(1) == e["target"])))
    return rates


def summary(rates, seed=1, n=2000):
    r = np.asarray(rates)
    boot = np.random.default_rng(seed).choice(r, (n, len(r))).mean(1)
    return {"episodes": len(r), "correct_rate": float(r.mean()), "ci_low": float(np.percentile(boot, 2.5)),
            "ci_high": float(np.percentile(boot, 97.5))}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--train", required=True, help="schema-v1 pick_place file: train split trains, val stops early")
    ap.add_argument("--score", action="append", default=[], help="file scored per operator_style (all episodes)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--epochs", type=int, default=150)
    ap.add_argument("--patience", type=int, default=15)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", help="write the JSON here too")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    t0 = time.time()
    net, mean, sd, info = train(load(a.train, "train"), load(a.train, "val"), a.seed, a.epochs, a.patience)
    res = {"reference": "scripts/reference_beta_lstm.py", "train_file": a.train, "seed": a.seed, **info,
           "train_seconds": round(time.time() - t0, 1),
           "test": summary(correct_rate(net, mean, sd, load(a.train, "test")), a.seed), "per_style": {}}
    for path in a.score:
        eps = load(path, "all")
        for style in sorted({e["style"] for e in eps}):
            res["per_style"][style or "(none)"] = summary(correct_rate(net, mean, sd, [e for e in eps if e["style"] == style]), a.seed)
        res["score_file"] = path
    text = json.dumps(res, indent=1)
    print(text)
    if a.out:
        tmp = a.out + ".tmp"
        with open(tmp, "w") as f:
            f.write(text + "\n")
        os.replace(tmp, a.out)


if __name__ == "__main__":
    main()
