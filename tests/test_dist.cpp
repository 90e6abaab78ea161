// Beta math against SciPy reference values (scripts/make_reference_values.py,
// committed under tests/fixtures/reference/) and the torch losses against it.
#include <catch2/catch.hpp>
#include <torch/torch.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "teleintent/dist/beta.h"
#include "teleintent/dist/beta_loss.h"
#include "test_util.h"

using namespace teleintent;

namespace {
std::vector<std::vector<double>> read_csv(const std::string& path) {
  std::ifstream in(path);
  REQUIRE(in);
  std::vector<std::vector<double>> rows;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<double> r;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) r.push_back(std::stod(c));
    rows.push_back(r);
  }
  return rows;
}
}  // namespace

TEST_CASE("regularised incomplete beta and log-density match SciPy over alpha, beta in [1, 100]", "[dist]") {
  const auto rows = read_csv(testutil::fixture("reference/beta_scipy.csv"));
  REQUIRE(rows.size() > 1000);
  double worst_inc = 0, worst_pdf = 0;
  for (const auto& r : rows) {
    const double a = r[0], b = r[1], x = r[2];
    worst_inc = std::max(worst_inc, std::abs(dist::betainc(a, b, x) - r[3]));
    if (std::isfinite(r[4])) worst_pdf = std::max(worst_pdf, std::abs(dist::beta_log_pdf(x, a, b) - r[4]) / std::max(1.0, std::abs(r[4])));
  }
  CHECK(worst_inc < 1e-12);
  CHECK(worst_pdf < 1e-12);
  CHECK(dist::betainc(2, 3, 0.0) == 0.0);
  CHECK(dist::betainc(2, 3, 1.0) == 1.0);
}

TEST_CASE("cell probabilities integrate the density between object midpoints", "[dist]") {
  const auto rows = read_csv(testutil::fixture("reference/beta_cells_scipy.csv"));
  for (const auto& r : rows) {
    const auto p = dist::cell_probabilities(r[0], r[1], {0.5, 0.2, 0.8});  // input order is kept
    CHECK(p[1] == Approx(r[2]).margin(1e-12));
    CHECK(p[0] == Approx(r[3]).margin(1e-12));
    CHECK(p[2] == Approx(r[4]).margin(1e-12));
    CHECK(p[0] + p[1] + p[2] == Approx(1.0).margin(1e-12));
  }
}

TEST_CASE("the Beta target puts the mode at the target and alpha + beta = k", "[dist]") {
  for (double m : {0.1, 0.37, 0.5, 0.9}) {
    for (double d : {0.005, 0.05, 0.3, 2.0}) {
      const auto p = dist::beta_target(m, d, 1.0, 100.0);
      const double k = std::clamp(1.0 / d, 2.0 + 1e-3, 100.0);
      CHECK(p.alpha + p.beta == Approx(k));
      CHECK(dist::beta_mode(p.alpha, p.beta) == Approx(m));
      CHECK(p.alpha >= 1.0);
      CHECK(p.beta >= 1.0);
    }
  }
  CHECK(dist::beta_variance(2, 3) == Approx(6.0 / (25 * 6)));
  CHECK(dist::beta_mean(2, 6) == Approx(0.25));
}

TEST_CASE("the network head keeps alpha, beta > 1 and alpha + beta <= k_max", "[dist]") {
  const auto z = torch::tensor({-50.f, -50.f, 0.f, 0.f, 50.f, 50.f, 3.f, -3.f}).reshape({4, 2});
  const auto h = dist::beta_head(z, 100.0);
  CHECK((h.alpha >= 1.0).all().item<bool>());
  CHECK((h.beta >= 1.0).all().item<bool>());
  CHECK(((h.alpha + h.beta) <= 100.0 + 1e-4).all().item<bool>());
  CHECK(h.m[1].item<float>() == Approx(0.5));
  CHECK(h.k[1].item<float>() == Approx(51.0));
  CHECK_THROWS(dist::beta_head(torch::zeros({3, 3}), 100.0));
}

TEST_CASE("the torch log-density and the quadrature cell probability match the double math", "[dist]") {
  const std::vector<std::array<double, 4>> cases{{1.0, 1.0, 0.0, 0.35}, {2.0, 5.0, 0.35, 0.65}, {30, 70, 0.2, 0.4},
                                                 {99, 1.0, 0.65, 1.0}, {50, 50, 0.0, 0.35}, {5.5, 20, 0.1, 0.3}};
  for (const auto& c : cases) {
    const auto a = torch::tensor({c[0]}, torch::kDouble), b = torch::tensor({c[1]}, torch::kDouble);
    const auto lp = dist::beta_log_prob(torch::tensor({0.3}, torch::kDouble), a, b).item<double>();
    CHECK(lp == Approx(dist::beta_log_pdf(0.3, c[0], c[1])).epsilon(1e-9));
    const double exact = dist::betainc(c[0], c[1], c[3]) - dist::betainc(c[0], c[1], c[2]);
    const double quad = std::exp(dist::beta_log_cell_prob(a.to(torch::kFloat), b.to(torch::kFloat),
                                                          torch::tensor({float(c[2])}), torch::tensor({float(c[3])}))
                                     .item<double>());
    INFO("a " << c[0] << " b " << c[1] << " [" << c[2] << ", " << c[3] << "]");
    CHECK(quad == Approx(exact).epsilon(2e-3).margin(1e-6));
  }
}

TEST_CASE("all three losses are finite, differentiable and lowest at the target", "[dist]") {
  for (auto kind : {dist::BetaLoss::kParam, dist::BetaLoss::kNll, dist::BetaLoss::kCell}) {
    auto z = torch::zeros({1, 2}, torch::requires_grad());
    const auto ta = torch::tensor({30.f}), tb = torch::tensor({10.f}), tm = torch::tensor({29.f / 38.f});
    const auto lo = torch::tensor({0.65f}), hi = torch::tensor({1.0f});
    auto opt = torch::optim::SGD({z}, 0.5);
    double first = 0, last = 0;
    for (int i = 0; i < 200; ++i) {
      const auto h = dist::beta_head(z, 100.0);
      auto l = dist::beta_loss(kind, h, ta, tb, tm, lo, hi, 100.0).mean();
      if (i == 0) first = l.item<double>();
      last = l.item<double>();
      opt.zero_grad();
      l.backward();
      REQUIRE(std::isfinite(z.grad().abs().sum().item<double>()));
      opt.step();
    }
    CHECK(last < first);
    const auto h = dist::beta_head(z, 100.0);
    CHECK(h.m.item<double>() > 0.6);  // the mode moved toward the target (0.76, in the cell [0.65, 1])
  }
  CHECK_THROWS_WITH(dist::parse_beta_loss("mse"), Catch::Contains("config key 'model.loss'"));
}
