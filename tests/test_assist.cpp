// Shared autonomy in closed loop (src/teleintent/assist, docs/assist.md):
// the arbitration functions against hand-computed values, the closed loop's
// outcomes, a confidently wrong predictor that the operator overrides, the
// determinism of the loop, and the `assist` command end to end.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <limits>
#include <sstream>

#include <nlohmann/json.hpp>

#include "teleintent/assist/arbitration.h"
#include "teleintent/assist/closed_loop.h"
#include "teleintent/assist/command_arbiter.h"
#include "teleintent/assist/policy.h"
#include "teleintent/assist/runtime_assist.h"
#include "teleintent/sim/pick_place.h"
#include "test_util.h"

using namespace teleintent;
using Catch::WithinAbs;

TEST_CASE("arbitration: the robot's share from the top probability, the entropy and the Beta concentration", "[assist]") {
  assist::ArbitrationParams p;  // alpha_max 0.7, ramp 0.4-0.9, entropy 0.2-0.8, concentration 5-60
  assist::Intent mid{{0.65, 0.2, 0.15}, 0};
  CHECK_THAT(assist::confidence_alpha(assist::Arbitration::kRamp, p, mid), WithinAbs(0.35, 1e-12));
  assist::Intent uniform{{1.0 / 3, 1.0 / 3, 1.0 / 3}, 0};
  CHECK(assist::confidence_alpha(assist::Arbitration::kRamp, p, uniform) == 0.0);
  CHECK_THAT(assist::confidence_alpha(assist::Arbitration::kEntropy, p, uniform), WithinAbs(0.0, 1e-12));
  assist::Intent sure{{1.0, 0.0, 0.0}, std::numeric_limits<double>::infinity()};
  CHECK_THAT(assist::confidence_alpha(assist::Arbitration::kEntropy, p, sure), WithinAbs(0.7, 1e-12));
  CHECK_THAT(assist::confidence_alpha(assist::Arbitration::kConcentration, p, sure), WithinAbs(0.7, 1e-12));
  // entropy of (0.65, 0.2, 0.15) / log 3 = 0.7868: (0.8 - 0.7868) / 0.6 of alpha_max
  CHECK(assist::confidence_alpha(assist::Arbitration::kEntropy, p, mid) == 0.0);  // H / log 3 = 0.807 > h_hi
  assist::Intent peaked{{0.9, 0.05, 0.05}, 0};  // H / log 3 = 0.359
  const double h = -(0.9 * std::log(0.9) + 0.1 * std::log(0.05)) / std::log(3.0);
  CHECK_THAT(assist::confidence_alpha(assist::Arbitration::kEntropy, p, peaked), WithinAbs(0.7 * (0.8 - h) / 0.6, 1e-12));
  // the safety layer: a step into an obstacle's disc loses its inward part, one that stays out is unchanged
  const std::vector<assist::KeepOut> discs{{{0.0, 0.0}, 0.1}};
  const auto slid = assist::keep_out({0.12, 0.0}, {-1.0, 0.5}, 0.05, discs);
  CHECK(slid.x == 0.0);
  CHECK(slid.y == 0.5);
  const auto free = assist::keep_out({0.5, 0.0}, {-1.0, 0.5}, 0.05, discs);
  CHECK(free.x == -1.0);
  // concentration: log-linear between c_lo and c_hi; sqrt(5 * 60) is half way
  assist::Intent beta{{0.65, 0.2, 0.15}, std::sqrt(5.0 * 60.0)};
  CHECK_THAT(assist::confidence_alpha(assist::Arbitration::kConcentration, p, beta), WithinAbs(0.35, 1e-12));
  CHECK(assist::confidence_alpha(assist::Arbitration::kConcentration, p, mid) == 0.0);  // no Beta
  CHECK(assist::confidence_alpha(assist::Arbitration::kRamp, p, assist::Intent{}) == 0.0);  // no prediction
  // the operator's veto: (1 + cos) / 2
  CHECK(assist::yield_factor({1, 0}, {2, 0}) == 1.0);
  CHECK(assist::yield_factor({1, 0}, {-1, 0}) == 0.0);
  CHECK_THAT(assist::yield_factor({1, 0}, {0, 3}), WithinAbs(0.5, 1e-12));
  CHECK(assist::yield_factor({0, 0}, {0, 3}) == 1.0);
  const auto b = assist::blend({1, 0}, {0, 1}, 0.25);
  CHECK(b.x == 0.75);
  CHECK(b.y == 0.25);
  CHECK(assist::parse_arbitration("entropy") == assist::Arbitration::kEntropy);
  CHECK_THROWS_WITH(assist::parse_arbitration("max"), Catch::Contains("expected one of ramp|entropy|concentration|handover"));
  CHECK(assist::parse_arbitration("handover") == assist::Arbitration::kHandover);
  CHECK(std::string(assist::arbitration_name(assist::Arbitration::kHandover)) == "handover");
  CHECK(assist::confidence_alpha(assist::Arbitration::kHandover, p, sure) == 0.0);  // its share has state: Handover
}

TEST_CASE("handover: the robot takes over after the dwell, ramps up, hands back on a veto and refuses that object", "[assist]") {
  // the part of the operator's command the robot's does not cover
  CHECK(assist::uncovered_speed({0.3, 0.0}, {1.0, 0.0}) == 0.0);          // along it
  CHECK_THAT(assist::uncovered_speed({0.3, 0.4}, {1.0, 0.0}), WithinAbs(0.4, 1e-12));  // across
  CHECK_THAT(assist::uncovered_speed({-0.3, 0.0}, {1.0, 0.0}), WithinAbs(0.3, 1e-12)); // against: all of it
  CHECK_THAT(assist::uncovered_speed({0.3, 0.4}, {0.0, 0.0}), WithinAbs(0.5, 1e-12));  // robot at rest
  assist::ArbitrationParams p;  // p 0.8, dwell 0.2 s, ramp 0.1 s, alpha 1, veto 0.3 m/s for 0.2 s
  p.handover_p = 0.8, p.handover_dwell_s = 0.2, p.handover_ramp_s = 0.1, p.handover_alpha = 1.0;
  p.veto_speed = 0.3, p.veto_s = 0.2;
  assist::Handover h(p);
  const double dt = 0.05;
  const sim::V2 robot{0.5, 0.0}, agree{0.4, 0.05}, against{-0.2, 0.3};
  // below handover_p: nothing
  CHECK(h.step(0, 0.79, agree, robot, dt) == 0.0);
  // four samples of 0.05 s at or above it: taken over on the fourth, share 0 there
  for (int i = 0; i < 3; ++i) CHECK(h.step(0, 0.85, agree, robot, dt) == 0.0);
  CHECK(h.owner() == -1);
  CHECK(h.step(0, 0.85, agree, robot, dt) == 0.0);
  CHECK(h.owner() == 0);
  // the ramp: 0.5, 1, 1 (alpha over 0.1 s)
  CHECK_THAT(h.step(0, 0.85, agree, robot, dt), WithinAbs(0.5, 1e-12));
  CHECK_THAT(h.step(0, 0.85, agree, robot, dt), WithinAbs(1.0, 1e-12));
  CHECK_THAT(h.step(0, 0.60, agree, robot, dt), WithinAbs(1.0, 1e-12));  // a dip in confidence does not hand back
  // the operator disagrees for 0.15 s: still the robot's; at 0.2 s: handed back and object 0 refused
  for (int i = 0; i < 3; ++i) CHECK(h.step(0, 0.9, against, robot, dt) == 1.0);
  CHECK(h.step(0, 0.9, against, robot, dt) == 0.0);
  CHECK(h.owner() == -1);
  CHECK(h.refused(0));
  for (int i = 0; i < 10; ++i) CHECK(h.step(0, 0.99, agree, robot, dt) == 0.0);  // refused for the rest of the reach
  CHECK(h.owner() == -1);
  // another object may still be taken over; a disagreement shorter than veto_s resets
  for (int i = 0; i < 4; ++i) h.step(1, 0.9, agree, robot, dt);
  CHECK(h.owner() == 1);
  h.step(1, 0.9, against, robot, dt);
  h.step(1, 0.9, agree, robot, dt);
  for (int i = 0; i < 3; ++i) h.step(1, 0.9, against, robot, dt);
  CHECK(h.owner() == 1);
  // the top object changes: handed back without refusal, the dwell starts on the new one
  CHECK(h.step(2, 0.9, agree, robot, dt) == 0.0);
  CHECK(h.owner() == -1);
  CHECK_FALSE(h.refused(1));
  // a flicker restarts the dwell
  h.reset();
  h.step(2, 0.9, agree, robot, dt), h.step(2, 0.9, agree, robot, dt), h.step(1, 0.9, agree, robot, dt);
  for (int i = 0; i < 3; ++i) h.step(1, 0.9, agree, robot, dt);
  CHECK(h.owner() == 1);
  CHECK_FALSE(h.refused(0));  // reset clears the refusals
}

namespace {

// A predictor that is confidently wrong: always the object after the operator's.
class WrongIntent : public assist::IntentSource {
 public:
  void begin(const data::Scene& scene) override { K_ = scene.objects.size(); }
  assist::Intent step(const sim::AssistStep& s) override {
    assist::Intent i;
    i.p.assign(K_, 0.005);
    i.p[(static_cast<size_t>(s.intended) + 1) % K_] = 1.0 - 0.005 * (K_ - 1);
    i.concentration = 1e4;
    return i;
  }

 private:
  size_t K_ = 0;
};

sim::PickPlaceConfig scenes() {
  sim::PickPlaceConfig cfg;
  cfg.scene.num_objects = 3;
  return cfg;
}

}  // namespace

// Seconds the policy alone takes from (0, 0) to an object 0.8 m away.
double policy_arrival_s(double duration_factor) {
  sim::PickPlaceConfig cfg;  // leg = (0.2 + 2.0 x 0.8) s = 1.8 s, inside the clamp [1.5, 4]
  data::Scene scene;
  data::Cylinder c;
  c.x = 0.0f, c.y = 0.8f, c.radius = 0.03f;
  scene.objects.push_back(c);
  assist::ObjectPolicy pol(cfg);
  pol.begin(scene, 1, 2, duration_factor);
  sim::V2 p{0.0, 0.0};
  const double dt = 0.001;
  for (double t = 0; t < 10; t += dt) {
    if ((p - sim::V2{0.0, 0.8}).norm() < 0.001) return t;
    p = p + pol.command(p, 0, t) * dt;
  }
  return 10;
}

TEST_CASE("the policy moves at the operator's own speed: its session speed factor times its legs", "[assist]") {
  const double t1 = policy_arrival_s(1.0), t15 = policy_arrival_s(1.5);
  INFO("arrival " << t1 << " s at factor 1, " << t15 << " s at 1.5");
  CHECK_THAT(t1, WithinAbs(1.8, 0.1));
  CHECK_THAT(t15 / t1, WithinAbs(1.5, 0.05));
}

TEST_CASE("take-over: the policy goes on at the gripper's speed and arrives when the operator's model would have", "[assist]") {
  sim::PickPlaceConfig cfg;  // leg = (0.2 + 2.0 x D) s, clamped to [1.5, 4]
  data::Scene scene;
  data::Cylinder c;
  c.x = 0.0f, c.y = 0.8f, c.radius = 0.03f;
  scene.objects.push_back(c);
  assist::ObjectPolicy pol(cfg);
  pol.begin(scene, 1, 2);
  // the reach began at t = 0, the gripper has travelled 0.5 m and is at y = 0.2 at t = 1.0, moving at
  // 0.3 m/s: D = 0.5 + 0.6 = 1.1 m, leg 2.4 s, so it arrives at t = 2.4 (T = 1.4 s >= 0.6 x 2.4 / 1.1)
  sim::V2 p{0.0, 0.2};
  pol.take_over(p, 0, 1.0, {0.0, 0.3}, 0.0, 0.5);
  CHECK_THAT(pol.command(p, 0, 1.0).y, WithinAbs(0.3, 1e-9));  // it goes on at the gripper's speed
  CHECK_THAT(pol.command(p, 0, 1.0).x, WithinAbs(0.0, 1e-12));
  const double dt = 0.0005;
  double t = 1.0;
  while (t < 5 && (p - sim::V2{0.0, 0.8}).norm() > 0.001) p = p + pol.command(p, 0, t) * dt, t += dt;
  CHECK_THAT(t, WithinAbs(2.4, 0.1));  // the homing floor of the second half may bring it in a little early
  // late (the model's reach of D = 0.9 m would have ended at 2.0 s): the rest at the model's mean
  // speed, 0.6 m at 0.45 m/s
  pol.begin(scene, 1, 2);
  p = {0.0, 0.2};
  pol.take_over(p, 0, 3.0, {0.0, 0.0}, 0.0, 0.3);
  t = 3.0;
  while (t < 8 && (p - sim::V2{0.0, 0.8}).norm() > 0.001) p = p + pol.command(p, 0, t) * dt, t += dt;
  CHECK_THAT(t - 3.0, WithinAbs(0.6 * 2.0 / 0.9, 0.1));
  // a speed that would overshoot is capped at 2.5 L / T (T = 0.6 x 2.0 / 0.9 s), so it never reverses
  pol.begin(scene, 1, 2);
  p = {0.0, 0.2};
  pol.take_over(p, 0, 1.0, {0.0, 5.0}, 0.0, 0.3);
  CHECK_THAT(pol.command(p, 0, 1.0).y, WithinAbs(2.5 * 0.6 / (0.6 * 2.0 / 0.9), 1e-6));
  t = 1.0;
  while (t < 5 && (p - sim::V2{0.0, 0.8}).norm() > 0.001) {
    const auto u = pol.command(p, 0, t);
    REQUIRE(u.y >= 0);
    p = p + u * dt, t += dt;
  }
  CHECK(t < 1.0 + 0.6 * 2.0 / 0.9 + 0.05);
}

TEST_CASE("the keep-out layer stays on for the rest of the reach once the robot has had a share", "[assist]") {
  sim::PickPlaceConfig cfg;
  data::Scene scene;
  for (double x : {-0.2, 0.0, 0.2}) {
    data::Cylinder c;
    c.x = float(x), c.y = 0.5f, c.radius = 0.03f;
    scene.objects.push_back(c);
  }
  data::Cylinder ob;
  ob.x = 0.1f, ob.y = 0.3f, ob.radius = 0.03f;
  scene.obstacles.push_back(ob);
  assist::ArbitrationParams ap;
  ap.yield_to_operator = false;  // the ramp's share alone: 0.7 at p 0.95
  assist::Intent sure;
  sure.p = {0.95, 0.03, 0.02};
  const double dt = 1.0 / 60, r = 0.03 + cfg.scene.gripper_radius;
  // beside the obstacle, the operator commanding straight at its centre: one step would enter it
  const sim::V2 at{0.1 - r - 0.002, 0.3}, into{1.0, 0.0};
  for (const auto arb : {assist::Arbitration::kRamp, assist::Arbitration::kEntropy}) {
    assist::CommandArbiter engaged(cfg, arb, ap), fresh(cfg, arb, ap);
    engaged.begin(scene, 1, 2), fresh.begin(scene, 1, 2);
    CHECK(engaged.step(sure, true, {0.0, 0.1}, {0.0, 0.3}, 0.0, dt).alpha > 0.5);
    // then no prediction (share 0), the operator alone heading into the obstacle
    const auto a = engaged.step(assist::Intent{}, true, at, into, dt, dt);
    CHECK(a.alpha == 0);
    CHECK((at + a.u * dt - sim::V2{0.1, 0.3}).norm() >= r - 1e-9);  // filtered: it does not enter
    CHECK(a.u.x < into.x);
    // a robot that never had a share filters nothing: the operator alone is the operator's
    const auto b = fresh.step(assist::Intent{}, true, at, into, 0.0, dt);
    CHECK(b.u.x == into.x);
    CHECK(b.u.y == into.y);
    // after the reach, nothing is filtered
    CHECK(engaged.step(assist::Intent{}, false, at, into, 2 * dt, dt).u.x == into.x);
  }
}

TEST_CASE("run-time assistance: the operator's command through the mapping, the reach, the operator's veto", "[assist]") {
  sim::PickPlaceConfig cfg;  // gain 2
  assist::ArbitrationParams ap;
  assist::RuntimeAssist ra(cfg, assist::Arbitration::kRamp, ap, assist::PredictorOutput::kBlended);
  data::Scene scene;
  for (double x : {-0.2, 0.0, 0.2}) {
    data::Cylinder c;
    c.x = float(x), c.y = 0.5f, c.radius = 0.03f;
    scene.objects.push_back(c);
  }
  ra.reset(scene);
  runtime::TargetPrediction p;
  p.K = 3;
  p.blended_p = {0.95, 0.03, 0.02};
  p.alpha = 5, p.beta = 5;
  runtime::HandSample s;
  s.time = 0.0;
  s.velocity = {0.1f, 0.0f, -0.05f};  // sensor frame: world (gain v_x, -gain v_z)
  s.effector = {0.0, 0.1, 0.05};
  // nothing accepted yet: the operator's command alone
  auto c = ra.step(p, s);
  CHECK(c.object == -1);
  CHECK(c.alpha == 0);
  CHECK_THAT(c.u_operator.x, WithinAbs(0.2, 1e-7));
  CHECK_THAT(c.u_operator.y, WithinAbs(0.1, 1e-7));
  CHECK(c.u.x == c.u_operator.x);
  CHECK(c.u.y == c.u_operator.y);
  // a confident prediction: the policy heads for object 0, the share is the ramp's times the veto factor
  p.steps = 1;
  s.time = 0.2;
  CHECK(ra.step(p, s).object == 0);  // plans the route (minimum jerk: at rest at its start)
  s.time = 0.5;
  c = ra.step(p, s);
  CHECK(c.object == 0);
  REQUIRE(c.u_robot.norm() > 0);
  const double share = ap.alpha_max * assist::yield_factor(c.u_operator, c.u_robot);  // ramp: (0.95 - 0.4) / 0.5 > 1
  CHECK_THAT(c.alpha, WithinAbs(share, 1e-12));
  CHECK_THAT(c.u.x, WithinAbs((1 - share) * c.u_operator.x + share * c.u_robot.x, 1e-12));
  CHECK_THAT(c.u.y, WithinAbs((1 - share) * c.u_operator.y + share * c.u_robot.y, 1e-12));
  CHECK(c.u_robot.x < 0);  // toward object 0 at x = -0.2
  // the teleoperation stack's own command replaces the mapping
  const sim::V2 own{0.0, 0.3};
  c = ra.step(p, s, &own);
  CHECK(c.u_operator.x == 0.0);
  CHECK(c.u_operator.y == 0.3);
  // no effector position: no assistance
  auto lost = s;
  lost.effector = {NAN, NAN, NAN};
  c = ra.step(p, lost);
  CHECK(c.alpha == 0);
  CHECK(c.object == -1);
  // a missing sample: no operator command, no effector, no motion
  c = ra.missing(p, 0.55);
  CHECK(c.u.x == 0);
  CHECK(c.u.y == 0);
  // the grasp ends the reach until the next scene
  auto grab = s;
  grab.time = 0.6, grab.grab = 0.6f;
  c = ra.step(p, grab);
  CHECK_FALSE(ra.reaching());
  CHECK(c.alpha == 0);
  s.time = 0.65;
  CHECK(ra.step(p, s).alpha == 0);
  ra.reset(scene);
  CHECK(ra.reaching());
  CHECK(ra.step(p, s).object == 0);
  // the baseline output has no concentration: concentration arbitration gives it no share
  assist::RuntimeAssist rb(cfg, assist::Arbitration::kConcentration, ap, assist::PredictorOutput::kBaseline);
  rb.reset(scene);
  p.baseline_p = {1.0, 0.0, 0.0};
  CHECK(rb.step(p, s).alpha == 0);
  CHECK(assist::intent_of(p, assist::PredictorOutput::kLstm).concentration == 10);
  // handover at run time: no share before the dwell (0.2 s at or above 0.8), then the ramp, the robot's command alone
  assist::RuntimeAssist rh(cfg, assist::Arbitration::kHandover, ap, assist::PredictorOutput::kBlended);
  rh.reset(scene);
  for (int i = 0; i <= 4; ++i) {  // 0.05 s apart: taken over at the fifth sample (0.2 s of dwell after the first)
    s.time = 1.0 + 0.05 * i;
    CHECK(rh.step(p, s).alpha == 0.0);
  }
  s.time = 1.25;
  c = rh.step(p, s);
  CHECK_THAT(c.alpha, WithinAbs(0.5, 1e-9));  // half of the 0.1 s ramp
  s.time = 1.30;
  c = rh.step(p, s);
  CHECK_THAT(c.alpha, WithinAbs(1.0, 1e-9));
  CHECK(c.u.x == c.u_robot.x);
  CHECK(c.u_robot.x < 0);  // toward object 0
  CHECK_THROWS_WITH(assist::parse_predictor_output("oracle"), Catch::Contains("baseline|lstm|blended"));
}

TEST_CASE("the closed loop: the oracle's assistance reaches the operator's object without costing time, deterministically", "[assist]") {
  auto cfg = scenes();
  auto none = assist::make_no_intent();
  auto oracle = assist::make_oracle();
  const assist::ArbitrationParams p;
  for (const char* style : {"default", "cautious"}) {
    cfg.op.style = style;
    double t_none = 0, t_oracle = 0;
    int collisions = 0;
    const int n = 12;
    for (int i = 0; i < n; ++i) {
      const auto a = assist::run_assisted_episode(cfg, 11, i, *none, assist::Arbitration::kRamp, p);
      const auto b = assist::run_assisted_episode(cfg, 11, i, *oracle, assist::Arbitration::kRamp, p);
      INFO(style << " episode " << i << ": none " << a.time_s << " s, oracle " << b.time_s << " s");
      CHECK(a.success);
      CHECK(b.success);
      CHECK_FALSE(b.wrong_object);
      CHECK(a.mean_alpha == 0.0);
      CHECK(b.mean_alpha > 0.2);
      CHECK(a.onset_s == -1.0);  // never assisted
      CHECK(b.onset_s >= 0.0);   // the oracle's share reaches 0.5 in the reach, on the operator's object
      CHECK(b.onset_right);
      CHECK(a.time_s > 0.5);
      CHECK(a.effort > 0.0);
      CHECK(a.path_m > 0.2);
      t_none += a.time_s, t_oracle += b.time_s, collisions += b.collided;
    }
    INFO(style << ": mean time none " << t_none / n << " s, oracle " << t_oracle / n << " s, collisions " << collisions);
    CHECK(collisions <= 1);
    // An operator whose reach is timed by its own plan is hardly sped up by a
    // robot no faster than itself (docs/assist.md, "Measured"); a perfect
    // predictor must at least not cost time.
    CHECK(t_oracle < 1.01 * t_none);
  }
  // same seed, same outcome and trace
  cfg.op.style = "default";
  const auto x = assist::run_assisted_episode(cfg, 11, 3, *oracle, assist::Arbitration::kEntropy, p, true);
  const auto y = assist::run_assisted_episode(cfg, 11, 3, *oracle, assist::Arbitration::kEntropy, p, true);
  CHECK(x.time_s == y.time_s);
  CHECK(x.path_m == y.path_m);
  REQUIRE(x.trace.size() == y.trace.size());
  REQUIRE_FALSE(x.trace.empty());
  for (size_t k = 0; k < x.trace.size(); ++k) CHECK((x.trace[k].effector.x == y.trace[k].effector.x && x.trace[k].alpha == y.trace[k].alpha));
}

namespace {
// Drives the gripper into the scene's first obstacle, in the reach or after it; else the operator's command.
class Ram : public sim::Assistance {
 public:
  explicit Ram(bool in_reach) : in_reach_(in_reach) {}
  void begin(const data::Scene& scene, double) override { ob_ = {scene.obstacles.at(0).x, scene.obstacles.at(0).y}; }
  sim::V2 execute(const sim::AssistStep& s) override {
    if (s.reaching != in_reach_ || (!in_reach_ && s.t < after_t_)) {
      if (s.reaching) after_t_ = s.t + 0.5;  // after the reach: once the carry is under way
      return s.operator_velocity;
    }
    const sim::V2 d = ob_ - s.effector;
    return d * (0.5 / std::max(d.norm(), 1e-6));
  }

 private:
  bool in_reach_;
  sim::V2 ob_;
  double after_t_ = 0;
};
}  // namespace

TEST_CASE("collisions in the reach are told from those after it", "[assist]") {
  const auto cfg = scenes();
  Ram reach(true), after(false);
  const auto a = sim::simulate_assisted_episode(cfg, 11, 0, reach).truth;
  CHECK(a.collided);
  CHECK(a.collided_in_reach);
  const auto b = sim::simulate_assisted_episode(cfg, 11, 0, after).truth;
  CHECK(b.collided);
  CHECK_FALSE(b.collided_in_reach);
}

TEST_CASE("progress tracking: an operator carried ahead goes on from there, noise alone does not move its clock", "[assist]") {
  auto cfg = scenes();
  cfg.op.style = "delayed";  // the robot starts before the operator: it carries the gripper ahead
  auto none = assist::make_no_intent();
  auto oracle = assist::make_oracle();
  const assist::ArbitrationParams p;
  const int n = 24;
  double none_off = 0, none_on = 0, oracle_off = 0, oracle_on = 0;
  for (int i = 0; i < n; ++i) {
    cfg.op.progress_tracking = false;
    none_off += assist::run_assisted_episode(cfg, 11, i, *none, assist::Arbitration::kRamp, p).time_s;
    oracle_off += assist::run_assisted_episode(cfg, 11, i, *oracle, assist::Arbitration::kRamp, p).time_s;
    cfg.op.progress_tracking = true;
    none_on += assist::run_assisted_episode(cfg, 11, i, *none, assist::Arbitration::kRamp, p).time_s;
    const auto b = assist::run_assisted_episode(cfg, 11, i, *oracle, assist::Arbitration::kRamp, p);
    CHECK(b.success);
    oracle_on += b.time_s;
  }
  INFO("mean time: none " << none_off / n << " -> " << none_on / n << " s, oracle " << oracle_off / n << " -> "
                          << oracle_on / n << " s");
  // Unassisted, the clock moves only by sensor noise against the efference
  // copy: within 1 % of keeping the end time.
  CHECK(std::abs(none_on - none_off) < 0.01 * none_off);
  // Assisted, the saving grows (configs/assist/zoo.yaml, its 87 scenes of this style: +1.4 % -> +5.2 %, docs/assist.md).
  CHECK(none_on - oracle_on > (none_off - oracle_off) + 0.02 * n);
}

TEST_CASE("a confidently wrong prediction: the operator's correction wins, at a cost in seconds", "[assist]") {
  const auto cfg = scenes();
  auto none = assist::make_no_intent();
  WrongIntent wrong;
  const assist::ArbitrationParams p;
  double cost = 0;
  const int n = 8;
  for (int i = 0; i < n; ++i) {
    const auto a = assist::run_assisted_episode(cfg, 11, i, *none, assist::Arbitration::kConcentration, p);
    const auto b = assist::run_assisted_episode(cfg, 11, i, wrong, assist::Arbitration::kConcentration, p);
    INFO("episode " << i << ": none " << a.time_s << " s, wrong " << b.time_s << " s, alpha " << b.mean_alpha);
    CHECK(b.success);  // the operator's object, grasped and placed
    CHECK_FALSE(b.wrong_object);
    CHECK_FALSE(b.collided);
    CHECK(b.mean_alpha > 0.0);  // it did pull
    cost += b.time_s - a.time_s;
  }
  WARN("a confidently wrong predictor costs " << cost / n << " s per episode on average (" << n << " scenes)");
  // handover: the robot takes the reach over toward the wrong object; the operator's veto takes it back
  double cost_h = 0;
  for (int i = 0; i < n; ++i) {
    const auto a = assist::run_assisted_episode(cfg, 11, i, *none, assist::Arbitration::kHandover, p);
    const auto b = assist::run_assisted_episode(cfg, 11, i, wrong, assist::Arbitration::kHandover, p);
    INFO("handover, episode " << i << ": none " << a.time_s << " s, wrong " << b.time_s << " s, alpha " << b.mean_alpha);
    CHECK(b.success);
    CHECK_FALSE(b.wrong_object);
    CHECK_FALSE(b.collided);
    CHECK(b.mean_alpha > 0.0);  // it did take over
    CHECK(b.onset_s >= 0.0);    // ... toward the wrong object
    CHECK_FALSE(b.onset_right);
    cost_h += b.time_s - a.time_s;
  }
  WARN("with handover it costs " << cost_h / n << " s per episode on average (" << n << " scenes)");
}

TEST_CASE("assist runs every predictor x arbitration through the CLI and writes its results", "[assist]") {
  using testutil::run_cli;
  testutil::TempDir t;
  const std::string file = t / "pp.h5";
  REQUIRE(run_cli("simulate -q --set sim.episodes=30 --set sim.splits.test_per_group=1 --set run_folder=false --seed 11 --out " +
                  file).status == 0);
  testutil::train_tiny_target(file, t / "runs");
  const std::string runs = " --set runs_dir=" + (t / "runs");
  auto r = run_cli("assist --config configs/assist/pick_place.yaml" + runs + " --set assist.episodes=3");
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("closed loop") && Catch::Contains("blended   concentration"));
  const std::string dir = testutil::only_run(t / "runs", "assist-");
  for (const char* f : {"REPORT.md", "assist_results.json", "assist_episodes.csv", "table_assist.md", "table_assist.csv",
                        "fig_time_saved.png",
                        "fig_trajectories.png", "fig_alpha.png"})
    CHECK(std::filesystem::exists(std::filesystem::path(dir) / f));
  const auto js = nlohmann::json::parse(testutil::read_file(dir + "/assist_results.json"));
  const auto& rows = js.at("rows");
  REQUIRE(rows.size() == 17);  // none + 4 predictors x 4 arbitrations
  CHECK(rows[0].at("predictor") == "none");
  CHECK(rows[0].at("time_saved_vs_none_s").at("estimate") == 0.0);
  for (const auto& row : rows) {
    CHECK(row.at("episodes") == 3);
    for (const char* k : {"success_rate", "mean_time_s", "path_length_m", "collisions", "wrong_object", "user_effort",
                          "onset_episodes", "onset_s", "onset_right"})
      CHECK(row.contains(k));
  }
  // the trajectory and alpha figures show every predictor once, with the config's figure_arbitration (handover)
  for (const char* gp : {"/fig_trajectories.gp", "/fig_alpha.gp"}) {
    const std::string script = testutil::read_file(dir + gp);
    INFO(gp);
    for (const char* title : {"'none'", "'baseline (handover)'", "'lstm (handover)'", "'blended (handover)'", "'oracle (handover)'"})
      CHECK_THAT(script, Catch::Contains(title));
    CHECK(script.find("(ramp)") == std::string::npos);
  }
  // every episode of every row, in row order: the rows' means and counts come from these lines
  {
    std::istringstream csv(testutil::read_file(dir + "/assist_episodes.csv"));
    std::string line;
    std::getline(csv, line);
    CHECK(line == "predictor,arbitration,scene,style,success,time_s,path_m,effort_m,collided,collided_in_reach,wrong_object,"
                  "mean_alpha,onset_s,onset_right");
    std::vector<std::vector<std::string>> cells;
    while (std::getline(csv, line)) {
      cells.emplace_back();
      std::istringstream ls(line + ",");
      for (std::string c; std::getline(ls, c, ',');) cells.back().push_back(c);
    }
    REQUIRE(cells.size() == 17 * 3);
    for (size_t i = 0; i < rows.size(); ++i) {
      double time = 0;
      int64_t collided = 0, in_reach = 0;
      for (size_t e = 0; e < 3; ++e) {
        const auto& c = cells[i * 3 + e];
        REQUIRE(c.size() == 14);
        CHECK(c[0] == rows[i].at("predictor").get<std::string>());
        CHECK(c[1] == rows[i].at("arbitration").get<std::string>());
        CHECK(c[2] == std::to_string(e));
        time += std::stod(c[5]) / 3;
        collided += std::stoi(c[8]);
        in_reach += std::stoi(c[9]);
        CHECK(std::stoi(c[9]) <= std::stoi(c[8]));  // a collision in the reach is a collision
        CHECK(c[12].empty() == (c[13].empty()));  // an onset and whether it was right, or neither
      }
      CHECK(time == Approx(rows[i].at("mean_time_s").get<double>()).margin(1e-3));
      CHECK(collided == rows[i].at("collisions").get<int64_t>());
      CHECK(in_reach == rows[i].at("collisions_in_reach").get<int64_t>());
    }
    CHECK(cells[0][12].empty());  // none: no onset
  }
  CHECK(rows[0].at("onset_episodes") == 0);  // none: never assisted, so no onset
  CHECK(rows[0].at("onset_s").is_null());
  for (const auto& row : rows)
    if (row.at("predictor") == "oracle") {
      CHECK(row.at("onset_episodes") == 3);
      CHECK(row.at("onset_right") == 1.0);
    }
  // the loop does not depend on the thread count: the same rows with --threads 2 (libtorch backend, whose kernels use them)
  const std::string lt = " --set assist.backend=libtorch --set assist.plots=false --set assist.arbitrations=[ramp,handover]"
                         " --set assist.predictors=[none,blended] --set assist.episodes=3";
  REQUIRE(run_cli("assist --config configs/assist/pick_place.yaml" + runs + lt + " --set name=t1 --threads 1").status == 0);
  REQUIRE(run_cli("assist --config configs/assist/pick_place.yaml" + runs + lt + " --set name=t2 --threads 2").status == 0);
  const auto rows1 = nlohmann::json::parse(testutil::read_file(testutil::only_run(t / "runs", "t1-") + "/assist_results.json")).at("rows");
  const auto rows2 = nlohmann::json::parse(testutil::read_file(testutil::only_run(t / "runs", "t2-") + "/assist_results.json")).at("rows");
  CHECK(rows1 == rows2);
  // a mixed operator: every row again per style, paired on that style's scenes
  REQUIRE(run_cli("assist --config configs/assist/zoo.yaml" + runs + " --set name=zoo --set assist.episodes=14"
                  " --set assist.predictors=[none,oracle] --set assist.plots=false").status == 0);
  const std::string zoo = testutil::only_run(t / "runs", "zoo-");
  CHECK(std::filesystem::exists(zoo + "/table_assist_styles.md"));
  const auto per_style = nlohmann::json::parse(testutil::read_file(zoo + "/assist_results.json")).at("per_style");
  int64_t scenes = 0;
  for (const auto& [style, style_rows] : per_style.items()) {
    REQUIRE(style_rows.size() == 5);  // none + oracle x 4
    CHECK(style_rows[0].at("time_saved_vs_none_s").at("estimate") == 0.0);
    scenes += style_rows[0].at("episodes").get<int64_t>();
  }
  CHECK(per_style.size() >= 3);
  CHECK(scenes == 14);
  // the figures' arbitration not run (the shipped handover, with arbitrations [entropy]): the first listed
  REQUIRE(run_cli("assist --config configs/assist/pick_place.yaml" + runs + " --set name=fig --set assist.episodes=2"
                  " --set assist.predictors=[none,oracle] --set assist.arbitrations=[entropy]").status == 0);
  CHECK_THAT(testutil::read_file(testutil::only_run(t / "runs", "fig-") + "/fig_alpha.gp"), Catch::Contains("'oracle (entropy)'"));
  // bad input: a predictor list without the reference, an unknown arbitration; nothing is written
  r = run_cli("assist --config configs/assist/pick_place.yaml" + runs + " --set name=bad --set assist.predictors=[oracle]");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("assist.predictors"));
  r = run_cli("assist --config configs/assist/pick_place.yaml" + runs + " --set name=bad --set assist.arbitrations=[max]");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("assist.arbitrations"));
  r = run_cli("assist --config configs/assist/pick_place.yaml" + runs + " --set name=bad --set assist.figure_arbitration=handovr");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("assist.figure_arbitration") && Catch::Contains("an arbitration: ramp, entropy, concentration or handover"));
  r = run_cli("assist --config configs/assist/pick_place.yaml" + runs + " --set name=bad --set sim.scene.num_objects=4");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("sim.scene.num_objects"));
  r = run_cli("assist --config configs/assist/pick_place.yaml" + runs + " --set name=bad --set assist.blended_run=latest:nosuch");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("config key 'assist.blended_run': 'latest:nosuch': no run folder") &&
                        Catch::Contains("/nosuch-* with best.pt"));
  // the dataset's size and splits are simulate's, not the loop's (its scene count is assist.episodes)
  for (const char* key : {"sim.episodes=50", "sim.splits.test_per_group=1"}) {
    r = run_cli("assist --config configs/assist/pick_place.yaml" + runs + " --set name=bad --set " + key);
    CHECK(r.status == 2);
    CHECK_THAT(r.err, Catch::Contains("unknown config key"));
  }
  for (const auto& e : std::filesystem::directory_iterator(t / "runs"))
    CHECK(e.path().filename().string().rfind("bad", 0) != 0);
}
