// Scenario B: the depth camera and the grasping operator (BRIEF §3).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <map>

#include "teleintent/core/config.h"
#include "teleintent/core/stats.h"
#include "teleintent/data/h5_store.h"
#include "teleintent/sim/simulate.h"
#include "test_util.h"

using namespace teleintent;
using testutil::TempDir;

namespace {
sim::GraspConfig small_cfg(int scenes = 10) {
  sim::GraspConfig c;
  c.scenes = scenes;
  c.splits.test_scenes = 5;
  c.splits.val_scenes = 1;
  return c;
}
const data::Dataset& small() {
  static const data::Dataset ds = sim::simulate_grasp(small_cfg(), 3, 2);
  return ds;
}
double angle(const data::Vec3& a, const data::Vec3& b) {
  const double d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const double na = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]), nb = std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
  return std::acos(std::clamp(d / (na * nb), -1.0, 1.0));
}
}  // namespace

TEST_CASE("the camera sees the table at its analytic depth", "[grasp]") {
  sim::CameraConfig c;
  c.noise_base_mm = c.noise_quad_mm = c.noise_grazing_mm = 0;
  c.lateral_jitter_px = 0;
  c.hand_radius = 0;
  const sim::DepthCamera cam(c);
  const auto s = cam.render_static({}, {});
  std::vector<uint16_t> f(100 * 100);
  Rng rng(1);
  cam.render_frame(s, {0, 0, 0}, rng, f.data());
  // The stored pixel at the principal point looks along the optical axis to the table.
  const double dx = c.look_at[0] - c.position[0], dy = c.look_at[1] - c.position[1], dz = c.look_at[2] - c.position[2];
  const double n = std::sqrt(dx * dx + dy * dy + dz * dz);
  const double t_axis = -c.position[2] / (dz / n);  // distance along the axis to z = 0
  const auto& K = cam.K();
  CHECK(K[2] == Approx(50.0));
  CHECK(K[5] == Approx(50.0));
  CHECK(K[0] == Approx(640 / (2 * std::tan(1.047 / 2)) / 3.6).epsilon(1e-5));
  // pixels (49, 49), (49, 50), (50, 49), (50, 50) surround the axis
  const double mean = (f[49 * 100 + 49] + f[49 * 100 + 50] + f[50 * 100 + 49] + f[50 * 100 + 50]) / 4.0;
  CHECK(mean == Approx(1000 * t_axis).margin(8.0));
  double u, v, z;
  REQUIRE(cam.project({c.look_at[0], c.look_at[1], c.look_at[2]}, u, v, z));
  CHECK(u == Approx(50.0).margin(1e-3));
  CHECK(v == Approx(50.0).margin(1e-3));
  // grazing returns are invalid
  sim::CameraConfig g = c;
  g.max_incidence_deg = 10;
  const sim::DepthCamera steep(g);
  const auto s2 = steep.render_static({}, {});
  steep.render_frame(s2, {0, 0, 0}, rng, f.data());
  CHECK(std::count(f.begin(), f.end(), uint16_t(0)) > 9000);
}

TEST_CASE("depth noise follows sigma_z = 1.2 mm + 1.9 mm (z - 0.4)^2", "[grasp]") {
  sim::CameraConfig c;
  c.lateral_jitter_px = 0;
  c.hand_radius = 0;
  c.noise_grazing_mm = 0;
  sim::CameraConfig clean = c;
  clean.noise_base_mm = clean.noise_quad_mm = 0;
  const sim::DepthCamera cam(c), ref(clean);
  const auto s = cam.render_static({}, {});
  std::vector<uint16_t> f(100 * 100), r(100 * 100);
  Rng rng(2), rng2(2);
  ref.render_frame(ref.render_static({}, {}), {0, 0, 0}, rng2, r.data());
  std::vector<double> z;
  for (int rep = 0; rep < 20; ++rep) {
    cam.render_frame(s, {0, 0, 0}, rng, f.data());
    for (int i = 0; i < 10000; i += 7) {
      if (!f[i] || !r[i]) continue;
      const double zz = r[i] / 1000.0;
      const double sigma = 1.2 + 1.9 * (zz - 0.4) * (zz - 0.4);
      z.push_back((f[i] - r[i]) / sigma);
    }
  }
  CHECK(stats::stddev(z) == Approx(1.0).margin(0.08));  // rounding to mm adds a little
  CHECK(stats::mean(z) == Approx(0.0).margin(0.05));
}

TEST_CASE("the grasp dataset: 8 balanced categories, test = 5 per (object, grasp type)", "[grasp]") {
  const auto& ds = small();
  REQUIRE(ds.episodes.size() == 80);
  std::map<std::string, int> all, test;
  for (const auto& e : ds.episodes) all[e.group]++;
  for (const auto& n : ds.splits.test) test[ds.episodes[std::stoi(n.substr(3))].group]++;
  CHECK(all.size() == 8);
  for (const auto& [g, c] : all) CHECK(c == 10);
  for (const auto& [g, c] : test) CHECK(c == 5);
  CHECK(ds.splits.test.size() == 40);
  // the file validates and round-trips
  TempDir t;
  data::write_dataset(t / "g.h5", ds, {4, 2});
  const auto back = data::read_dataset(t / "g.h5");
  CHECK(back.episodes[3].grasp.depth == ds.episodes[3].grasp.depth);
  CHECK(back.episodes[3].grasp.mask == ds.episodes[3].grasp.mask);
}

TEST_CASE("one episode per scene: every episode its own scene, the test split still balanced", "[grasp]") {
  auto c = small_cfg(24);
  c.episodes_per_scene = 1;
  c.splits.test_scenes = 8;
  c.splits.val_scenes = 4;
  const auto ds = sim::simulate_grasp(c, 3, 2);
  REQUIRE(ds.episodes.size() == 24);
  std::map<std::string, int> all, test;
  for (const auto& e : ds.episodes) all[e.group]++;
  for (const auto& n : ds.splits.test) test[ds.episodes[std::stoi(n.substr(3))].group]++;
  for (const auto& [g, n] : all) CHECK(n == 3);  // the (object, grasp type) pairs cycle over the scenes
  CHECK(test.size() == 8);                       // one test scene per pair
  for (const auto& [g, n] : test) CHECK(n == 1);
  CHECK(ds.splits.val.size() == 4);
  CHECK(ds.splits.train.size() == 12);
  // consecutive episodes are other scenes; episode 0 is the default file's episode 0
  CHECK(ds.episodes[0].scene.objects[0].x != ds.episodes[1].scene.objects[0].x);
  CHECK(small().episodes[0].scene.objects[1].x == ds.episodes[0].scene.objects[1].x);
  CHECK(small().episodes[0].hand_position == ds.episodes[0].hand_position);
  CHECK_THROWS_WITH(config::resolve<sim::GraspConfig>(YAML::Load("episodes_per_scene: 9")),
                    Catch::Contains("episodes_per_scene"));  // more than the 4 x 2 pairs
}

TEST_CASE("top and side contacts, palm normals and labels follow the operator model", "[grasp]") {
  const auto& ds = small();
  const sim::DepthCamera cam(sim::CameraConfig{});
  for (const auto& e : ds.episodes) {
    const auto& g = e.grasp;
    const auto& o = e.scene.objects[e.target];
    const bool side = g.grasp_type == "side";
    CHECK(g.segment == 2 * e.target + (side ? 1 : 0));
    const double rxy = std::hypot(g.contact_point[0] - o.x, g.contact_point[1] - o.y);
    if (side) {
      CHECK(rxy == Approx(o.radius).margin(1e-5));
      CHECK(g.contact_point[2] >= o.z_base + 0.3 * o.height - 1e-5);
      CHECK(g.contact_point[2] <= o.z_base + 0.7 * o.height + 1e-5);
      CHECK(std::abs(g.contact_palm_normal[2]) < 1e-6);  // horizontal
      const double toward = (o.x - g.contact_point[0]) * g.contact_palm_normal[0] + (o.y - g.contact_point[1]) * g.contact_palm_normal[1];
      CHECK(toward > 0.99 * o.radius);  // toward the axis
    } else {
      CHECK(rxy <= o.radius);
      CHECK(g.contact_point[2] == Approx(o.z_base + o.height));
      CHECK(angle(g.contact_palm_normal, {0, 0, -1}) < 12 * M_PI / 180);
      // the camera sees a top contact on the object
      const int u = int(g.contact_pixel[0]), v = int(g.contact_pixel[1]);
      REQUIRE(u >= 0);
      REQUIRE(u < 100);
      REQUIRE(v >= 0);
      REQUIRE(v < 100);
      CHECK(g.mask[size_t(g.contact_step) * 10000 + v * 100 + u] == 1);
    }
    double pu, pv, pz;
    REQUIRE(cam.project({g.contact_point[0], g.contact_point[1], g.contact_point[2]}, pu, pv, pz));
    CHECK(pu == Approx(g.contact_pixel[0]).margin(1e-3));
    // grab ramps from 0.75 T to contact; the hand holds 0.2-0.5 s, then the episode ends
    const double tc = e.time[g.contact_step];
    for (int64_t k = 0; k < e.num_samples(); ++k) {
      if (e.time[k] < 0.7 * tc && e.hand_tracked[k]) CHECK(e.hand_grab[k] < 0.15);
    }
    CHECK(e.hand_grab[g.contact_step] > 0.85);
    const double hold = e.time.back() - tc;
    CHECK(hold >= 0.2 - 0.02);
    CHECK(hold <= 0.5 + 0.02);
    // orientation converged by 0.75 T: the reported normal (sensor frame) matches the contact normal
    const data::Vec3 n_sensor{g.contact_palm_normal[0], g.contact_palm_normal[2], -g.contact_palm_normal[1]};
    const int64_t k75 = std::min<int64_t>(g.contact_step, int64_t(std::ceil(0.8 * g.contact_step)));
    CHECK(angle(e.hand_palm_normal[k75], n_sensor) < 12 * M_PI / 180);
    CHECK(angle(e.hand_palm_normal[0], n_sensor) > (side ? 45 * M_PI / 180 : -1.0));
  }
}

TEST_CASE("the hand appears in the depth frames at the displayed palm", "[grasp]") {
  const auto& e = small().episodes[0];
  const sim::DepthCamera cam(sim::CameraConfig{});
  int seen = 0, tested = 0;
  for (int64_t k = 0; k < e.num_samples(); k += 10) {
    const auto& p = e.effector_position[k];
    double u, v, z;
    if (!cam.project({p[0], p[1], p[2]}, u, v, z) || u < 2 || v < 2 || u > 98 || v > 98) continue;
    ++tested;
    const uint16_t d = e.grasp.depth[size_t(k) * 10000 + int(v) * 100 + int(u)];
    // the sphere's front is about one radius nearer than its centre
    if (std::abs(d - 1000 * (z - 0.035)) < 20) ++seen;
  }
  REQUIRE(tested > 3);
  CHECK(seen >= tested - 1);
}

TEST_CASE("grasp files are identical for any thread count", "[grasp]") {
  TempDir t;
  const auto cfg = small_cfg(3);
  auto c = cfg;
  c.splits.test_scenes = 1;
  data::write_dataset(t / "a.h5", sim::simulate_grasp(c, 8, 1), {4, 1});
  data::write_dataset(t / "b.h5", sim::simulate_grasp(c, 8, 2), {4, 2});
  CHECK(testutil::read_file(t / "a.h5") == testutil::read_file(t / "b.h5"));
}

TEST_CASE("a camera pose drawn per scene orbits look_at within its ranges and keeps the objects in view", "[grasp]") {
  sim::CameraConfig fixed;
  Rng none(5, 1);
  const auto same = sim::draw_camera_pose(fixed, none);
  CHECK(same.position == fixed.position);
  CHECK(none.uniform() == Rng(5, 1).uniform());  // nothing drawn without the orbit keys
  sim::CameraConfig c;
  c.orbit_azimuth_deg = 90, c.orbit_elevation_deg = 20, c.orbit_distance = 0.15, c.look_at_jitter = 0.03;
  const double ox = c.position[0] - c.look_at[0], oy = c.position[1] - c.look_at[1], oz = c.position[2] - c.look_at[2];
  const double d0 = std::sqrt(ox * ox + oy * oy + oz * oz), el0 = std::atan2(oz, std::hypot(ox, oy)) * 180 / M_PI;
  const double az0 = std::atan2(oy, ox) * 180 / M_PI;
  Rng rng(7, 2);
  double az_lo = 1e9, az_hi = -1e9;
  for (int i = 0; i < 300; ++i) {
    const auto p = sim::draw_camera_pose(c, rng);
    CHECK_FALSE(p.randomized());
    CHECK(std::abs(p.look_at[0] - c.look_at[0]) <= 0.03);
    CHECK(std::abs(p.look_at[1] - c.look_at[1]) <= 0.03);
    CHECK(p.look_at[2] == c.look_at[2]);
    const double dx = p.position[0] - p.look_at[0], dy = p.position[1] - p.look_at[1], dz = p.position[2] - p.look_at[2];
    const double d = std::sqrt(dx * dx + dy * dy + dz * dz);
    CHECK(d >= 0.85 * d0 - 1e-9);
    CHECK(d <= 1.15 * d0 + 1e-9);
    CHECK(std::abs(std::atan2(dz, std::hypot(dx, dy)) * 180 / M_PI - el0) <= 20 + 1e-9);
    double az = std::atan2(dy, dx) * 180 / M_PI - az0;
    az = std::remainder(az, 360.0);
    CHECK(std::abs(az) <= 90 + 1e-9);
    az_lo = std::min(az_lo, az), az_hi = std::max(az_hi, az);
  }
  CHECK(az_lo < -80);  // the draw covers the range
  CHECK(az_hi > 80);
  // in a file: one pose per scene, every object and contact pixel in view, and the
  // default file is untouched by the new keys
  auto cfg = small_cfg(4);
  cfg.splits.test_scenes = 1;
  cfg.camera = c;
  const auto ds = sim::simulate_grasp(cfg, 3, 2);
  const int per = cfg.per_scene();
  for (size_t i = 0; i < ds.episodes.size(); ++i) {
    const auto& g = ds.episodes[i].grasp;
    CHECK(g.T_world_cam == ds.episodes[i - i % per].grasp.T_world_cam);
    CHECK(g.contact_pixel[0] >= 0);
    CHECK(g.contact_pixel[0] <= g.width);
    CHECK(g.contact_pixel[1] >= 0);
    CHECK(g.contact_pixel[1] <= g.height);
    CHECK(std::count(g.mask.begin(), g.mask.end(), 1) > 0);
  }
  CHECK(ds.episodes[0].grasp.T_world_cam != ds.episodes[per].grasp.T_world_cam);
  CHECK(ds.episodes[0].scene.objects[2].x == small().episodes[0].scene.objects[2].x);  // the scene draw is unchanged
  CHECK(ds.episodes[0].grasp.T_world_cam != small().episodes[0].grasp.T_world_cam);
  CHECK_THROWS_WITH(config::resolve<sim::GraspConfig>(YAML::Load("camera: {orbit_azimuth_deg: 200}")),
                    Catch::Contains("orbit_azimuth_deg"));
}
