// Beta-distribution math in one place (BRIEF §4), double precision, no torch:
// log-density, mode, variance, the regularised incomplete beta (torch 1.13 has
// no betainc and its Beta.cdf raises, so it is written here) and the
// per-object cell probabilities over the object line. The differentiable
// training losses built on the same formulas are in beta_loss.h.
#pragma once
#include <vector>

namespace teleintent::dist {

double beta_log_pdf(double x, double a, double b);
double beta_mode(double a, double b);      // (a-1)/(a+b-2), a, b > 1
double beta_mean(double a, double b);
double beta_variance(double a, double b);  // ab / ((a+b)^2 (a+b+1))
// Regularised incomplete beta I_x(a, b) (continued fraction, modified Lentz).
double betainc(double a, double b, double x);

// Cell edges on [0, 1] for objects at line coordinates `u` (any order): cell i
// spans the midpoints to its neighbours in sorted order, the outer cells reach
// 0 and 1. Returns lo[i], hi[i] per object in the input order.
void cell_edges(const std::vector<double>& u, std::vector<double>& lo, std::vector<double>& hi);
// P(object i) = I_hi(a, b) - I_lo(a, b), summing to 1.
std::vector<double> cell_probabilities(double a, double b, const std::vector<double>& u);

// The Beta target of thesis eq. 3.1-3.3 (BRIEF §4): mode at m, concentration
// k = clamp(C/d, 2 + eps, k_max); alpha = 1 + m(k-2), beta = 1 + (1-m)(k-2).
struct BetaParams {
  double alpha, beta;
};
BetaParams beta_target(double m, double distance, double C = 1.0, double k_max = 100.0, double eps = 1e-3);

}  // namespace teleintent::dist
