#include "teleintent/assist/arbitration.h"

#include <algorithm>
#include <cmath>

#include "teleintent/core/error.h"

namespace teleintent::assist {

const std::vector<std::string>& arbitration_names() {
  static const std::vector<std::string> n{"ramp", "entropy", "concentration"};
  return n;
}

Arbitration parse_arbitration(const std::string& name) {
  if (name == "ramp") return Arbitration::kRamp;
  if (name == "entropy") return Arbitration::kEntropy;
  if (name == "concentration") return Arbitration::kConcentration;
  throw ConfigError("arbitration '" + name + "': expected one of ramp|entropy|concentration");
}

const char* arbitration_name(Arbitration a) {
  return a == Arbitration::kRamp ? "ramp" : a == Arbitration::kEntropy ? "entropy" : "concentration";
}

namespace {
double ramp01(double x) { return std::clamp(x, 0.0, 1.0); }
}  // namespace

double confidence_alpha(Arbitration a, const ArbitrationParams& p, const Intent& intent) {
  if (intent.p.empty()) return 0.0;
  if (a == Arbitration::kRamp) {
    const double top = *std::max_element(intent.p.begin(), intent.p.end());
    return p.alpha_max * ramp01((top - p.p_lo) / (p.p_hi - p.p_lo));
  }
  if (a == Arbitration::kEntropy) {
    double h = 0;
    for (double q : intent.p)
      if (q > 0) h -= q * std::log(q);
    const double hn = intent.p.size() > 1 ? h / std::log(double(intent.p.size())) : 0.0;
    return p.alpha_max * ramp01((p.h_hi - hn) / (p.h_hi - p.h_lo));
  }
  if (!(intent.concentration > 0)) return 0.0;
  if (std::isinf(intent.concentration)) return p.alpha_max;
  return p.alpha_max * ramp01(std::log(intent.concentration / p.c_lo) / std::log(p.c_hi / p.c_lo));
}

double yield_factor(sim::V2 u_operator, sim::V2 u_robot) {
  const double n = u_operator.norm() * u_robot.norm();
  if (n <= 0) return 1.0;
  return 0.5 * (1.0 + std::clamp(u_operator.dot(u_robot) / n, -1.0, 1.0));
}

sim::V2 blend(sim::V2 u_operator, sim::V2 u_robot, double alpha) { return u_operator * (1 - alpha) + u_robot * alpha; }

sim::V2 keep_out(sim::V2 p, sim::V2 u, double dt, const std::vector<KeepOut>& discs) {
  for (const auto& d : discs) {
    const sim::V2 next = p + u * dt;
    const sim::V2 off = next - d.c;
    if (off.norm() >= d.r) continue;
    const sim::V2 out = p - d.c;
    const double n = out.norm();
    if (n <= 1e-9) continue;  // at the centre already: nothing sensible to remove
    const sim::V2 radial = out / n;
    const double inward = u.dot(radial);
    if (inward < 0) u = u - radial * inward;  // drop the component toward the centre
  }
  return u;
}

}  // namespace teleintent::assist
