#include "teleintent/dist/mixture.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace teleintent::dist {

namespace {
constexpr double kLog2Pi = 1.8378770664093454836;
double logsumexp(const std::vector<double>& v) {
  const double m = *std::max_element(v.begin(), v.end());
  double s = 0;
  for (double x : v) s += std::exp(x - m);
  return m + std::log(s);
}
}  // namespace

std::vector<double> Mixture2::weights() const {
  const double lse = logsumexp(logits);
  std::vector<double> w(logits.size());
  for (size_t k = 0; k < w.size(); ++k) w[k] = std::exp(logits[k] - lse);
  return w;
}

double Mixture2::log_density(double x, double y) const {
  const double lse = logsumexp(logits);
  std::vector<double> terms(logits.size());
  for (size_t k = 0; k < terms.size(); ++k) {
    const double sx = scale[2 * k], sy = scale[2 * k + 1];
    const double zx = (x - mean[2 * k]) / sx, zy = (y - mean[2 * k + 1]) / sy;
    terms[k] = logits[k] - lse - kLog2Pi - std::log(sx) - std::log(sy) - 0.5 * (zx * zx + zy * zy);
  }
  return logsumexp(terms);
}

std::array<double, 2> Mixture2::mean_point() const {
  // softmax weights on the fly: allocation-free (the run-time grasp step calls this)
  double mx = -std::numeric_limits<double>::infinity();
  for (double l : logits) mx = std::max(mx, l);
  double total = 0;
  std::array<double, 2> m{0, 0};
  for (size_t k = 0; k < logits.size(); ++k) {
    const double w = std::exp(logits[k] - mx);
    total += w;
    m[0] += w * mean[2 * k], m[1] += w * mean[2 * k + 1];
  }
  return {m[0] / total, m[1] / total};
}

int Mixture2::top_component() const {
  return static_cast<int>(std::max_element(logits.begin(), logits.end()) - logits.begin());
}

std::array<double, 2> Mixture2::sample(Rng& rng) const {
  const auto w = weights();
  double u = rng.uniform(), c = 0;
  size_t k = 0;
  for (; k + 1 < w.size(); ++k) {
    c += w[k];
    if (u < c) break;
  }
  return {rng.normal(mean[2 * k], scale[2 * k]), rng.normal(mean[2 * k + 1], scale[2 * k + 1])};
}

std::vector<float> Mixture2::density_image(int H, int W) const {
  std::vector<float> img(size_t(H) * W);
  for (int i = 0; i < H; ++i)
    for (int j = 0; j < W; ++j) img[size_t(i) * W + j] = static_cast<float>(std::exp(log_density(j + 0.5, i + 0.5)));
  return img;
}

std::array<double, 2> Mixture2::map_pixel(const float* prior, int H, int W) const {
  std::array<double, 2> best{0.5, 0.5};
  double bv = -std::numeric_limits<double>::infinity();
  for (int i = 0; i < H; ++i)
    for (int j = 0; j < W; ++j) {
      const double v = log_density(j + 0.5, i + 0.5) + std::log(double(prior[size_t(i) * W + j]) + 1e-6);
      if (v > bv) bv = v, best = {j + 0.5, i + 0.5};
    }
  return best;
}

MdnHead mdn_head(const torch::Tensor& raw, int64_t K, double scale_floor) {
  TORCH_CHECK(raw.dim() == 2 && raw.size(1) == 5 * K, "mdn_head expects (N, 5K = ", 5 * K, "), got ", raw.sizes());
  const auto N = raw.size(0);
  MdnHead h;
  h.logits = raw.narrow(1, 0, K);
  h.mean = raw.narrow(1, K, 2 * K).reshape({N, K, 2});
  h.scale = torch::nn::functional::softplus(raw.narrow(1, 3 * K, 2 * K)).reshape({N, K, 2}) + scale_floor;
  return h;
}

torch::Tensor mdn_nll(const MdnHead& h, const torch::Tensor& y) {
  TORCH_CHECK(y.dim() == 2 && y.size(1) == 2, "mdn_nll expects targets (N, 2), got ", y.sizes());
  const auto z = (y.unsqueeze(1) - h.mean) / h.scale;                               // (N, K, 2)
  const auto comp = -kLog2Pi - torch::log(h.scale).sum(2) - 0.5 * z.pow(2).sum(2);  // (N, K)
  const auto logw = torch::log_softmax(h.logits, 1);
  return -torch::logsumexp(logw + comp, 1);
}

torch::Tensor mdn_masked_nll(const MdnHead& h, const torch::Tensor& y, const torch::Tensor& prior, int64_t G,
                             double floor) {
  const auto N = y.size(0);
  TORCH_CHECK(G > 0 && prior.dim() == 2 && prior.size(0) == N && prior.size(1) == G * G,
              "mdn_masked_nll expects a prior (N, G*G = ", G * G, "), got ", prior.sizes());
  TORCH_CHECK(floor > 0 && floor <= 1, "mdn_masked_nll: floor must be in (0, 1], got ", floor);
  const auto m = prior.clamp(floor, 1.0);
  const auto edges = torch::linspace(0.0, 1.0, G + 1, y.options()).view({1, 1, 1, G + 1});
  const auto cdf = 0.5 * (1 + torch::erf((edges - h.mean.unsqueeze(3)) / (h.scale.unsqueeze(3) * std::sqrt(2.0))));
  const auto cell = cdf.narrow(3, 1, G) - cdf.narrow(3, 0, G);                       // (N, K, 2, G): x, y cell masses
  const auto w = torch::softmax(h.logits, 1);
  const auto mass = torch::einsum("nk,nki,nkj->nij", {w, cell.select(2, 1), cell.select(2, 0)}).reshape({N, G * G});
  const auto inside = mass.sum(1);
  const auto Z = ((mass * m).sum(1) + floor * (1 - inside).clamp_min(0)).clamp_min(0.5 * floor);
  const auto inside_y = (y >= 0).all(1).logical_and((y < 1).all(1));
  const auto ij = (y * double(G)).floor().clamp(0, double(G - 1)).to(torch::kLong);  // (N, 2): column, row
  const auto m_y = torch::where(inside_y, m.gather(1, (ij.select(1, 1) * G + ij.select(1, 0)).unsqueeze(1)).squeeze(1),
                                torch::full_like(inside, floor));
  return mdn_nll(h, y) - torch::log(m_y) + torch::log(Z);
}

Mixture2 to_mixture(const MdnHead& h, int64_t n) {
  Mixture2 m;
  const auto l = h.logits[n].to(torch::kDouble).contiguous(), mu = h.mean[n].to(torch::kDouble).contiguous(),
             s = h.scale[n].to(torch::kDouble).contiguous();
  m.logits.assign(l.data_ptr<double>(), l.data_ptr<double>() + l.numel());
  m.mean.assign(mu.data_ptr<double>(), mu.data_ptr<double>() + mu.numel());
  m.scale.assign(s.data_ptr<double>(), s.data_ptr<double>() + s.numel());
  return m;
}

}  // namespace teleintent::dist
