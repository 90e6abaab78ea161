#include "teleintent/dist/beta_loss.h"

#include <cmath>
#include <vector>

#include "teleintent/core/error.h"

namespace teleintent::dist {

BetaHead beta_head(const torch::Tensor& z, double k_max) {
  TORCH_CHECK(z.dim() == 2 && z.size(1) == 2, "beta_head expects (N, 2) raw outputs, got ", z.sizes());
  BetaHead h;
  h.m = torch::sigmoid(z.select(1, 0));
  h.k = 2.0 + (k_max - 2.0) * torch::sigmoid(z.select(1, 1));
  h.alpha = 1.0 + h.m * (h.k - 2.0);
  h.beta = 1.0 + (1.0 - h.m) * (h.k - 2.0);
  return h;
}

torch::Tensor beta_log_prob(const torch::Tensor& x, const torch::Tensor& a, const torch::Tensor& b) {
  const auto xc = x.clamp(1e-6, 1 - 1e-6);
  return (a - 1) * torch::log(xc) + (b - 1) * torch::log1p(-xc) + torch::lgamma(a + b) - torch::lgamma(a) -
         torch::lgamma(b);
}

namespace {
// Gauss-Legendre nodes and weights on [-1, 1] (Newton on P_n; Golub-Welsch is
// overkill for a fixed small n).
void gauss_legendre(int n, std::vector<double>& x, std::vector<double>& w) {
  x.resize(n);
  w.resize(n);
  for (int i = 0; i < n; ++i) {
    double z = std::cos(M_PI * (i + 0.75) / (n + 0.5)), pp = 0;
    for (int it = 0; it < 100; ++it) {
      double p1 = 1, p2 = 0;
      for (int j = 1; j <= n; ++j) {
        const double p3 = p2;
        p2 = p1;
        p1 = ((2 * j - 1) * z * p2 - (j - 1) * p3) / j;
      }
      pp = n * (z * p1 - p2) / (z * z - 1);
      const double z1 = z;
      z = z1 - p1 / pp;
      if (std::abs(z - z1) < 1e-15) break;
    }
    x[i] = -z;
    w[i] = 2 / ((1 - z * z) * pp * pp);
  }
}
}  // namespace

torch::Tensor beta_log_cell_prob(const torch::Tensor& a, const torch::Tensor& b, const torch::Tensor& lo,
                                 const torch::Tensor& hi) {
  static const auto nodes = [] {
    std::vector<double> x, w;
    gauss_legendre(32, x, w);
    std::vector<float> xf(x.begin(), x.end()), lw;
    for (double v : w) lw.push_back(static_cast<float>(std::log(v)));
    return std::make_pair(torch::tensor(xf), torch::tensor(lw));
  }();
  const auto xn = nodes.first.to(a.device()).unsqueeze(0);   // (1, 32)
  const auto lw = nodes.second.to(a.device()).unsqueeze(0);  // (1, 32)
  const auto half = ((hi - lo) * 0.5).clamp_min(1e-9).unsqueeze(1);  // (N, 1)
  const auto mid = ((hi + lo) * 0.5).unsqueeze(1);
  const auto x = mid + half * xn;                                     // (N, 32)
  const auto lp = beta_log_prob(x, a.unsqueeze(1), b.unsqueeze(1));   // (N, 32)
  return torch::logsumexp(lp + lw, 1) + torch::log(half.squeeze(1));
}

BetaLoss parse_beta_loss(const std::string& name) {
  if (name == "param") return BetaLoss::kParam;
  if (name == "nll") return BetaLoss::kNll;
  if (name == "cell") return BetaLoss::kCell;
  throw ConfigError("config key 'model.loss': expected one of param|nll|cell, got '" + name + "'");
}

torch::Tensor beta_loss(BetaLoss kind, const BetaHead& h, const torch::Tensor& target_alpha,
                        const torch::Tensor& target_beta, const torch::Tensor& target_m, const torch::Tensor& cell_lo,
                        const torch::Tensor& cell_hi, double k_max) {
  switch (kind) {
    case BetaLoss::kParam:
      return ((h.alpha - target_alpha) / k_max).pow(2) + ((h.beta - target_beta) / k_max).pow(2);
    case BetaLoss::kNll:
      return -beta_log_prob(target_m, h.alpha, h.beta);
    case BetaLoss::kCell:
      return -beta_log_cell_prob(h.alpha, h.beta, cell_lo, cell_hi);
  }
  return {};
}

}  // namespace teleintent::dist
