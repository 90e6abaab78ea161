#!/usr/bin/env python3
"""PyTorch-Python reference of the run-time target predictor's networks, for
`teleintent bench` (Debian's python3-torch; a development-time tool, never a
runtime dependency). Same architecture as the trained run: LSTM(F -> H) over
the look-back window (or one stateful step for look-back 0), dense D1, D2, 2,
then the blended MLP (B -> B1 -> B2 -> K); random weights, one thread.
Prints one JSON object with the per-step latency percentiles in microseconds.
"""
import argparse
import json
import time

import torch


def main():
    ap = argparse.ArgumentParser()
    for k, v in [("features", 7), ("hidden", 100), ("dense1", 50), ("dense2", 20), ("lookback", 7),
                 ("blend_in", 17), ("blend1", 50), ("blend2", 20), ("objects", 3), ("steps", 10000)]:
        ap.add_argument("--" + k.replace("_", "-"), type=int, default=v)
    a = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    lstm = torch.nn.LSTM(a.features, a.hidden, batch_first=True)
    head = torch.nn.Sequential(torch.nn.Linear(a.hidden, a.dense1), torch.nn.ReLU(), torch.nn.Linear(a.dense1, a.dense2),
                               torch.nn.ReLU(), torch.nn.Linear(a.dense2, 2))
    blend = torch.nn.Sequential(torch.nn.Linear(a.blend_in, a.blend1), torch.nn.ReLU(), torch.nn.Linear(a.blend1, a.blend2),
                                torch.nn.ReLU(), torch.nn.Linear(a.blend2, a.objects))
    for m in (lstm, head, blend):
        m.eval()
    L = max(1, a.lookback)
    window = torch.zeros(1, L, a.features)
    state = None
    bin_ = torch.zeros(1, a.blend_in)
    times = []
    with torch.no_grad():
        for i in range(a.steps + 200):
            x = torch.randn(1, 1, a.features)
            t0 = time.perf_counter_ns()
            if a.lookback > 0:
                window = torch.cat([window[:, 1:], x], 1)
                out, _ = lstm(window)
                raw = head(out[:, -1])
            else:
                out, state = lstm(x, state)
                raw = head(out[:, -1])
            bin_[0, 0:2] = raw[0]
            p = torch.softmax(blend(bin_), 1)
            float(p[0, 0])
            t1 = time.perf_counter_ns()
            if i >= 200:  # warm-up
                times.append((t1 - t0) / 1000.0)
    times.sort()
    q = lambda f: times[min(len(times) - 1, int(f * len(times)))]
    print(json.dumps({"p50_us": q(0.5), "p99_us": q(0.99), "max_us": times[-1], "steps": len(times),
                      "torch": torch.__version__}))


if __name__ == "__main__":
    main()
