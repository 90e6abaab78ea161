#!/usr/bin/env python3
"""PyTorch-Python reference of one autoencoder training step, for
scripts/bench_autoencoder.sh (Debian's python3-torch; a development-time
tool, never a runtime dependency).

The same network as models::ConvBiLstmAutoencoder with the options of
configs/models/autoencoder.yaml (or, with --first-net, the thesis-literal net
that old runs used; with --skips, the shipped config's decoder skip
connections): per-frame CNN (2x2 space-to-depth -> 3x3 conv c1 at 50x50
-> 3x3 stride-2 convs c2, c3, c4 -> 7x7), BatchNorm after every convolution,
a linear per-frame feature of 128, BiLSTM 64 per direction over the 7 frames,
the latent repeated 7 times into a second BiLSTM, the last step only through
fc -> transposed convolutions with coordinate channels -> 3x3 conv to 4
channels -> depth-to-space (--skips: the maps after e1, e2 and e3, averaged
over the window's frames, concatenated into the inputs of d4, d3 and d2); BCE, Adam 1e-3, batch 64 windows. Inputs are
random (the cost of a step does not depend on the values).

Also counts the step's FLOPs (2 x multiply-adds of every convolution, linear
and LSTM layer, x3 for forward + backward) and measures the sgemm rate
(torch.mm, the same OpenBLAS) at a convolution-sized shape, for the FLOP
bound. Prints one JSON object.
"""
import argparse
import ctypes
import json
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

from bench_train_reference import gemm_rate  # the same sgemm-rate measurement as the Beta-LSTM bench


def set_blas_threads(n):
    """OpenBLAS's own thread count (torch.set_num_threads does not reach it):
    teleintent trains with intra-op N and OpenBLAS 1 (core/threads.h), and two
    pools of 2 threads on 2 cores oversubscribe them. False if libblas.so.3 is
    not OpenBLAS."""
    try:
        ctypes.CDLL("libblas.so.3").openblas_set_num_threads(ctypes.c_int(n))
        return True
    except (OSError, AttributeError):
        return False


class AE(nn.Module):
    def __init__(self, c, first_net, skips=False):
        super().__init__()
        c1, c2, c3, c4 = c
        assert not (first_net and skips), "the first net had no skips"
        self.first, self.c4, self.skips = first_net, c4, skips
        k = 2 if skips else 1  # skips double the inputs of d2, d3, d4
        s2d = not first_net
        self.e1 = nn.Conv2d(4, c1, 3, 1, 1) if s2d else nn.Conv2d(1, c1, 5, 2, 2)
        self.e2, self.e3, self.e4 = nn.Conv2d(c1, c2, 3, 2, 1), nn.Conv2d(c2, c3, 3, 2, 1), nn.Conv2d(c3, c4, 3, 2, 1)
        bn = (lambda ch: nn.Identity()) if first_net else nn.BatchNorm2d
        self.be = nn.ModuleList([bn(c1), bn(c2), bn(c3), bn(c4)])
        self.bd = nn.ModuleList([bn(c3), bn(c2), bn(c1)])
        self.efc = nn.Linear(c4 * 49, 128)
        self.enc = nn.LSTM(128, 64, batch_first=True, bidirectional=True)
        self.dec = nn.LSTM(128, 64, batch_first=True, bidirectional=True)
        self.dfc = nn.Linear(128, c4 * 49)
        cc = 0 if first_net else 2
        self.d1 = nn.ConvTranspose2d(c4 + cc, c3, 3, 2, 1, output_padding=0)
        self.d2 = nn.ConvTranspose2d(k * c3, c2, 3, 2, 1, output_padding=0)
        self.d3 = nn.ConvTranspose2d(k * c2 + cc, c1, 3, 2, 1, output_padding=1)
        self.d4 = nn.ConvTranspose2d(c1, 1, 5, 2, 2, output_padding=1) if first_net else nn.Conv2d(k * c1, 4, 3, 1, 1)

    def coords(self, x):
        if self.first:
            return x
        n, _, h, w = x.shape
        yy = torch.linspace(-1, 1, h).view(1, 1, h, 1).expand(n, 1, h, w)
        xx = torch.linspace(-1, 1, w).view(1, 1, 1, w).expand(n, 1, h, w)
        return torch.cat([x, yy, xx], 1)

    def cnn(self, x, maps=None):
        if not self.first:
            x = F.pixel_unshuffle(x, 2)
        for i, (conv, bn) in enumerate(zip([self.e1, self.e2, self.e3, self.e4], self.be)):
            x = F.relu(bn(conv(x)))
            if maps is not None and i < 3:
                maps.append(x)
        x = self.efc(x.flatten(1))
        return F.relu(x) if self.first else x

    def features(self, x, b, s):
        """Micro-batches of 64 frames -> features (b*s, 128) and, with skips,
        the window means of the e1, e2, e3 maps [(b, c, h, w)] x 3."""
        if self.first:
            return self.cnn(x), []
        feats, parts = [], []
        for c in x.split(64):
            m = [] if self.skips else None
            feats.append(self.cnn(c, m))
            parts.append(m)
        skips = []
        if self.skips:
            for lv in range(3):
                m = torch.cat([p[lv] for p in parts])
                skips.append(m.view(b, s, *m.shape[1:]).mean(1))
        return torch.cat(feats), skips

    def forward(self, frames):
        b, s = frames.shape[:2]
        x = frames.reshape(b * s, 1, 100, 100)
        feat, skips = self.features(x, b, s)
        cat = (lambda y, lv: torch.cat([y, skips[lv]], 1)) if self.skips else (lambda y, lv: y)
        o, _ = self.enc(feat.view(b, s, 128))
        z = torch.cat([o[:, -1, :64], o[:, 0, 64:]], 1)
        h, _ = self.dec(z.unsqueeze(1).expand(b, s, 128).contiguous())
        so = s if self.first else 1
        h = h[:, -so:].reshape(b * so, 128)
        x = F.relu(self.dfc(h)).view(b * so, self.c4, 7, 7)
        x = F.relu(self.bd[0](self.d1(self.coords(x))))
        x = F.relu(self.bd[1](self.d2(cat(x, 2))))
        x = F.relu(self.bd[2](self.d3(self.coords(cat(x, 1)))))
        x = cat(x, 0)
        x = self.d4(x) if self.first else F.pixel_shuffle(self.d4(x), 2)
        return x.view(b, so, 1, 100, 100)


def step_flops(model, batch, window):
    """2 x multiply-adds of one forward pass, by hooks; a step is ~3x that (forward + backward)."""
    total = [0]

    def hook(m, inp, out):
        if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d)):
            if isinstance(m, nn.ConvTranspose2d):  # each input pixel scatters in_c x out_c x k x k
                total[0] += 2 * inp[0].numel() * m.weight.shape[1] * m.weight.shape[2] * m.weight.shape[3]
            else:
                total[0] += 2 * out.numel() * m.weight[0].numel()
        elif isinstance(m, nn.Linear):
            total[0] += 2 * out.numel() * m.in_features
        elif isinstance(m, nn.LSTM):
            x = inp[0]
            dirs = 2 if m.bidirectional else 1
            total[0] += 2 * x.shape[0] * x.shape[1] * dirs * 4 * m.hidden_size * (m.input_size + m.hidden_size)

    hs = [m.register_forward_hook(hook) for m in model.modules() if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d, nn.Linear, nn.LSTM))]
    with torch.no_grad():
        model(torch.rand(batch, window, 1, 100, 100))
    for h in hs:
        h.remove()
    return 3 * total[0]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=12)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--channels", default="8,16,32,32")
    ap.add_argument("--first-net", action="store_true")
    ap.add_argument("--skips", action="store_true", help="the decoder's skip connections (the shipped config)")
    ap.add_argument("--blas-threads", type=int, default=1,
                    help="OpenBLAS threads during the steps (teleintent's training: 1); the sgemm rate uses --threads")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    blas = set_blas_threads(a.blas_threads)
    torch.manual_seed(1)
    c = [int(x) for x in a.channels.split(",")]
    model = AE(c, a.first_net, a.skips)
    opt = torch.optim.Adam(model.parameters(), 1e-3)
    B, S = 64, 7
    x = torch.rand(B, S, 1, 100, 100)
    y = (torch.rand(B, S if a.first_net else 1, 1, 100, 100) < 0.06).float()
    times = []
    for i in range(a.steps):
        t = time.perf_counter()
        logits = model(x)
        loss = F.mse_loss(torch.sigmoid(logits), y) if a.first_net else F.binary_cross_entropy_with_logits(logits, y)
        opt.zero_grad()
        loss.backward()
        opt.step()
        times.append(time.perf_counter() - t)
    times = sorted(times[2:])  # the first steps warm the allocator
    med = times[len(times) // 2]
    flops = step_flops(model, B, S)
    # sgemm at an im2col-like shape of the encoder's middle layers (64 frames x 25x25 pixels, 16x9 -> 32)
    set_blas_threads(a.threads)  # the bound: what the BLAS does with all the step's threads
    rate = gemm_rate(64 * 625, 144, 32, 20)
    print(json.dumps({"channels": c, "first_net": a.first_net, "skips": a.skips, "threads": a.threads,
                      "blas_threads": a.blas_threads if blas else "not OpenBLAS", "median_step_s": med,
                      "step_gflop": flops / 1e9, "achieved_gflops": flops / med / 1e9, "sgemm_gflops": rate / 1e9,
                      "flop_bound_s": flops / rate}))


if __name__ == "__main__":
    main()
