#!/usr/bin/env python3
"""PyTorch-Python reference of the run-time target predictor's networks, for
`teleintent bench` (Debian's python3-torch; a development-time tool, never a
runtime dependency). Same architecture as the trained run: LSTM(F -> H) over
the look-back window (or one stateful step for look-back 0), dense D1, D2, 2,
then the blended MLP (B -> B1 -> B2 -> K); random weights, one thread.
With --grasp: the grasp predictor's per-frame work instead (encoder CNN on
the new 100x100 depth frame, the window's frame features in a ring, the
encoder BiLSTM -> latent, the hand LSTM over the window, dense, MDN and palm
heads), sizes from the trained runs.
Prints one JSON object with the per-step latency percentiles in microseconds.
"""
import argparse
import json
import time

import torch


def report(times):
    """Prints the JSON line `teleintent bench` reads: latency percentiles in microseconds."""
    times.sort()
    q = lambda f: times[min(len(times) - 1, int(f * len(times)))]
    print(json.dumps({"p50_us": q(0.5), "p99_us": q(0.99), "max_us": times[-1], "steps": len(times),
                      "torch": torch.__version__}))


def main():
    ap = argparse.ArgumentParser()
    for k, v in [("features", 7), ("hidden", 100), ("dense1", 50), ("dense2", 20), ("lookback", 7),
                 ("blend_in", 17), ("blend1", 50), ("blend2", 20), ("objects", 3), ("steps", 10000),
                 ("image", 100), ("c1", 16), ("c2", 32), ("c3", 64), ("c4", 64), ("feature", 128), ("ae_hidden", 64),
                 ("window", 7), ("hand_hidden", 64), ("dense", 128), ("components", 5)]:
        ap.add_argument("--" + k.replace("_", "-"), type=int, default=v)
    ap.add_argument("--grasp", action="store_true", help="time the grasp networks per depth frame")
    a = ap.parse_args()
    torch.set_num_threads(1)
    if a.grasp:
        return grasp(a)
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
    report(times)


def grasp(a):
    torch.manual_seed(0)
    nn = torch.nn
    enc = nn.Sequential(nn.Conv2d(1, a.c1, 5, 2, 2), nn.ReLU(), nn.Conv2d(a.c1, a.c2, 3, 2, 1), nn.ReLU(),
                        nn.Conv2d(a.c2, a.c3, 3, 2, 1), nn.ReLU(), nn.Conv2d(a.c3, a.c4, 3, 2, 1), nn.ReLU(), nn.Flatten())
    with torch.no_grad():
        flat = enc(torch.zeros(1, 1, a.image, a.image)).shape[1]
    efc = nn.Linear(flat, a.feature)
    enc_lstm = nn.LSTM(a.feature, a.ae_hidden, batch_first=True, bidirectional=True)
    hand_lstm = nn.LSTM(9, a.hand_hidden, batch_first=True)
    fc = nn.Linear(2 * a.ae_hidden + a.hand_hidden, a.dense)
    mdn = nn.Linear(a.dense, 5 * a.components)
    palm = nn.Linear(a.dense, 3)
    for m in (enc, efc, enc_lstm, hand_lstm, fc, mdn, palm):
        m.eval()
    feats = torch.zeros(1, a.window, a.feature)
    hand = torch.zeros(1, a.window, 9)
    H = a.ae_hidden
    times = []
    frames = max(200, a.steps // 10)
    with torch.no_grad():
        for i in range(frames + 20):
            depth = torch.randint(0, 2000, (a.image, a.image), dtype=torch.int16)
            h = torch.randn(1, 1, 9)
            t0 = time.perf_counter_ns()
            x = (depth.float() / 1000.0).view(1, 1, a.image, a.image)
            f = torch.relu(efc(enc(x)))
            feats = torch.cat([feats[:, 1:], f.unsqueeze(1)], 1)
            out, _ = enc_lstm(feats)
            lat = torch.cat([out[:, -1, :H], out[:, 0, H:]], 1)
            hand = torch.cat([hand[:, 1:], h], 1)
            hh, _ = hand_lstm(hand)
            z = torch.relu(fc(torch.cat([lat, hh[:, -1]], 1)))
            raw = mdn(z)
            n = palm(z)
            n = n / n.norm(dim=1, keepdim=True).clamp_min(1e-6)
            float(raw[0, 0]) + float(n[0, 0])
            t1 = time.perf_counter_ns()
            if i >= 20:  # warm-up
                times.append((t1 - t0) / 1000.0)
    report(times)


if __name__ == "__main__":
    main()
