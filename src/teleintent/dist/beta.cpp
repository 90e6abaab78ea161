#include "teleintent/dist/beta.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace teleintent::dist {

double beta_log_pdf(double x, double a, double b) {
  if (x <= 0.0 || x >= 1.0) return -std::numeric_limits<double>::infinity();
  return (a - 1) * std::log(x) + (b - 1) * std::log1p(-x) + std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b);
}

double beta_mode(double a, double b) { return (a - 1) / (a + b - 2); }
double beta_mean(double a, double b) { return a / (a + b); }
double beta_variance(double a, double b) { return a * b / ((a + b) * (a + b) * (a + b + 1)); }

namespace {
// Continued fraction for I_x(a,b) (Numerical Recipes §6.4, modified Lentz).
double betacf(double a, double b, double x) {
  const double tiny = 1e-300, eps = 1e-15;
  const double qab = a + b, qap = a + 1, qam = a - 1;
  double c = 1, d = 1 - qab * x / qap;
  if (std::abs(d) < tiny) d = tiny;
  d = 1 / d;
  double h = d;
  for (int m = 1; m <= 10000; ++m) {
    const int m2 = 2 * m;
    double aa = m * (b - m) * x / ((qam + m2) * (a + m2));
    d = 1 + aa * d;
    if (std::abs(d) < tiny) d = tiny;
    c = 1 + aa / c;
    if (std::abs(c) < tiny) c = tiny;
    d = 1 / d;
    h *= d * c;
    aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
    d = 1 + aa * d;
    if (std::abs(d) < tiny) d = tiny;
    c = 1 + aa / c;
    if (std::abs(c) < tiny) c = tiny;
    d = 1 / d;
    const double del = d * c;
    h *= del;
    if (std::abs(del - 1) < eps) break;
  }
  return h;
}
}  // namespace

double betainc(double a, double b, double x) {
  if (x <= 0) return 0.0;
  if (x >= 1) return 1.0;
  const double lbt = std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) + a * std::log(x) + b * std::log1p(-x);
  // The fraction converges fast for x < (a+1)/(a+b+2); use symmetry otherwise.
  if (x < (a + 1) / (a + b + 2)) return std::exp(lbt) * betacf(a, b, x) / a;
  return 1.0 - std::exp(lbt) * betacf(b, a, 1 - x) / b;
}

void cell_edges(const std::vector<double>& u, std::vector<double>& lo, std::vector<double>& hi) {
  const size_t K = u.size();
  std::vector<size_t> order(K);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](size_t i, size_t j) { return u[i] < u[j]; });
  lo.assign(K, 0.0);
  hi.assign(K, 1.0);
  for (size_t r = 0; r < K; ++r) {
    const size_t i = order[r];
    if (r > 0) lo[i] = std::clamp(0.5 * (u[order[r - 1]] + u[i]), 0.0, 1.0);
    if (r + 1 < K) hi[i] = std::clamp(0.5 * (u[i] + u[order[r + 1]]), 0.0, 1.0);
  }
}

std::vector<double> cell_probabilities(double a, double b, const std::vector<double>& u) {
  std::vector<double> lo, hi, p(u.size());
  cell_edges(u, lo, hi);
  for (size_t i = 0; i < u.size(); ++i) p[i] = std::max(0.0, betainc(a, b, hi[i]) - betainc(a, b, lo[i]));
  return p;
}

BetaParams beta_target(double m, double distance, double C, double k_max, double eps) {
  m = std::clamp(m, 0.0, 1.0);
  const double k = std::clamp(C / std::max(distance, 1e-9), 2.0 + eps, k_max);
  return {1 + m * (k - 2), 1 + (1 - m) * (k - 2)};
}

}  // namespace teleintent::dist
