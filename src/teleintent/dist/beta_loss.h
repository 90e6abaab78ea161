// Differentiable Beta head and losses for training (BRIEF §4), in torch.
//   raw z (N, 2) -> m = sigmoid(z0), k = 2 + (k_max - 2) sigmoid(z1),
//   alpha = 1 + m (k - 2), beta = 1 + (1 - m)(k - 2)
// so alpha, beta > 1 and alpha + beta = k <= k_max (the NLL of a point target
// then has a lower bound).
#pragma once
#include <torch/types.h>

#include <string>

namespace teleintent::dist {

struct BetaHead {
  torch::Tensor alpha, beta;  // (N)
  torch::Tensor m, k;         // mode and concentration, (N)
};

BetaHead beta_head(const torch::Tensor& z, double k_max);

// log Beta(x | a, b), elementwise.
torch::Tensor beta_log_prob(const torch::Tensor& x, const torch::Tensor& a, const torch::Tensor& b);

// log P(lo <= X <= hi) by 32-point Gauss-Legendre quadrature of the density
// in log space (log-sum-exp): differentiable in a and b. All (N).
torch::Tensor beta_log_cell_prob(const torch::Tensor& a, const torch::Tensor& b, const torch::Tensor& lo,
                                 const torch::Tensor& hi);

enum class BetaLoss { kParam, kNll, kCell };
BetaLoss parse_beta_loss(const std::string& name);

// Per-sample losses (N): kParam: squared error of (alpha, beta)/k_max against
// the target parameters (thesis); kNll: -log Beta(m_target); kCell: -log P(cell).
torch::Tensor beta_loss(BetaLoss kind, const BetaHead& h, const torch::Tensor& target_alpha,
                        const torch::Tensor& target_beta, const torch::Tensor& target_m, const torch::Tensor& cell_lo,
                        const torch::Tensor& cell_hi, double k_max);

}  // namespace teleintent::dist
