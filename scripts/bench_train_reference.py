#!/usr/bin/env python3
"""PyTorch-Python reference training loop of the Beta-LSTM, for
scripts/bench_training.sh (Debian's python3-torch and python3-h5py; a
development-time tool, never a runtime dependency).

Same architecture and hyperparameters as configs/models/beta_lstm.yaml:
LSTM(7 -> 100) over look-back windows of 7 samples, dense 50, 20, 2 with
ReLU and dropout 0.1, the Beta head (m = sigmoid, k = 2 + (k_max - 2)
sigmoid), the 'param' loss ((alpha - a*)^2 + (beta - b*)^2) / k_max^2, Adam
lr 1e-3, gradient clipping at 1.0, batch 512, shuffled windows. Inputs are
the file's train-split episodes: grab, hand velocity, hand position relative
to the episode start, standardised. Targets are drawn at random: they do
not change the cost of a step.

Also measures the sgemm rate (torch.mm, the same OpenBLAS) at the LSTM's
GEMM shapes, for the FLOP bound. Prints one JSON object.
"""
import argparse
import json
import time

import h5py
import numpy as np
import torch


def windows(path, lookback):
    xs = []
    with h5py.File(path, "r") as f:
        names = [n.decode() if isinstance(n, bytes) else n for n in f["splits/train"][()]]
        for n in names:
            g = f["episodes"][n]
            pos = g["hand/position"][()].astype(np.float32)
            x = np.concatenate([g["hand/grab"][()][:, None], g["hand/velocity"][()], pos - pos[:1]], 1).astype(np.float32)
            T = len(x)
            idx = np.clip(np.arange(T)[:, None] - (lookback - 1) + np.arange(lookback)[None, :], 0, T - 1)
            xs.append(x[idx])  # (T, L, 7)
    x = np.concatenate(xs, 0)
    x = (x - x.reshape(-1, x.shape[2]).mean(0)) / (x.reshape(-1, x.shape[2]).std(0) + 1e-6)
    return torch.from_numpy(x.astype(np.float32))


class BetaLstm(torch.nn.Module):
    def __init__(self, f, h, d1, d2, p):
        super().__init__()
        self.lstm = torch.nn.LSTM(f, h, batch_first=True)
        self.fc1, self.fc2, self.out = torch.nn.Linear(h, d1), torch.nn.Linear(d1, d2), torch.nn.Linear(d2, 2)
        self.drop = torch.nn.Dropout(p)

    def forward(self, x):
        y, _ = self.lstm(x)
        y = self.drop(y[:, -1])
        y = self.drop(torch.relu(self.fc1(y)))
        return self.out(torch.relu(self.fc2(y)))


def gemm_rate(m, k, n, reps):
    a, b = torch.randn(m, k), torch.randn(k, n)
    for _ in range(3):
        torch.mm(a, b)
    t0 = time.perf_counter()
    for _ in range(reps):
        torch.mm(a, b)
    return 2.0 * m * k * n * reps / (time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default="data/pick_place.h5")
    ap.add_argument("--epochs", type=int, default=3)
    ap.add_argument("--batch", type=int, default=512)
    ap.add_argument("--lookback", type=int, default=7)
    ap.add_argument("--hidden", type=int, default=100)
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(1)
    x = windows(a.data, a.lookback)
    n = x.shape[0]
    ta, tb = 1 + 50 * torch.rand(n), 1 + 50 * torch.rand(n)
    model = BetaLstm(x.shape[2], a.hidden, 50, 20, 0.1)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    k_max = 100.0
    epoch_rates, step_ms = [], []
    for epoch in range(a.epochs):
        order = torch.randperm(n)
        t0 = time.perf_counter()
        steps = 0
        for s in range(0, n, a.batch):
            idx = order[s:s + a.batch]
            raw = model(x[idx])
            m = torch.sigmoid(raw[:, 0])
            k = 2 + (k_max - 2) * torch.sigmoid(raw[:, 1])
            al, be = 1 + m * (k - 2), 1 + (1 - m) * (k - 2)
            loss = (((al - ta[idx]) / k_max) ** 2 + ((be - tb[idx]) / k_max) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
            opt.step()
            steps += 1
        dt = time.perf_counter() - t0
        epoch_rates.append(n / dt)
        step_ms.append(1000 * dt / steps)
    use = epoch_rates[1:] or epoch_rates
    H, F, B = a.hidden, x.shape[2], a.batch
    print(json.dumps({
        "windows": n, "epochs": a.epochs, "threads": a.threads,
        "samples_per_s_median": float(np.median(use)), "ms_per_step_median": float(np.median(step_ms[1:] or step_ms)),
        "samples_per_s_epochs": epoch_rates,
        # sgemm at the LSTM's shapes: input projection (B x F) @ (F x 4H), recurrent (B x H) @ (H x 4H),
        # its weight gradient (4H x B) @ (B x H), and a large square product
        "gflops_recurrent": gemm_rate(B, H, 4 * H, 400) / 1e9,
        "gflops_weight_grad": gemm_rate(4 * H, B, H, 400) / 1e9,
        "gflops_input": gemm_rate(B, F, 4 * H, 400) / 1e9,
        "gflops_square_1024": gemm_rate(1024, 1024, 1024, 5) / 1e9,
        "torch": torch.__version__}))


if __name__ == "__main__":
    main()
