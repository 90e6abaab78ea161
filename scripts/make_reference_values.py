#!/usr/bin/env python3
"""Reference values for the distribution math tests, computed once and
committed under tests/fixtures/reference/, so the C++ tests have no Python
dependency:
  beta_scipy.csv, beta_cells_scipy.csv  - SciPy (betainc, beta.logpdf)
  mixture_torch.csv                     - torch.distributions (MixtureSameFamily of
                                          diagonal 2D Normals: log_prob, mean)

    /usr/bin/python3 scripts/make_reference_values.py   # needs python3-scipy, python3-torch (apt)
"""
import itertools
import os
import sys

try:
    import numpy as np
    from scipy import special, stats
except ImportError:
    sys.exit("make_reference_values.py: needs scipy (apt-get install python3-scipy); use /usr/bin/python3")

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "fixtures", "reference")


def main():
    os.makedirs(OUT, exist_ok=True)
    alphas = [1.0, 1.001, 1.5, 2.0, 3.7, 7.0, 12.5, 25.0, 49.0, 73.3, 99.0, 100.0]
    xs = [1e-4, 0.01, 0.05, 0.2, 0.33, 0.5, 0.61, 0.8, 0.95, 0.99, 0.9999]
    with open(os.path.join(OUT, "beta_scipy.csv"), "w") as f:
        f.write("# scipy %s: a,b,x,betainc,logpdf\n" % __import__("scipy").__version__)
        for a, b, x in itertools.product(alphas, alphas, xs):
            f.write("%.17g,%.17g,%.17g,%.17g,%.17g\n" % (a, b, x, special.betainc(a, b, x), stats.beta.logpdf(x, a, b)))
    # cell probabilities for 3 objects at u = 0.2, 0.5, 0.8 (cells split at midpoints)
    with open(os.path.join(OUT, "beta_cells_scipy.csv"), "w") as f:
        f.write("# a,b,p0,p1,p2 for u = (0.2, 0.5, 0.8)\n")
        for a, b in itertools.product([1.0, 2.0, 5.5, 20.0, 60.0, 99.0], repeat=2):
            edges = [0.0, 0.35, 0.65, 1.0]
            p = [special.betainc(a, b, edges[i + 1]) - special.betainc(a, b, edges[i]) for i in range(3)]
            f.write("%.17g,%.17g,%.17g,%.17g,%.17g\n" % (a, b, *p))
    try:
        import torch
        from torch import distributions as D
    except ImportError:
        sys.exit("make_reference_values.py: needs torch for the mixture values (apt-get install python3-torch)")
    g = torch.Generator().manual_seed(7)
    K = 5
    with open(os.path.join(OUT, "mixture_torch.csv"), "w") as f:
        f.write("# torch %s: 5 logits, 5x2 means, 5x2 scales, x, y, log_prob, mean_x, mean_y\n" % torch.__version__)
        for case in range(40):
            logits = torch.randn(K, generator=g, dtype=torch.float64) * 2
            means = torch.rand(K, 2, generator=g, dtype=torch.float64) * 100
            scales = torch.rand(K, 2, generator=g, dtype=torch.float64) * 10 + 0.5
            mix = D.MixtureSameFamily(D.Categorical(logits=logits), D.Independent(D.Normal(means, scales), 1))
            for _ in range(3):
                x = torch.rand(2, generator=g, dtype=torch.float64) * 100
                row = list(logits) + list(means.flatten()) + list(scales.flatten()) + list(x) + [mix.log_prob(x)] + list(mix.mean)
                f.write(",".join("%.17g" % float(v) for v in row) + "\n")
    print("wrote", os.path.normpath(OUT))


if __name__ == "__main__":
    main()
