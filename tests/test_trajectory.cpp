#include <catch2/catch.hpp>

#include <cmath>

#include "teleintent/sim/trajectory.h"

using namespace teleintent;
using namespace teleintent::sim;

TEST_CASE("the general quintic meets all six boundary conditions", "[trajectory]") {
  const V2 p0{0.1, -0.2}, d0{0.5, 0.3}, dd0{-1, 2}, p1{0.7, 0.4}, d1{-0.2, 0.1}, dd1{0.5, -0.5};
  const auto q = Quintic2::fit(p0, d0, dd0, p1, d1, dd1);
  auto close = [](V2 a, V2 b) { return std::abs(a.x - b.x) < 1e-12 && std::abs(a.y - b.y) < 1e-12; };
  CHECK(close(q.pos(0), p0));
  CHECK(close(q.vel(0), d0));
  CHECK(close(q.acc(0), dd0));
  CHECK(close(q.pos(1), p1));
  CHECK(close(q.vel(1), d1));
  CHECK(close(q.acc(1), dd1));
}

TEST_CASE("an unwarped rest-to-rest leg is minimum jerk (Flash & Hogan)", "[trajectory]") {
  const double T = 2.0, D = 0.5;
  Leg leg({{0, 0}, {}, {}}, {D, 0}, {}, T, 1.0);
  for (double tau : {0.0, 0.3, 1.0, 1.7}) {
    const double r = tau / T;
    CHECK(leg.at(tau).p.x == Approx(D * (10 * std::pow(r, 3) - 15 * std::pow(r, 4) + 6 * std::pow(r, 5))).margin(1e-12));
  }
  CHECK(leg.at(1.0).v.x == Approx(1.875 * D / T));
  CHECK(leg.at(T).p.x == D);
}

TEST_CASE("the human time warp puts the speed peak at 0.39 T with peak/mean 1.80", "[trajectory]") {
  const double T = 1.0;
  Leg leg({{0, 0}, {}, {}}, {0.4, 0.3}, {}, T, 0.8);
  double best = 0, best_t = 0;
  for (int i = 1; i < 10000; ++i) {
    const double tau = i * T / 10000;
    const double v = leg.at(tau).v.norm();
    if (v > best) best = v, best_t = tau;
  }
  CHECK(best_t / T == Approx(0.386).margin(0.002));
  CHECK(best / (0.5 / T) == Approx(1.799).margin(0.003));
}

TEST_CASE("re-planning from the planned position leaves the leg unchanged", "[trajectory]") {
  Leg a({{0, 0}, {}, {}}, {0.3, 0.5}, {0.1, 0.2}, 1.5, 0.8);
  Leg b = a;
  b.replan(0.4, a.at(0.4).p);
  b.replan(0.9, a.at(0.9).p);
  for (double tau : {0.95, 1.1, 1.4}) {
    CHECK(b.at(tau).p.x == Approx(a.at(tau).p.x).margin(1e-9));
    CHECK(b.at(tau).v.y == Approx(a.at(tau).v.y).margin(1e-9));
  }
  // Re-planning from a displaced position still arrives at the end.
  b.replan(1.0, a.at(1.0).p + V2{0.02, -0.01});
  CHECK(b.at(1.5).p.x == Approx(0.3));
  CHECK(b.at(1.4999).p.y == Approx(0.5 - 0.2 * 1e-4).margin(1e-7));  // arrives moving at 0.2 m/s
}

TEST_CASE("a leg starting in motion continues the current velocity", "[trajectory]") {
  Leg leg({{0, 0}, {0.3, 0.0}, {0.0, 0.0}}, {0.5, 0.5}, {}, 1.0, 0.8);
  CHECK(leg.warp() == 1.0);
  CHECK(leg.at(0.0).v.x == Approx(0.3));
  CHECK(leg.at(1e-4).v.x == Approx(0.3).margin(1e-3));
}

TEST_CASE("via points route around every blocking circle", "[trajectory]") {
  Rng rng(11);
  const std::vector<Circle> circles{{{0.0, 0.3}, 0.08}, {{0.05, 0.45}, 0.06}};
  for (int rep = 0; rep < 50; ++rep) {
    const auto plan = plan_via_points({0, 0}, {0, 0.6}, circles, 1.1, 10.0, rng);
    REQUIRE(!plan.points.empty());
    CHECK(plan.first_side != 0);
    std::vector<V2> poly{{0, 0}};
    poly.insert(poly.end(), plan.points.begin(), plan.points.end());
    poly.push_back({0, 0.6});
    for (size_t i = 0; i + 1 < poly.size(); ++i)
      for (const auto& c : circles) CHECK(segment_distance(poly[i], poly[i + 1], c.c) >= c.r);
  }
  // Nothing in the way: no via point.
  CHECK(plan_via_points({0, 0}, {0.5, 0}, circles, 1.1, 10.0, rng).points.empty());
}

TEST_CASE("the detour side follows a softmax over path length", "[trajectory]") {
  Rng rng(5);
  const std::vector<Circle> off_centre{{{0.03, 0.3}, 0.08}};  // passing left (-x) is shorter
  int left = 0;
  for (int i = 0; i < 2000; ++i) left += plan_via_points({0, 0}, {0, 0.6}, off_centre, 1.1, 10.0, rng).first_side > 0;
  CHECK(left > 1000);
  CHECK(left < 2000);
}
