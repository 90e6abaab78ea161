#include "teleintent/sim/pick_place.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>

#include "teleintent/core/rng.h"
#include "teleintent/sim/operator_style.h"
#include "teleintent/sim/trajectory.h"

namespace teleintent::sim {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kMaxEpisodeS = 40.0;
constexpr double kPlacedTolM = 0.05;  // a release this close to the goal places the object

double draw(Rng& rng, const Range& r) { return rng.uniform(r[0], r[1]); }

struct SceneDraw {
  data::Scene scene;
  V2 start;
};

// Objects on a line ahead of the start, obstacles between, a place goal at the side.
SceneDraw draw_scene(const SceneConfig& c, int64_t target, Rng& rng) {
  SceneDraw out;
  out.start = {0.0, 0.0};
  const int K = c.num_objects;
  const double spacing = draw(rng, c.object_spacing);
  const double ang = draw(rng, c.line_angle_deg) * kDeg;
  const V2 centre{draw(rng, c.line_center_x), draw(rng, c.line_distance)};
  const V2 dir{std::cos(ang), std::sin(ang)};
  auto& sc = out.scene;
  for (int i = 0; i < K; ++i) {
    const V2 p = centre + dir * (spacing * (i - (K - 1) / 2.0));
    sc.objects.push_back({float(p.x), float(p.y), 0.f, float(draw(rng, c.object_radius)), float(draw(rng, c.object_height))});
  }
  const double half = spacing * (K - 1) / 2.0 + 0.75 * spacing;  // >= half a spacing past the outer objects
  const V2 e0 = centre - dir * half, e1 = centre + dir * half;
  sc.has_line = true;
  sc.line = {data::Vec3{float(e0.x), float(e0.y), float(c.plane_height)},
             data::Vec3{float(e1.x), float(e1.y), float(c.plane_height)}};
  sc.start = {float(out.start.x), float(out.start.y), float(c.plane_height)};

  const V2 tgt{sc.objects[target].x, sc.objects[target].y};
  const int M = static_cast<int>(rng.uniform_int(c.obstacles_min, c.obstacles_max));
  const double rg = c.gripper_radius;
  auto ok_obstacle = [&](V2 p, double r) {
    // Keep clearance circles (r + r_gripper + margin) apart from the start,
    // the objects and each other, so a free corridor always exists.
    if ((p - out.start).norm() < r + rg + 0.12) return false;
    for (const auto& o : sc.objects)
      if ((p - V2{o.x, o.y}).norm() < r + o.radius + 2 * rg + 0.12) return false;
    for (const auto& o : sc.obstacles)
      if ((p - V2{o.x, o.y}).norm() < r + o.radius + 2 * rg + 0.12) return false;
    return true;
  };
  for (int m = 0; m < M; ++m) {
    for (int attempt = 0; attempt < 200; ++attempt) {
      const double r = draw(rng, c.obstacle_radius);
      const double f = draw(rng, c.obstacle_progress);
      V2 p;
      if (m == 0 && rng.bernoulli(c.p_blocking)) {
        const V2 d = tgt - out.start;
        const V2 n{-d.y / d.norm(), d.x / d.norm()};
        p = out.start + d * f + n * rng.normal(0.0, 0.02);
      } else {
        p = {draw(rng, c.obstacle_x), centre.y * f};
      }
      if (ok_obstacle(p, r)) {
        sc.obstacles.push_back({float(p.x), float(p.y), 0.f, float(r), float(draw(rng, c.object_height) + 0.05)});
        break;
      }
    }
  }
  const double side = rng.bernoulli(0.5) ? 1.0 : -1.0;
  V2 goal{side * draw(rng, c.goal_x_abs), draw(rng, c.goal_y)};
  for (int attempt = 0; attempt < 100; ++attempt) {
    bool ok = true;
    for (const auto& o : sc.obstacles)
      if ((goal - V2{o.x, o.y}).norm() < o.radius + rg + 0.05) ok = false;
    if (ok) break;
    goal = {side * draw(rng, c.goal_x_abs), draw(rng, c.goal_y)};
  }
  sc.goal = {float(goal.x), float(goal.y), 0.f};
  return out;
}

enum class Phase { kReach, kGrab, kCarry, kRelease, kHold, kDone };

// Rotates v by `angle` about unit axis k (Rodrigues).
data::Vec3 rotate(const data::Vec3& v, const double k[3], double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  const double kv = k[0] * v[0] + k[1] * v[1] + k[2] * v[2];
  const double cx = k[1] * v[2] - k[2] * v[1], cy = k[2] * v[0] - k[0] * v[2], cz = k[0] * v[1] - k[1] * v[0];
  return {float(v[0] * c + cx * s + k[0] * kv * (1 - c)), float(v[1] * c + cy * s + k[1] * kv * (1 - c)),
          float(v[2] * c + cz * s + k[2] * kv * (1 - c))};
}

// Tilts unit vector v by an angle ~ N(0, sd) about a random axis perpendicular
// to it, so the angular deviation itself has sd `sd` (BRIEF §3: 2 deg).
data::Vec3 random_rotation_noise(const data::Vec3& v, double sd_rad, Rng& rng) {
  if (sd_rad <= 0) return v;
  double k[3];
  double n;
  do {
    const double r[3] = {rng.normal(), rng.normal(), rng.normal()};
    const double dot = r[0] * v[0] + r[1] * v[1] + r[2] * v[2];
    for (int i = 0; i < 3; ++i) k[i] = r[i] - dot * v[i];
    n = std::sqrt(k[0] * k[0] + k[1] * k[1] + k[2] * k[2]);
  } while (n < 1e-9);
  for (double& x : k) x /= n;
  return rotate(v, k, rng.normal(0.0, sd_rad));
}

double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}

class Operator {
 public:
  Operator(const PickPlaceConfig& cfg, uint64_t seed, int64_t index, Assistance* assist = nullptr)
      : cfg_(cfg), rng_(seed, 1000003ull + index), assist_(assist) {}

  PickPlaceEpisode run(int64_t index);

 private:
  double leg_duration(double length) {
    const auto& o = cfg_.op;
    return std::clamp((o.duration_base_s + o.duration_per_m * length) * speed_factor_, o.leg_duration_s[0],
                      o.leg_duration_s[1]);
  }
  std::vector<Circle> clearance_circles(int64_t exclude_object);
  // Plans a movement (via points + legs) from the current planned state to `to`.
  void plan_movement(const MotionState& from, V2 to, int64_t exclude_object, bool first_reach);
  // Re-routes the rest of the movement from `from` (keeping its clearance
  // circles) when the way to the next waypoint is blocked. Returns whether it did.
  bool reroute_if_blocked(const MotionState& from);
  // Waypoints (via points then goal) and the polyline length from `from`.
  void set_route(V2 from, const ViaPlan& via, V2 goal);
  void start_next_leg(const MotionState& from);
  V2 estimated_position(size_t k) const;
  V2 object_xy(int64_t i) const { return V2{objects_[i].x, objects_[i].y}; }

  // What the steps of one episode share (run() and the steps below).
  struct EpisodeState {
    double h[3] = {0, 0, 0};  // true hand position, sensor frame
    double yaw_offset = 0, wander_amp = 0, wander_period = 1, wander_phase = 0;
    double period = 0, p_recover = 0;
    int64_t target = 0, initial_target = 0;
    V2 goal{}, p{};  // place goal; true gripper position (world xy)
    Phase phase = Phase::kReach;
    MotionState plan{};
    double hes_t0 = -1, hes_t1 = -1, hes_rate = 1.0;  // hesitation
    double switch_t = -1;                           // goal switch time (-1: none)
    double phase_t0 = 0.0, phase_len = 0.0;
    // sensor state: the last tracked reading
    bool tracked = true;
    data::Vec3 last_pos{}, last_vel{}, last_normal{};
    float last_yaw = 0, last_grab = 0;
    double grab_true = 0.0;
    double heading = 0.0;  // smoothed heading of the hand motion (rad, 0 = forward)
    double next_replan = 0.0;
    double t = 0.0;
    // style mechanisms (all off for the default operator, sim/operator_style.h)
    double start_delay = 0.0;                   // no motion before this time
    double tremor_hz = 0.0, tremor_phase[3] = {0, 0, 0};
    double drift_v = 0.0;                       // m/s, linear height drift
    double pause_t1 = -1, pause_rate = 1.0;     // pause near an obstacle until pause_t1
    std::vector<bool> paused_at;                // obstacles already paused at
  };
  struct HandMotion {
    double v[3] = {0, 0, 0};  // true hand velocity, sensor frame
    double yaw = 0;
    data::Vec3 normal{};
  };
  void draw_session(EpisodeState& s, PickPlaceTruth& tr);
  void draw_task(EpisodeState& s, PickPlaceEpisode& out);
  HandMotion hand_motion(EpisodeState& s, V2 v_des);
  void measure(EpisodeState& s, size_t k, const HandMotion& m, PickPlaceEpisode& out);
  double advance(EpisodeState& s, V2 v_des, const HandMotion& m, double rate, PickPlaceEpisode& out);
  V2 assisted_velocity(EpisodeState& s, double dt, PickPlaceEpisode& out);
  void grab_when_on_target(EpisodeState& s, PickPlaceTruth& tr);
  void start_grab(EpisodeState& s, PickPlaceTruth& tr);
  // The operator's estimate of where this step moved the gripper: its own
  // command (efference copy), or under assistance the executed one.
  V2 step_velocity(V2 v_des) const { return assist_ ? last_exec_ : v_des; }
  void switch_goal(EpisodeState& s, size_t k, V2 v_des, double dt, PickPlaceEpisode& out);
  void replan_from_observation(EpisodeState& s, V2 v_des, double dt);
  bool advance_clock_to_progress(V2 est);
  void mark_progress(V2 est);
  void end_leg(EpisodeState& s, PickPlaceTruth& tr);
  void update_phase(EpisodeState& s, PickPlaceTruth& tr);
  void finish(const EpisodeState& s, PickPlaceEpisode& out);
  double plan_rate(EpisodeState& s);
  void add_curve(V2 from, ViaPlan& via, V2 to);

  const PickPlaceConfig& cfg_;
  Rng rng_;
  Assistance* assist_ = nullptr;  // closed loop (simulate_assisted_episode) when set
  V2 last_exec_{};                // executed gripper velocity of the last step (closed loop)
  // sim.operator.progress_tracking: position estimate at the last re-plan and own commands since
  V2 mark_{}, own_since_mark_{};
  bool have_mark_ = false;
  double speed_factor_ = 1.0;
  std::vector<data::Cylinder> objects_, obstacles_;
  std::deque<V2> waypoints_;  // remaining waypoints of the current movement (last = its goal)
  std::vector<Circle> circles_;  // clearance circles of the current movement
  double movement_T_ = 0.0, movement_L_ = 0.0;
  bool movement_first_leg_ = true;
  std::vector<Leg> leg_;      // 0 or 1 active leg
  double tau_ = 0.0;          // plan clock of the active leg
  V2 movement_goal_{};
  int corrections_in_movement_ = 0;
  int first_side_ = 0;
  int first_vias_ = 0;
  // history for the efference-copy estimate of the gripper position
  std::vector<double> hist_t_;
  std::vector<V2> hist_p_, hist_d_;
};

std::vector<Circle> Operator::clearance_circles(int64_t exclude_object) {
  const auto& o = cfg_.op;
  std::vector<Circle> c;
  const double rg = cfg_.scene.gripper_radius;
  for (const auto& ob : obstacles_)
    c.push_back({{ob.x, ob.y}, ob.radius + rg + std::max(0.01, rng_.normal(o.via_margin_mean, o.via_margin_sd))});
  for (size_t i = 0; i < objects_.size(); ++i)
    if (static_cast<int64_t>(i) != exclude_object)
      c.push_back({{objects_[i].x, objects_[i].y},
                   objects_[i].radius + rg + std::max(0.01, rng_.normal(o.via_margin_mean, o.via_margin_sd))});
  return c;
}

void Operator::plan_movement(const MotionState& from, V2 to, int64_t exclude_object, bool first_reach) {
  const auto& o = cfg_.op;
  circles_ = clearance_circles(exclude_object);
  ViaPlan via = plan_via_points(from.p, to, circles_, o.via_offset_factor, o.via_side_beta, rng_);
  if (o.curve_offset_m[1] > 0) add_curve(from.p, via, to);
  if (first_reach) {
    first_side_ = via.first_side;
    first_vias_ = static_cast<int>(via.points.size());
  }
  set_route(from.p, via, to);
  movement_T_ = leg_duration(movement_L_);
  movement_goal_ = to;
  movement_first_leg_ = true;
  corrections_in_movement_ = 0;
  start_next_leg(from);
}

// Style curved: an extra via point beside the middle of the movement's first
// segment, so the path bows sideways (skipped when it would fall inside a
// clearance circle or the segment is too short to bend).
void Operator::add_curve(V2 from, ViaPlan& via, V2 to) {
  const V2 first = via.points.empty() ? to : via.points.front();
  const double offset = draw(rng_, cfg_.op.curve_offset_m) * (rng_.bernoulli(0.5) ? 1.0 : -1.0);
  const V2 d = first - from;
  const double L = d.norm();
  if (L < 0.1) return;
  const V2 bow = from + d * 0.5 + V2{-d.y / L, d.x / L} * offset;
  for (const auto& c : circles_)
    if ((bow - c.c).norm() < c.r) return;
  via.points.insert(via.points.begin(), bow);
}

void Operator::set_route(V2 from, const ViaPlan& via, V2 goal) {
  waypoints_.assign(via.points.begin(), via.points.end());
  waypoints_.push_back(goal);
  movement_L_ = 0.0;
  V2 prev = from;
  for (const auto& w : waypoints_) {
    movement_L_ += (w - prev).norm();
    prev = w;
  }
}

bool Operator::reroute_if_blocked(const MotionState& from) {
  if (leg_.empty()) return false;
  const V2 next = leg_[0].end();
  bool blocked = false;
  for (const auto& c : circles_)
    if ((from.p - c.c).norm() >= c.r && (next - c.c).norm() >= c.r && segment_distance(from.p, next, c.c) < c.r)
      blocked = true;
  if (!blocked) return false;
  // Remaining route from here: via points to every remaining waypoint's goal.
  const V2 goal = waypoints_.empty() ? next : waypoints_.back();
  const double t_left = std::max(0.3, leg_[0].duration() - tau_) +
                        movement_T_ * (waypoints_.empty() ? 0.0 : 0.5);
  const auto& o = cfg_.op;
  ViaPlan via = plan_via_points(from.p, goal, circles_, o.via_offset_factor, o.via_side_beta, rng_);
  set_route(from.p, via, goal);
  movement_T_ = std::max(t_left, 0.3);
  movement_first_leg_ = false;
  start_next_leg(from);
  return true;
}

void Operator::start_next_leg(const MotionState& from) {
  leg_.clear();
  tau_ = 0.0;
  if (waypoints_.empty()) return;
  const V2 w = waypoints_.front();
  waypoints_.pop_front();
  const double Li = (w - from.p).norm();
  const double T = std::max(0.15, movement_T_ * Li / std::max(movement_L_, 1e-6));
  V2 v_end{};
  if (!waypoints_.empty()) {  // via point: pass through along the polyline's bisector
    const V2 next = waypoints_.front();
    V2 dir = (next - from.p);
    dir = dir / std::max(dir.norm(), 1e-9);
    v_end = dir * (1.5 * movement_L_ / movement_T_);
  }
  const double warp = movement_first_leg_ ? cfg_.op.time_warp : 1.0;
  leg_.emplace_back(from, w, v_end, T, warp);
  movement_first_leg_ = false;
}

V2 Operator::estimated_position(size_t k) const {
  // Observed (delayed) position plus the efference copy of what was commanded since.
  const double t_obs = hist_t_[k] - cfg_.op.delay_s;
  size_t j = k;
  while (j > 0 && hist_t_[j] > t_obs) --j;
  V2 p = hist_p_[j];
  for (size_t i = j; i < k; ++i) p = p + hist_d_[i];
  return p;
}

// One episode, as docs/simulator.md tells it: draw the operator and the
// session, draw the scene and task and plan the reach, then per sample: the
// plan's commanded velocity -> the hand's motion -> the sensor's measurement
// -> the gripper integrates the measured velocity -> goal switch, re-planning
// from the observed state, leg ends (corrective submovements) and the phases
// (grab, carry, release, hold). The steps share the episode's state `s`; the
// random draws happen in the same order as the recipe lists them.
PickPlaceEpisode Operator::run(int64_t index) {
  PickPlaceEpisode out;
  char name[32];
  std::snprintf(name, sizeof name, "ep_%06lld", static_cast<long long>(index));
  out.episode.name = name;
  EpisodeState s;
  draw_session(s, out.truth);
  draw_task(s, out);
  if (assist_) assist_->begin(out.episode.scene, speed_factor_);
  for (size_t k = 0; s.phase != Phase::kDone && s.t < kMaxEpisodeS; ++k) {
    const double rate = plan_rate(s);
    const MotionState cur = leg_.empty() ? MotionState{s.plan.p, {}, {}} : leg_[0].at(tau_, rate);
    const V2 v_des = cur.v;  // commanded gripper velocity
    const HandMotion hand = hand_motion(s, v_des);
    measure(s, k, hand, out);
    const double dt = advance(s, v_des, hand, rate, out);
    if (s.phase == Phase::kReach && s.switch_t > 0 && s.t >= s.switch_t && !out.truth.switched)
      switch_goal(s, k, v_des, dt, out);
    if (s.t >= s.next_replan) replan_from_observation(s, v_des, dt);
    if (assist_ && s.phase == Phase::kReach && !leg_.empty()) grab_when_on_target(s, out.truth);
    if (!leg_.empty() && tau_ >= leg_[0].duration()) end_leg(s, out.truth);
    update_phase(s, out.truth);
  }
  if (out.truth.reach_end_s == 0.0) out.truth.reach_end_s = s.t;
  finish(s, out);
  return out;
}

// Speed of the plan clock: 1, the hesitation's rate, 0 before a reaction
// time, and a pause's rate near an obstacle (the last two only in styles).
double Operator::plan_rate(EpisodeState& s) {
  const auto& op = cfg_.op;
  double rate = (s.phase == Phase::kReach && s.t >= s.hes_t0 && s.t < s.hes_t1) ? s.hes_rate : 1.0;
  if (s.t < s.start_delay) return 0.0;
  if (op.pause_near_obstacle_m > 0 && (s.phase == Phase::kReach || s.phase == Phase::kCarry)) {
    for (size_t j = 0; j < obstacles_.size(); ++j) {
      const auto& ob = obstacles_[j];
      const double gap = (s.p - V2{ob.x, ob.y}).norm() - ob.radius - cfg_.scene.gripper_radius;
      if (!s.paused_at[j] && gap < op.via_margin_mean + op.pause_near_obstacle_m) {  // near its mean clearance circle
        s.paused_at[j] = true;
        s.pause_t1 = s.t + draw(rng_, op.pause_duration_s);
        s.pause_rate = draw(rng_, op.pause_speed);
      }
    }
    if (s.t < s.pause_t1) rate = std::min(rate, s.pause_rate);
  }
  return rate;
}

void Operator::draw_session(EpisodeState& s, PickPlaceTruth& tr) {
  const auto& op = cfg_.op;
  speed_factor_ = std::exp(rng_.normal(0.0, op.speed_factor_sigma));
  tr.speed_factor = speed_factor_;
  s.h[0] = draw(rng_, op.hand_start_x);
  s.h[1] = draw(rng_, op.hand_start_height);
  s.h[2] = draw(rng_, op.hand_start_z);
  for (int i = 0; i < 3; ++i) tr.session_bias[i] = float(rng_.normal(0.0, cfg_.sensor.bias_sd_m));
  s.yaw_offset = rng_.normal(0.0, op.yaw_sd_deg * kDeg);
  s.wander_amp = rng_.uniform(0.0, op.height_wander_m);
  s.wander_period = rng_.uniform(2.0, 5.0);
  s.wander_phase = rng_.uniform(0.0, 2 * kPi);
  s.period = 1.0 / cfg_.rate_hz;
  s.p_recover = 1.0 / cfg_.sensor.mean_gap_frames;
  s.next_replan = op.replan_period_s;
  // style mechanisms: no draws when off, so the default operator is unchanged
  if (op.start_delay_s[1] > 0) s.start_delay = draw(rng_, op.start_delay_s);
  tr.reach_start_s = s.start_delay;
  if (op.tremor_amp_m > 0) {
    s.tremor_hz = draw(rng_, op.tremor_hz);
    for (double& ph : s.tremor_phase) ph = rng_.uniform(0.0, 2 * kPi);
  }
  if (op.height_drift_mps > 0) s.drift_v = rng_.uniform(-op.height_drift_mps, op.height_drift_mps);
}

void Operator::draw_task(EpisodeState& s, PickPlaceEpisode& out) {
  const auto& op = cfg_.op;
  auto& tr = out.truth;
  s.target = rng_.uniform_int(0, cfg_.scene.num_objects - 1);
  s.initial_target = s.target;
  const SceneDraw sd = draw_scene(cfg_.scene, s.target, rng_);
  out.episode.scene = sd.scene;
  objects_ = sd.scene.objects;
  obstacles_ = sd.scene.obstacles;
  s.paused_at.assign(obstacles_.size(), false);
  const auto& scene = out.episode.scene;  // the stored (float) scene, as every later step sees it
  s.goal = V2{scene.goal[0], scene.goal[1]};
  s.p = sd.start;
  s.plan = MotionState{sd.start, {}, {}};
  plan_movement(s.plan, object_xy(s.target), s.target, true);
  tr.reach_planned_s = movement_T_;
  tr.reach_path_length = movement_L_;
  tr.via_points = first_vias_;
  if (rng_.bernoulli(op.hesitation_prob)) {
    s.hes_t0 = s.start_delay + rng_.uniform(0.0, op.hesitation_window * movement_T_);
    s.hes_t1 = s.hes_t0 + draw(rng_, op.hesitation_duration_s);
    s.hes_rate = draw(rng_, op.hesitation_speed);
    tr.hesitated = true;
  }
  if (cfg_.scene.num_objects > 1 && op.switch_hazard > 0) {
    const double ts = rng_.exponential(op.switch_hazard);
    if (ts < op.switch_window * movement_T_) s.switch_t = s.start_delay + std::max(ts, op.replan_period_s);
  }
}

// The hand's motion for a commanded gripper velocity (sensor frame: x right,
// y up, z toward the operator), its yaw and palm normal.
Operator::HandMotion Operator::hand_motion(EpisodeState& s, V2 v_des) {
  const auto& op = cfg_.op;
  HandMotion m;
  const V2 u{v_des.x / op.gain, -v_des.y / op.gain};  // hand-plane command (x, z)
  const double un = u.norm();
  m.v[0] = u.x, m.v[2] = u.y;
  m.v[1] = s.wander_amp * 2 * kPi / s.wander_period * std::cos(2 * kPi * s.t / s.wander_period + s.wander_phase);
  m.v[1] += s.drift_v;
  if (op.tremor_amp_m > 0) {  // style tremor: the hand oscillates, the sensor reads it, the gripper follows
    const double w = 2 * kPi * s.tremor_hz;
    for (int i = 0; i < 3; ++i) m.v[i] += op.tremor_amp_m * w * std::cos(w * s.t + s.tremor_phase[i]);
  }
  const double vx = m.v[0], vz = m.v[2];
  if (un > 0.02) {
    const double target_heading = std::atan2(vx, -vz);
    s.heading += (target_heading - s.heading) * std::min(1.0, s.period / 0.2);
  }
  m.yaw = s.yaw_offset + op.yaw_follow * s.heading;
  // palm faces down, tilted slightly into the motion
  const double tilt = std::min(0.3, 0.5 * std::hypot(vx, vz));
  m.normal = {float(std::sin(tilt) * (un > 1e-9 ? vx / std::hypot(vx, vz) : 0.0)), float(-std::cos(tilt)),
              float(std::sin(tilt) * (un > 1e-9 ? vz / std::hypot(vx, vz) : 0.0))};
  return m;
}

// The sensor's reading of sample k (tracking dropouts repeat the last
// tracked values) and the episode's rows.
void Operator::measure(EpisodeState& s, size_t k, const HandMotion& m, PickPlaceEpisode& out) {
  const auto& se = cfg_.sensor;
  auto& ep = out.episode;
  auto& tr = out.truth;
  if (k > 0) s.tracked = s.tracked ? !rng_.bernoulli(se.p_loss) : rng_.bernoulli(s.p_recover);
  const double height = s.h[1];
  const double sigma = se.noise_base_m * (1.0 + std::max(0.0, height - se.noise_height_ref_m) / se.noise_height_scale_m);
  if (s.tracked) {
    for (int i = 0; i < 3; ++i) s.last_pos[i] = float(s.h[i] + tr.session_bias[i] + rng_.normal(0.0, sigma));
    for (int i = 0; i < 3; ++i) s.last_vel[i] = float(m.v[i] + rng_.normal(0.0, se.velocity_noise_mps));
    s.last_normal = random_rotation_noise(m.normal, se.angle_noise_deg * kDeg, rng_);
    s.last_yaw = float(m.yaw + rng_.normal(0.0, se.angle_noise_deg * kDeg));
    s.last_grab = float(std::clamp(s.grab_true + rng_.normal(0.0, cfg_.op.grab_noise), 0.0, 1.0));
  }
  ep.time.push_back(s.t);
  ep.hand_position.push_back(s.last_pos);
  ep.hand_velocity.push_back(s.last_vel);
  ep.hand_palm_normal.push_back(s.last_normal);
  ep.hand_yaw.push_back(s.last_yaw);
  ep.hand_grab.push_back(s.last_grab);
  ep.hand_tracked.push_back(s.tracked ? 1 : 0);
  ep.effector_position.push_back({float(s.p.x), float(s.p.y), float(cfg_.scene.plane_height)});
  ep.effector_yaw.push_back(s.last_yaw);
  tr.hand_position.push_back({float(s.h[0]), float(s.h[1]), float(s.h[2])});
  tr.hand_normal.push_back(m.normal);
  if (s.phase == Phase::kReach && !s.tracked) ++tr.dropout_samples_in_reach;
}

// Advances to the next sample: the gripper integrates the measured hand
// velocity times the gain (only while tracked); returns the step dt.
double Operator::advance(EpisodeState& s, V2 v_des, const HandMotion& m, double rate, PickPlaceEpisode& out) {
  const auto& se = cfg_.sensor;
  const double dt = s.period + rng_.uniform(-se.period_jitter_s, se.period_jitter_s);
  hist_t_.push_back(s.t);
  hist_p_.push_back(s.p);
  own_since_mark_ = own_since_mark_ + v_des * dt;
  if (!assist_) {
    hist_d_.push_back(v_des * dt);
    if (s.tracked) s.p = s.p + V2{s.last_vel[0], -s.last_vel[2]} * (cfg_.op.gain * dt);
  } else {
    last_exec_ = assisted_velocity(s, dt, out);
    hist_d_.push_back(last_exec_ * dt);
    s.p = s.p + last_exec_ * dt;
  }
  for (int i = 0; i < 3; ++i) s.h[i] += m.v[i] * dt;
  s.t += dt;
  if (!leg_.empty()) tau_ += rate * dt;
  s.plan = leg_.empty() ? s.plan : leg_[0].at(tau_, 1.0);
  return dt;
}

void Operator::switch_goal(EpisodeState& s, size_t k, V2 v_des, double dt, PickPlaceEpisode& out) {
  std::vector<int64_t> others;
  for (int64_t i = 0; i < cfg_.scene.num_objects; ++i)
    if (i != s.target) others.push_back(i);
  s.target = others[rng_.uniform_int(0, static_cast<int64_t>(others.size()) - 1)];
  out.truth.switched = true;
  out.episode.switch_step = static_cast<int64_t>(k) + 1;
  MotionState from = s.plan;
  from.p = estimated_position(hist_t_.size() - 1) + step_velocity(v_des) * dt;
  plan_movement(from, object_xy(s.target), s.target, false);
}

void Operator::replan_from_observation(EpisodeState& s, V2 v_des, double dt) {
  const auto& op = cfg_.op;
  s.next_replan += op.replan_period_s;
  if (leg_.empty() || leg_[0].duration() - tau_ < op.replan_period_s) {
    if (op.progress_tracking) mark_progress(estimated_position(hist_t_.size() - 1) + step_velocity(v_des) * dt);
    return;
  }
  // Signal-dependent motor noise on the re-planned command u (the
  // remaining displacement): aim at end + 0.1 |u| eps1 + 1 mm eps2
  // (Harris & Wolpert 1998). Aiming off by delta equals starting from
  // est - delta; the next re-plan aims at the true end again.
  // Endpoint scatter is elongated along the movement (about 2:1,
  // Gordon et al. 1994): full k along the track, k/2 across it.
  const V2 est = estimated_position(hist_t_.size() - 1) + step_velocity(v_des) * dt;
  const V2 rem = leg_[0].end() - est;
  const double un_rem = rem.norm();
  const V2 along = un_rem > 1e-9 ? rem / un_rem : V2{1, 0};
  const V2 across{-along.y, along.x};
  const V2 delta = along * (op.noise_signal * un_rem * rng_.normal()) +
                   across * (0.5 * op.noise_signal * un_rem * rng_.normal()) +
                   V2{rng_.normal(), rng_.normal()} * op.noise_const_m;
  MotionState here = s.plan;
  if (op.progress_tracking && advance_clock_to_progress(est)) here = leg_[0].at(tau_, 1.0);
  here.p = est;
  if (!reroute_if_blocked(here)) leg_[0].replan(tau_, est - delta);
}

// sim.operator.progress_tracking: when the gripper got closer to the leg's
// end since the last re-plan than the operator's own commands would have
// taken it (assistance carried it ahead), the plan clock jumps ahead by that
// progress, so the operator goes on from there instead of waiting for its
// schedule (the time-to-go re-estimated from the remaining distance, Hoff &
// Arbib 1993). Behind, it keeps the end time (it hurries), as without the
// option. Own progress is the efference copy of its commands since the last
// re-plan, so motor and sensor noise alone hardly move the clock.
// Bisection: the planned distance to the leg's end falls over a leg.
bool Operator::advance_clock_to_progress(V2 est) {
  const Leg& leg = leg_[0];
  const V2 end = leg.end();
  const bool had = have_mark_;
  const V2 expected = mark_ + own_since_mark_;
  mark_progress(est);
  // Progress inside a dead band of 3 mm per re-plan is ignored: about 3 sd of
  // the sensor's velocity noise integrated over a period (0.01 m/s x gain 2 x
  // 0.15 s / sqrt(9)), which would otherwise only ever move the clock forward.
  const double ahead = had ? (end - expected).norm() - (end - est).norm() - 0.003 : 0.0;
  if (ahead <= 0.0) return false;
  auto d_plan = [&](double tau) { return (end - leg.at(tau, 1.0).p).norm(); };
  const double want = d_plan(tau_) - ahead;
  double lo = tau_, hi = leg.duration();
  for (int i = 0; i < 30; ++i) {
    const double mid = 0.5 * (lo + hi);
    (d_plan(mid) > want ? lo : hi) = mid;
  }
  tau_ = std::min(lo, leg.duration() - cfg_.op.replan_period_s);
  return true;
}

void Operator::mark_progress(V2 est) {
  mark_ = est;
  own_since_mark_ = {};
  have_mark_ = true;
}

// The active leg is done: the next leg, a corrective submovement when the
// estimated endpoint misses (Meyer 1988), or the next phase.
void Operator::end_leg(EpisodeState& s, PickPlaceTruth& tr) {
  const auto& op = cfg_.op;
  const MotionState end{leg_[0].end(), leg_[0].end_velocity(), {}};
  if (!waypoints_.empty()) {
    start_next_leg(end);
    return;
  }
  leg_.clear();
  s.plan = {end.p, {}, {}};
  const V2 est = estimated_position(hist_t_.size() - 1);
  const double tol = op.correction_threshold * (s.phase == Phase::kReach ? objects_[s.target].radius : 0.03);
  if ((est - movement_goal_).norm() > tol && corrections_in_movement_ < op.max_corrections) {
    ++corrections_in_movement_;
    ++tr.corrections;
    leg_.emplace_back(MotionState{est, {}, {}}, movement_goal_, V2{}, draw(rng_, op.correction_duration_s), 1.0);
    tau_ = 0.0;
  } else if (s.phase == Phase::kReach) {
    start_grab(s, tr);
  } else if (s.phase == Phase::kCarry) {
    s.phase = Phase::kRelease;
    s.phase_t0 = s.t;
    s.phase_len = draw(rng_, op.release_duration_s);
  }
}

// The reach ends: the grab starts where the gripper is (the closed loop
// records the object under it).
void Operator::start_grab(EpisodeState& s, PickPlaceTruth& tr) {
  tr.reach_end_s = s.t;
  s.phase = Phase::kGrab;
  s.phase_t0 = s.t;
  s.phase_len = draw(rng_, cfg_.op.grab_duration_s);
  double best = 1e300;
  for (size_t i = 0; i < objects_.size(); ++i) {
    const double d = (s.p - object_xy(static_cast<int64_t>(i))).norm();
    if (d < objects_[i].radius + cfg_.scene.gripper_radius && d < best) best = d, tr.grasped = static_cast<int64_t>(i);
  }
}

// Closed loop: the assistance's executed velocity for this step, and the
// outcome's path length, operator effort and obstacle contact.
V2 Operator::assisted_velocity(EpisodeState& s, double dt, PickPlaceEpisode& out) {
  auto& tr = out.truth;
  AssistStep st;
  st.episode = &out.episode;
  st.k = static_cast<int64_t>(out.episode.time.size()) - 1;
  st.t = s.t;
  st.dt = dt;
  st.operator_velocity = s.tracked ? V2{s.last_vel[0], -s.last_vel[2]} * cfg_.op.gain : V2{};
  st.effector = s.p;
  st.reaching = s.phase == Phase::kReach;
  st.intended = s.target;
  const V2 v = assist_->execute(st);
  if (tr.placed_s < 0) {
    tr.path_length_m += v.norm() * dt;
    tr.effort += st.operator_velocity.norm() * dt;
  }
  const V2 next = s.p + v * dt;
  for (const auto& ob : obstacles_)
    if ((next - V2{ob.x, ob.y}).norm() < ob.radius + cfg_.scene.gripper_radius)
      tr.collided = true, tr.collided_in_reach = tr.collided_in_reach || st.reaching;
  return v;
}

// Closed loop: the operator grabs as soon as it sees the gripper on its
// object (within the tolerance of its corrective submovements), however the
// gripper got there, instead of finishing its own planned movement.
void Operator::grab_when_on_target(EpisodeState& s, PickPlaceTruth& tr) {
  const V2 est = estimated_position(hist_t_.size() - 1);
  if ((est - object_xy(s.target)).norm() > cfg_.op.correction_threshold * objects_[s.target].radius) return;
  waypoints_.clear();
  leg_.clear();
  s.plan = {est, {}, {}};
  start_grab(s, tr);
}

// Grab -> carry (plan to the goal), release -> hold -> done.
void Operator::update_phase(EpisodeState& s, PickPlaceTruth& tr) {
  const auto& op = cfg_.op;
  const double since = s.t - s.phase_t0;
  if (s.phase == Phase::kGrab) {
    s.grab_true = smoothstep(since / s.phase_len);
    if (since >= s.phase_len) {
      s.grab_true = 1.0;
      s.phase = Phase::kCarry;
      MotionState from{estimated_position(hist_t_.size() - 1), {}, {}};
      plan_movement(from, s.goal, s.target, false);
    }
  } else if (s.phase == Phase::kRelease) {
    s.grab_true = 1.0 - smoothstep(since / s.phase_len);
    if (since >= s.phase_len) {
      s.grab_true = 0.0;
      if ((s.p - s.goal).norm() < kPlacedTolM) tr.placed_s = s.t;
      s.phase = Phase::kHold;
      s.phase_t0 = s.t;
      s.phase_len = draw(rng_, op.end_hold_s);
    }
  } else if (s.phase == Phase::kHold && since >= s.phase_len) {
    s.phase = Phase::kDone;
  }
}

// Labels and the trajectory group for the stratified test set (BRIEF §3).
void Operator::finish(const EpisodeState& s, PickPlaceEpisode& out) {
  auto& ep = out.episode;
  ep.target = s.target;
  ep.initial_target = s.initial_target;
  ep.labels_stored = true;
  data::derive_grab_labels(ep);
  if (out.truth.switched) ep.group = "goal_switch";
  else if (obstacles_.size() >= 2) ep.group = "two_obstacles";
  else if (first_side_ > 0) ep.group = "detour_left";
  else if (first_side_ < 0) ep.group = "detour_right";
  else ep.group = "direct";
}

}  // namespace

namespace {

PickPlaceEpisode simulate(const PickPlaceConfig& cfg, uint64_t seed, int64_t index, Assistance* assist) {
  if (cfg.op.style == "default") {
    Operator op(cfg, seed, index, assist);
    return op.run(index);
  }
  PickPlaceConfig styled = cfg;
  const std::string style = episode_operator_style(cfg.op, seed, index);
  styled.op = apply_operator_style(cfg.op, style);
  Operator op(styled, seed, index, assist);
  PickPlaceEpisode out = op.run(index);
  out.episode.operator_style = style;
  return out;
}

}  // namespace

PickPlaceEpisode simulate_pick_place_episode(const PickPlaceConfig& cfg, uint64_t seed, int64_t index) {
  return simulate(cfg, seed, index, nullptr);
}

PickPlaceEpisode simulate_assisted_episode(const PickPlaceConfig& cfg, uint64_t seed, int64_t index, Assistance& assist) {
  return simulate(cfg, seed, index, &assist);
}

}  // namespace teleintent::sim
