#include "teleintent/sim/grasp.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "teleintent/sim/trajectory.h"

namespace teleintent::sim {

namespace {

constexpr double kDeg = M_PI / 180.0;

struct V3 {
  double x = 0, y = 0, z = 0;
  V3 operator+(V3 o) const { return {x + o.x, y + o.y, z + o.z}; }
  V3 operator-(V3 o) const { return {x - o.x, y - o.y, z - o.z}; }
  V3 operator*(double k) const { return {x * k, y * k, z * k}; }
  double dot(V3 o) const { return x * o.x + y * o.y + z * o.z; }
  double norm() const { return std::sqrt(dot(*this)); }
  V3 unit() const {
    const double n = norm();
    return n > 1e-12 ? *this * (1.0 / n) : V3{0, 0, 1};
  }
};
V3 cross(V3 a, V3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
double draw(Rng& r, const Range& x) { return r.uniform(x[0], x[1]); }
double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}
// Rotates v by `angle` about unit axis k (Rodrigues).
V3 rotate(V3 v, V3 k, double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  return v * c + cross(k, v) * s + k * (k.dot(v) * (1 - c));
}
// Tilts unit v by N(0, sd) about a random perpendicular axis.
V3 tilt(V3 v, double sd, Rng& rng) {
  if (sd <= 0) return v;
  V3 r{rng.normal(), rng.normal(), rng.normal()};
  r = (r - v * r.dot(v)).unit();
  return rotate(v, r, rng.normal(0.0, sd)).unit();
}

// A 3D leg: two planar Legs (x, y) and (z, -) sharing one warped phase.
struct Leg3 {
  Leg xy, z;
  Leg3(V3 p0, V3 v0, V3 p1, V3 v1, double T, double w)
      : xy({{p0.x, p0.y}, {v0.x, v0.y}, {}}, {p1.x, p1.y}, {v1.x, v1.y}, T, w),
        z({{p0.z, 0}, {v0.z, 0}, {}}, {p1.z, 0}, {v1.z, 0}, T, v0.norm() > 1e-9 ? 1.0 : w) {}
  void at(double tau, V3& p, V3& v) const {
    const auto a = xy.at(tau), b = z.at(tau);
    p = {a.p.x, a.p.y, b.p.x};
    v = {a.v.x, a.v.y, b.v.x};
  }
  void replan(double tau, V3 p) {
    xy.replan(tau, {p.x, p.y});
    z.replan(tau, {p.z, 0});
  }
  double duration() const { return xy.duration(); }
  V3 end() const { return {xy.end().x, xy.end().y, z.end().x}; }
};

// Sensor frame (Leap: x right, y up, z toward the operator) <-> world.
V3 to_sensor(V3 w, V3 origin) { return {w.x - origin.x, w.z - origin.z, -(w.y - origin.y)}; }
V3 to_world(V3 s, V3 origin) { return {origin.x + s.x, origin.y - s.z, origin.z + s.y}; }
V3 dir_to_sensor(V3 w) { return {w.x, w.z, -w.y}; }

std::vector<data::Cylinder> draw_objects(const GraspSceneConfig& c, Rng& rng) {
  std::vector<data::Cylinder> o;
  for (int k = 0; k < c.num_objects; ++k) {
    for (int attempt = 0; attempt < 1000; ++attempt) {
      const data::Cylinder cand{float(draw(rng, c.object_x)), float(draw(rng, c.object_y)), 0.f,
                                float(draw(rng, c.object_radius)), float(draw(rng, c.object_height))};
      bool ok = true;
      for (const auto& p : o)
        if (std::hypot(p.x - cand.x, p.y - cand.y) < p.radius + cand.radius + c.min_gap) ok = false;
      // "off any line": no three objects nearly collinear
      for (size_t i = 0; ok && i < o.size(); ++i)
        for (size_t j = i + 1; ok && j < o.size(); ++j) {
          const double ax = o[j].x - o[i].x, ay = o[j].y - o[i].y, bx = cand.x - o[i].x, by = cand.y - o[i].y;
          const double area = std::abs(ax * by - ay * bx) / std::max(1e-9, std::hypot(ax, ay));
          if (area < 0.03) ok = false;
        }
      if (ok || attempt == 999) {
        o.push_back(cand);
        break;
      }
    }
  }
  return o;
}

// The reach of one grasp episode (docs/simulator.md, scenario B): the hand
// start, the contact and palm orientation at contact for a top or side grasp,
// and the two legs (to a pre-grasp pose, then the last `approach_m` along the
// palm normal) with their durations.
struct GraspPlan {
  V3 start, bias;                // world; session bias of the sensor
  V3 contact, n1, d1;            // contact point, palm normal and direction at contact (world)
  V3 palm_contact, pre, v_pre;   // palm at contact, pre-grasp pose, velocity through it
  double T1 = 0, T2 = 0, T = 0;  // leg durations and total
  V3 n0, d0;                     // palm normal and direction at the start
  double hold = 0;               // hold after contact
};

GraspPlan plan_grasp(const GraspOperatorConfig& op, const SensorConfig& se, const data::Cylinder& obj, bool side,
                     V3 origin, Rng& rng) {
  GraspPlan g;
  const double speed = std::exp(rng.normal(0.0, op.speed_factor_sigma));
  const V3 start_s{draw(rng, op.hand_start_x), draw(rng, op.hand_start_height), draw(rng, op.hand_start_z)};
  g.start = to_world(start_s, origin);
  g.bias = V3{rng.normal(0, se.bias_sd_m), rng.normal(0, se.bias_sd_m), rng.normal(0, se.bias_sd_m)};
  const V3 axis{obj.x, obj.y, obj.z_base};
  V3 approach = V3{axis.x - g.start.x, axis.y - g.start.y, 0}.unit();
  if (!side) {
    const double rr = std::max(0.0, obj.radius - 0.005);
    double dx = rng.normal(0, op.top_contact_sd_m), dy = rng.normal(0, op.top_contact_sd_m);
    const double m = std::hypot(dx, dy);
    if (m > rr) dx *= rr / m, dy *= rr / m;
    g.contact = {obj.x + dx, obj.y + dy, obj.z_base + obj.height};
    g.n1 = tilt({0, 0, -1}, 3 * kDeg, rng);
    g.d1 = approach;
  } else {
    approach = rotate(approach, {0, 0, 1}, rng.uniform(-op.side_angle_deg, op.side_angle_deg) * kDeg);
    g.contact = {obj.x - approach.x * obj.radius, obj.y - approach.y * obj.radius,
                 obj.z_base + draw(rng, op.side_height) * obj.height};
    g.n1 = approach;
    g.d1 = V3{-approach.y, approach.x, 0};
  }
  g.d1 = (g.d1 - g.n1 * g.d1.dot(g.n1)).unit();
  g.palm_contact = g.contact - g.n1 * op.palm_offset_m;
  g.pre = g.palm_contact - g.n1 * op.approach_m;
  const double L1 = (g.pre - g.start).norm();
  g.T1 = std::clamp((op.duration_base_s + op.duration_per_m * L1) * speed, op.leg_duration_s[0], op.leg_duration_s[1]);
  g.T2 = std::clamp(draw(rng, op.approach_duration_s) * speed, 0.05, op.leg_duration_s[1]);
  g.T = g.T1 + g.T2;
  g.v_pre = (g.palm_contact - g.pre) * (1.2 / std::max(g.T2, 1e-3));
  g.n0 = tilt({0, 0, -1}, 5 * kDeg, rng);
  g.d0 = tilt({0, 1, 0}, 5 * kDeg, rng);
  g.hold = draw(rng, op.hold_s);
  return g;
}

// The sensor's last tracked reading (a dropout repeats it).
struct GraspReading {
  bool tracked = true;
  data::Vec3 pos{}, vel{}, normal{}, dir{}, effector{};
  float yaw = 0, grab = 0;
};

// Measures the true palm (position p, velocity v, normal n, direction d, grab)
// into `r` and appends the sample at time t to the episode.
void measure_grasp_sample(const GraspConfig& cfg, V3 origin, V3 bias, double t, V3 p, V3 v, V3 n, V3 d, double grab,
                          Rng& rng, GraspReading& r, data::Episode& ep) {
  const auto& se = cfg.sensor;
  if (t > 0) r.tracked = r.tracked ? !rng.bernoulli(se.p_loss) : rng.bernoulli(1.0 / se.mean_gap_frames);
  const V3 s = to_sensor(p, origin);
  const double sigma = se.noise_base_m * (1.0 + std::max(0.0, s.y - se.noise_height_ref_m) / se.noise_height_scale_m);
  if (r.tracked) {
    const V3 m{s.x + bias.x + rng.normal(0, sigma), s.y + bias.y + rng.normal(0, sigma), s.z + bias.z + rng.normal(0, sigma)};
    r.pos = {float(m.x), float(m.y), float(m.z)};
    const V3 vs = dir_to_sensor(v);
    r.vel = {float(vs.x + rng.normal(0, se.velocity_noise_mps)), float(vs.y + rng.normal(0, se.velocity_noise_mps)),
             float(vs.z + rng.normal(0, se.velocity_noise_mps))};
    const V3 ns = tilt(dir_to_sensor(n), se.angle_noise_deg * kDeg, rng);
    const V3 ds = tilt(dir_to_sensor(d), se.angle_noise_deg * kDeg, rng);
    r.normal = {float(ns.x), float(ns.y), float(ns.z)};
    r.dir = {float(ds.x), float(ds.y), float(ds.z)};
    r.yaw = float(std::atan2(ds.x, -ds.z));
    r.grab = float(std::clamp(grab + rng.normal(0, cfg.op.grab_noise), 0.0, 1.0));
    const V3 e = to_world(m, origin);  // the displayed hand skeleton
    r.effector = {float(e.x), float(e.y), float(e.z)};
  }
  ep.time.push_back(t);
  ep.hand_position.push_back(r.pos);
  ep.hand_velocity.push_back(r.vel);
  ep.hand_palm_normal.push_back(r.normal);
  ep.grasp.hand_direction.push_back(r.dir);
  ep.hand_yaw.push_back(r.yaw);
  ep.hand_grab.push_back(r.grab);
  ep.hand_tracked.push_back(r.tracked ? 1 : 0);
  ep.effector_position.push_back(r.effector);
  ep.effector_yaw.push_back(r.yaw);
}

// Re-plans the active leg from where the hand is (the operator sees the
// skeleton), aiming with signal-dependent noise: starting from p - delta is
// aiming at end + delta.
void replan_grasp_leg(const GraspOperatorConfig& op, Leg3& leg, double tau, V3 p, Rng& rng) {
  const V3 rem = leg.end() - p;
  const double un = rem.norm();
  const V3 delta = rem.unit() * (op.noise_signal * un * rng.normal()) +
                   V3{rng.normal(), rng.normal(), rng.normal()} * (0.5 * op.noise_signal * un) +
                   V3{rng.normal(), rng.normal(), rng.normal()} * op.noise_const_m;
  leg.replan(tau, p - delta);
}

// The hand's samples until `hold` after contact; returns the contact time.
double run_grasp_reach(const GraspConfig& cfg, const GraspPlan& g, V3 origin, Rng& rng, data::Episode& ep) {
  const auto& op = cfg.op;
  std::vector<Leg3> legs{Leg3(g.start, {}, g.pre, g.v_pre, g.T1, op.time_warp)};
  bool second_started = false;
  double tau = 0.0, next_replan = op.replan_period_s;
  GraspReading reading;
  const double period = 1.0 / cfg.rate_hz;
  double t = 0.0, t_contact = -1;
  V3 p = g.start, v{};  // true palm position (integrates the commanded velocity) and velocity
  while (true) {
    // plan -> commanded velocity; orientation converges by `converge` of T
    if (!legs.empty()) {
      V3 planned;
      legs[0].at(tau, planned, v);
    } else {
      v = {};
    }
    const double tr = std::min(1.0, t / g.T);
    const double w = smoothstep(tr / op.converge);
    const V3 n = (g.n0 * (1 - w) + g.n1 * w).unit();
    V3 d = g.d0 * (1 - w) + g.d1 * w;
    d = (d - n * d.dot(n)).unit();
    const double grab = t_contact >= 0 ? 1.0 : smoothstep((tr - op.converge) / std::max(1e-6, 1 - op.converge));
    measure_grasp_sample(cfg, origin, g.bias, t, p, v, n, d, grab, rng, reading, ep);
    if (t_contact >= 0 && t - t_contact >= g.hold) break;
    // advance
    const double dt = period + rng.uniform(-cfg.sensor.period_jitter_s, cfg.sensor.period_jitter_s);
    t += dt;
    p = p + v * dt;
    if (!legs.empty()) tau += dt;
    if (!legs.empty() && t >= next_replan) {
      next_replan += op.replan_period_s;
      if (legs[0].duration() - tau >= op.replan_period_s) replan_grasp_leg(op, legs[0], tau, p, rng);
    }
    if (!legs.empty() && tau >= legs[0].duration()) {
      legs.clear();
      tau = 0.0;
      if (!second_started) {
        second_started = true;
        legs.emplace_back(p, g.v_pre, g.palm_contact, V3{}, g.T2, 1.0);
      } else {
        t_contact = t;
      }
    }
    if (t > 30.0) break;  // safety: never reached (T <= leg_duration_s[1])
  }
  return t_contact;
}

// The grasp labels (BRIEF §2) and the depth frames with the hand sphere at
// the displayed palm.
void label_and_render(const DepthCamera& cam, const GraspPlan& gp, double t_contact, bool side, int target,
                      uint64_t seed, int64_t index, data::Episode& ep) {
  const int64_t Tn = ep.num_samples();
  auto& g = ep.grasp;
  g.grasp_type = side ? "side" : "top";
  g.contact_point = {float(gp.contact.x), float(gp.contact.y), float(gp.contact.z)};
  g.contact_palm_normal = {float(gp.n1.x), float(gp.n1.y), float(gp.n1.z)};
  g.segment = 2 * target + (side ? 1 : 0);
  g.contact_step = Tn - 1;
  for (int64_t k = 0; k < Tn; ++k)
    if (t_contact >= 0 && ep.time[k] >= t_contact) {
      g.contact_step = k;
      break;
    }
  double u, vv, z;
  cam.project({gp.contact.x, gp.contact.y, gp.contact.z}, u, vv, z);
  g.contact_pixel = {float(u), float(vv)};
  g.K = cam.K();
  g.T_world_cam = cam.T_world_cam();
  const int N = cam.size();
  g.height = g.width = N;
  const auto stat = cam.render_static(ep.scene.objects, ep.scene.obstacles);
  g.depth.resize(size_t(Tn) * N * N);
  g.mask.resize(size_t(Tn) * N * N);
  Rng noise(seed, 3000017ull + static_cast<uint64_t>(index));
  for (int64_t k = 0; k < Tn; ++k) {
    const auto& e = ep.effector_position[k];
    cam.render_frame(stat, {e[0], e[1], e[2]}, noise, g.depth.data() + size_t(k) * N * N);
    std::copy(stat.mask.begin(), stat.mask.end(), g.mask.begin() + size_t(k) * N * N);
  }
}

// The scene's camera: `fixed` unless cfg.camera draws a pose per scene (from
// the scene's own stream, so every episode of a scene shares it). A draw that
// would put an object's base or top centre within 3 px of the stored image's
// border is drawn again; after 100 such draws the fixed pose is kept.
DepthCamera scene_camera(const CameraConfig& c, const DepthCamera& fixed, const std::vector<data::Cylinder>& objects,
                         uint64_t seed, int64_t scene_id) {
  if (!c.randomized()) return fixed;
  Rng rng(seed, 0xCA3E0000ull + static_cast<uint64_t>(scene_id));
  for (int attempt = 0; attempt < 100; ++attempt) {
    const DepthCamera cam(draw_camera_pose(c, rng));
    bool inside = true;
    for (const auto& o : objects)
      for (double z : {double(o.z_base), double(o.z_base + o.height)}) {
        double u = 0, v = 0, depth = 0;
        const bool front = cam.project({o.x, o.y, z}, u, v, depth);
        inside = inside && front && u >= 3 && v >= 3 && u <= cam.size() - 3 && v <= cam.size() - 3;
      }
    if (inside) return cam;
  }
  return fixed;
}

}  // namespace

// One episode: scene `index / per_scene()` (its own random stream, shared by the
// episodes of the scene), object and grasp type from the index; the reach,
// the samples, then the labels and the depth frames.
data::Episode simulate_grasp_episode(const GraspConfig& cfg, const DepthCamera& cam, uint64_t seed, int64_t index) {
  const auto& op = cfg.op;
  const int K = cfg.scene.num_objects;
  const int64_t scene_id = index / cfg.per_scene();
  const int target = static_cast<int>((index / 2) % K);
  const bool side = index % 2 == 1;
  Rng scene_rng(seed, 0x5CE0E000ull + static_cast<uint64_t>(scene_id));
  Rng rng(seed, 2000003ull + static_cast<uint64_t>(index));

  data::Episode ep;
  char name[32];
  std::snprintf(name, sizeof name, "ep_%06lld", static_cast<long long>(index));
  ep.name = name;
  ep.target = target;
  ep.initial_target = target;
  ep.group = "obj" + std::to_string(target) + (side ? "_side" : "_top");
  ep.scene.objects = draw_objects(cfg.scene, scene_rng);
  const V3 origin{op.sensor_origin[0], op.sensor_origin[1], op.sensor_origin[2]};
  const GraspPlan plan = plan_grasp(op, cfg.sensor, ep.scene.objects[target], side, origin, rng);
  const double t_contact = run_grasp_reach(cfg, plan, origin, rng, ep);
  label_and_render(scene_camera(cfg.camera, cam, ep.scene.objects, seed, scene_id), plan, t_contact, side, target, seed,
                   index, ep);
  ep.scene.start = {float(plan.start.x), float(plan.start.y), float(plan.start.z)};
  ep.scene.goal = ep.scene.start;  // no place goal in this scenario (the schema requires the dataset)
  data::derive_grab_labels(ep);
  return ep;
}

}  // namespace teleintent::sim
