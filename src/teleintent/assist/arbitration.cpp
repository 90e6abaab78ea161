#include "teleintent/assist/arbitration.h"

#include <algorithm>
#include <cmath>

#include "teleintent/core/error.h"

namespace teleintent::assist {

const std::vector<std::string>& arbitration_names() {
  static const std::vector<std::string> n{"ramp", "entropy", "concentration", "handover"};
  return n;
}

Arbitration parse_arbitration(const std::string& name) {
  if (name == "ramp") return Arbitration::kRamp;
  if (name == "entropy") return Arbitration::kEntropy;
  if (name == "concentration") return Arbitration::kConcentration;
  if (name == "handover") return Arbitration::kHandover;
  throw ConfigError("arbitration '" + name + "': expected one of ramp|entropy|concentration|handover");
}

const char* arbitration_name(Arbitration a) {
  switch (a) {
    case Arbitration::kRamp: return "ramp";
    case Arbitration::kEntropy: return "entropy";
    case Arbitration::kConcentration: return "concentration";
    case Arbitration::kHandover: return "handover";
  }
  return "?";
}

namespace {
double ramp01(double x) { return std::clamp(x, 0.0, 1.0); }
}  // namespace

double confidence_alpha(Arbitration a, const ArbitrationParams& p, const Intent& intent) {
  if (intent.p.empty() || a == Arbitration::kHandover) return 0.0;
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

double uncovered_speed(sim::V2 u_operator, sim::V2 u_robot) {
  const double n = u_robot.norm();
  if (n <= 0) return u_operator.norm();
  const sim::V2 dir = u_robot / n;
  const double along = std::max(0.0, u_operator.dot(dir));
  return (u_operator - dir * along).norm();
}

void Handover::reset() {
  candidate_ = owner_ = -1;
  held_s_ = share_ = vetoing_s_ = 0;
  refused_.clear();
}

bool Handover::refused(int64_t object) const {
  return std::find(refused_.begin(), refused_.end(), object) != refused_.end();
}

void Handover::release(bool refuse) {
  if (refuse) refused_.push_back(owner_);
  owner_ = candidate_ = -1;
  held_s_ = share_ = vetoing_s_ = 0;
}

double Handover::step(int64_t object, double p_top, sim::V2 u_operator, sim::V2 u_robot, double dt) {
  if (owner_ >= 0) {
    if (object != owner_) {
      release(false);  // the predictor changed its mind: back to the operator, dwell on the new one
    } else {
      vetoing_s_ = uncovered_speed(u_operator, u_robot) > p_.veto_speed ? vetoing_s_ + dt : 0.0;
      if (vetoing_s_ >= p_.veto_s) {
        release(true);  // the operator takes the reach back and refuses this object
        return 0.0;
      }
      share_ = p_.handover_ramp_s > 0 ? std::min(p_.handover_alpha, share_ + p_.handover_alpha * dt / p_.handover_ramp_s)
                                      : p_.handover_alpha;
      return share_;
    }
  }
  const bool sure = object >= 0 && p_top >= p_.handover_p && !refused(object);
  if (!sure) {
    candidate_ = -1, held_s_ = 0;
    return 0.0;
  }
  held_s_ = object == candidate_ ? held_s_ + dt : dt;
  candidate_ = object;
  if (held_s_ + 1e-12 >= p_.handover_dwell_s) owner_ = object, vetoing_s_ = 0, share_ = 0;
  return 0.0;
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
