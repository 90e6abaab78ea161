#include "teleintent/sim/trajectory.h"

#include <algorithm>
#include <limits>

namespace teleintent::sim {

Quintic2 Quintic2::fit(V2 p0, V2 d0, V2 dd0, V2 p1, V2 d1, V2 dd1) {
  Quintic2 q;
  const V2 D = p1 - p0;
  q.c[0] = p0;
  q.c[1] = d0;
  q.c[2] = dd0 * 0.5;
  q.c[3] = D * 10.0 - d0 * 6.0 - d1 * 4.0 - dd0 * 1.5 + dd1 * 0.5;
  q.c[4] = D * -15.0 + d0 * 8.0 + d1 * 7.0 + dd0 * 1.5 - dd1 * 1.0;
  q.c[5] = D * 6.0 - d0 * 3.0 - d1 * 3.0 - dd0 * 0.5 + dd1 * 0.5;
  return q;
}

V2 Quintic2::pos(double u) const {
  return c[0] + (c[1] + (c[2] + (c[3] + (c[4] + c[5] * u) * u) * u) * u) * u;
}
V2 Quintic2::vel(double u) const {
  return c[1] + (c[2] * 2.0 + (c[3] * 3.0 + (c[4] * 4.0 + c[5] * (5.0 * u)) * u) * u) * u;
}
V2 Quintic2::acc(double u) const {
  return c[2] * 2.0 + (c[3] * 6.0 + (c[4] * 12.0 + c[5] * (20.0 * u)) * u) * u;
}

Leg::Leg(const MotionState& from, V2 p1, V2 v1, double T, double w) : T_(std::max(T, 1e-3)), w_(w), p1_(p1), v1_(v1) {
  const bool at_rest = from.v.norm() < 1e-9 && from.a.norm() < 1e-9;
  if (!at_rest) w_ = 1.0;
  // Phase derivatives at the ends: dP/ds = v / (ds/dt); at s = 1, ds/dt = w / T.
  d1_ = v1_ * (T_ / w_);
  const V2 d0 = at_rest ? V2{} : from.v * T_;  // w = 1: ds/dt = 1/T
  const V2 dd0 = at_rest ? V2{} : from.a * (T_ * T_);
  q_ = Quintic2::fit(from.p, d0, dd0, p1_, d1_, V2{});
}

double Leg::phase(double tau) const {
  const double r = std::clamp(tau / T_, 0.0, 1.0);
  return w_ == 1.0 ? r : std::pow(r, w_);
}

MotionState Leg::at(double tau, double rate) const {
  if (tau >= T_) return {p1_, v1_ * rate, V2{}};
  const double r = std::max(tau, 0.0) / T_;
  const double s = phase(tau);
  const double L = 1.0 - s_a_;
  const double u = L > 0 ? (s - s_a_) / L : 1.0;
  const V2 P = q_.pos(u);
  const V2 dP = q_.vel(u) / L;          // dP/ds
  const V2 ddP = q_.acc(u) / (L * L);   // d2P/ds2
  if (r <= 0.0) return {P, w_ == 1.0 ? dP * (rate / T_) : V2{}, w_ == 1.0 ? ddP * (rate * rate / (T_ * T_)) : V2{}};
  const double sd = w_ / T_ * std::pow(r, w_ - 1.0) * rate;                       // ds/dt
  const double sdd = w_ * (w_ - 1.0) / (T_ * T_) * std::pow(r, w_ - 2.0) * rate * rate;  // d2s/dt2
  return {P, dP * sd, ddP * (sd * sd) + dP * sdd};
}

void Leg::replan(double tau, V2 p) {
  if (tau <= 0.0 || tau >= T_) return;
  const double s = phase(tau);
  const double L = 1.0 - s_a_;
  const double u = (s - s_a_) / L;
  const V2 dP = q_.vel(u) / L;
  const V2 ddP = q_.acc(u) / (L * L);
  const double Ln = 1.0 - s;
  if (Ln < 1e-6) return;
  q_ = Quintic2::fit(p, dP * Ln, ddP * (Ln * Ln), p1_, d1_ * Ln, V2{});
  s_a_ = s;
}

double segment_distance(V2 a, V2 b, V2 p) {
  const V2 d = b - a;
  const double l2 = d.dot(d);
  const double t = l2 > 0 ? std::clamp((p - a).dot(d) / l2, 0.0, 1.0) : 0.0;
  return (a + d * t - p).norm();
}

ViaPlan plan_via_points(V2 a, V2 b, const std::vector<Circle>& circles, double offset_factor, double beta,
                        Rng& rng, int max_vias) {
  // Iterative insertion: while some segment of the polyline cuts a circle,
  // insert a via point beside the deepest-cut circle, on a side drawn by the
  // softmax over path length among the sides whose via point lies outside
  // every circle (pushed outward until it does).
  ViaPlan out;
  std::vector<V2> pts{a, b};
  auto inside_any = [&](V2 p, int except) {
    for (size_t j = 0; j < circles.size(); ++j)
      if (static_cast<int>(j) != except && (p - circles[j].c).norm() < circles[j].r) return true;
    return false;
  };
  for (int it = 0; it < max_vias; ++it) {
    bool inserted = false;
    for (size_t i = 0; i + 1 < pts.size() && !inserted; ++i) {
      const V2 p = pts[i], q = pts[i + 1];
      int worst = -1;
      double depth = 1e-9;
      for (size_t j = 0; j < circles.size(); ++j) {
        const auto& c = circles[j];
        if ((p - c.c).norm() < c.r || (q - c.c).norm() < c.r) continue;  // an endpoint inside: unavoidable
        const double dj = c.r - segment_distance(p, q, c.c);
        if (dj > depth) depth = dj, worst = static_cast<int>(j);
      }
      if (worst < 0) continue;
      const Circle& c = circles[worst];
      const V2 d = q - p;
      const V2 n = V2{-d.y, d.x} / std::max(d.norm(), 1e-12);  // left of the travel direction
      V2 cand[2];
      double len[2];
      bool ok[2];
      for (int s = 0; s < 2; ++s) {
        const double side = s == 0 ? 1.0 : -1.0;
        // Push the via point out until it is outside every circle and both
        // chords to it clear this circle.
        auto bad = [&](V2 v) {
          return inside_any(v, worst) || segment_distance(p, v, c.c) < c.r || segment_distance(v, q, c.c) < c.r;
        };
        double k = offset_factor;
        cand[s] = c.c + n * (side * c.r * k);
        while (bad(cand[s]) && k < 6.0) {
          k += 0.1;
          cand[s] = c.c + n * (side * c.r * k);
        }
        ok[s] = !bad(cand[s]);
        len[s] = (cand[s] - p).norm() + (q - cand[s]).norm();
      }
      int pick;
      if (ok[0] && ok[1]) pick = rng.uniform() < 1.0 / (1.0 + std::exp(-beta * (len[1] - len[0]))) ? 0 : 1;
      else pick = ok[0] ? 0 : ok[1] ? 1 : (len[0] <= len[1] ? 0 : 1);
      pts.insert(pts.begin() + i + 1, cand[pick]);
      if (out.first_side == 0) out.first_side = pick == 0 ? +1 : -1;
      inserted = true;
    }
    if (!inserted) break;
  }
  out.points.assign(pts.begin() + 1, pts.end() - 1);
  return out;
}

}  // namespace teleintent::sim
