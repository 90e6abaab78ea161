// Mixture of K diagonal 2D Gaussians - the grasp-point density of the
// LSTM-MDN (thesis §2.2.3, §3.3.2) - beside the Beta math:
// weights as logits, scales with a floor, everything in log space.
#pragma once
#include <torch/types.h>

#include <array>
#include <vector>

#include "teleintent/core/rng.h"

namespace teleintent::dist {

// Double-precision evaluation (evaluation, plots, run time).
struct Mixture2 {
  std::vector<double> logits;  // (K)
  std::vector<double> mean;    // (K, 2)
  std::vector<double> scale;   // (K, 2) standard deviations, > 0
  int components() const { return static_cast<int>(logits.size()); }
  std::vector<double> weights() const;           // softmax(logits)
  double log_density(double x, double y) const;  // log sum_k w_k N(x; mu_k, diag s_k^2)
  std::array<double, 2> mean_point() const;      // sum_k w_k mu_k
  int top_component() const;                     // argmax_k w_k
  std::array<double, 2> sample(Rng& rng) const;
  // Density at pixel centres (j + 0.5, i + 0.5) of an H x W grid, row-major.
  std::vector<float> density_image(int H, int W) const;
  // The pixel centre (x, y) that maximises density x prior, prior an H x W
  // row-major image of probabilities (e.g. an object mask), in log space: a
  // pixel of prior 0 counts as 1e-6, so with no prior mass it is the mode on the grid.
  std::array<double, 2> map_pixel(const float* prior, int H, int W) const;
};

// Network head: raw (N, 5K) = [logits K | means 2K | raw scales 2K] ->
// scale = softplus(raw) + floor.
struct MdnHead {
  torch::Tensor logits;  // (N, K)
  torch::Tensor mean;    // (N, K, 2)
  torch::Tensor scale;   // (N, K, 2)
};
MdnHead mdn_head(const torch::Tensor& raw, int64_t K, double scale_floor);
// -log p(y) per row (N), y (N, 2), by log-sum-exp over the components.
torch::Tensor mdn_nll(const MdnHead& h, const torch::Tensor& y);
// -log p(y) per row (N) of the mixture times a piecewise-constant prior,
// renormalised: p(y) = f(y) m(y) / Z, Z = integral of f m over the plane.
// prior (N, G*G): occupancy of the G x G cells of the unit image, row-major
// (row = y), clamped below at `floor`, which is also the prior outside the
// image. Z sums each component's exact cell masses (Gaussian CDFs), so a
// component narrower than a cell cannot shrink Z (a sum over cell centres could).
torch::Tensor mdn_masked_nll(const MdnHead& h, const torch::Tensor& y, const torch::Tensor& prior, int64_t G,
                             double floor);
// Row n of a head as a Mixture2.
Mixture2 to_mixture(const MdnHead& h, int64_t n);

}  // namespace teleintent::dist
