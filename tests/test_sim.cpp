// Physics of the simulated pick-and-place operator (BRIEF §3), checked on the
// thesis-sized default dataset and on controlled variants.
#include <catch2/catch.hpp>

#include <cmath>
#include <map>
#include <set>

#include "teleintent/core/stats.h"
#include "teleintent/data/h5_store.h"
#include "teleintent/core/error.h"
#include "teleintent/sim/operator_style.h"
#include "teleintent/sim/simulate.h"
#include "test_util.h"

using namespace teleintent;
using testutil::TempDir;

namespace {

const sim::PickPlaceDataset& default_dataset() {
  static const sim::PickPlaceDataset ds = sim::simulate_pick_place(sim::PickPlaceConfig{}, 1, 2);
  return ds;
}

double xy_dist(const data::Vec3& p, double x, double y) { return std::hypot(p[0] - x, p[1] - y); }

// Speed peak time (fraction of the planned duration) and peak/mean of the first reach.
std::pair<double, double> reach_profile(const data::Episode& ep, const sim::PickPlaceTruth& tr, int smooth) {
  std::vector<double> t, v;
  for (int64_t k = 0; k + 1 < ep.num_samples() && ep.time[k] < tr.reach_planned_s; ++k) {
    const double dt = ep.time[k + 1] - ep.time[k];
    t.push_back(ep.time[k]);
    v.push_back(xy_dist(ep.effector_position[k + 1], ep.effector_position[k][0], ep.effector_position[k][1]) / dt);
  }
  double best = 0, best_t = 0;
  for (size_t i = smooth; i + smooth < v.size(); ++i) {
    double s = 0;
    for (int j = -smooth; j <= smooth; ++j) s += v[i + j];
    s /= 2 * smooth + 1;
    if (s > best) best = s, best_t = t[i];
  }
  return {best_t / tr.reach_planned_s, best / (tr.reach_path_length / tr.reach_planned_s)};
}

}  // namespace

TEST_CASE("the default dataset is thesis-sized with all five trajectory groups", "[sim]") {
  const auto& ds = default_dataset().dataset;
  REQUIRE(ds.episodes.size() == 467);
  int64_t samples = 0;
  std::map<std::string, int> groups;
  for (const auto& e : ds.episodes) {
    samples += e.num_samples();
    groups[e.group]++;
  }
  CHECK(samples > 95000);  // thesis: 113 790
  CHECK(samples < 135000);
  for (const char* g : sim::kGroups) CHECK(groups[g] >= 10);
  CHECK(groups.size() == 5);
  // Splits: by episode, disjoint, covering, stratified 5 x 10 test set.
  std::set<std::string> all;
  for (const auto* s : {&ds.splits.train, &ds.splits.val, &ds.splits.test}) all.insert(s->begin(), s->end());
  CHECK(all.size() == ds.episodes.size());
  CHECK(ds.splits.test.size() == 50);
  std::map<std::string, int> test_groups;
  for (const auto& e : ds.episodes)
    if (std::find(ds.splits.test.begin(), ds.splits.test.end(), e.name) != ds.splits.test.end()) test_groups[e.group]++;
  for (const char* g : sim::kGroups) CHECK(test_groups[g] == 10);
  CHECK(ds.splits.val.size() == Approx(0.15 * 417).margin(1));
}

TEST_CASE("undisturbed reaches peak early with peak/mean near 1.8", "[sim]") {
  const auto& d = default_dataset();
  std::vector<double> peaks, ratios;
  for (size_t i = 0; i < d.dataset.episodes.size(); ++i) {
    const auto& ep = d.dataset.episodes[i];
    const auto& tr = d.truth[i];
    if (ep.group != "direct" || tr.hesitated || tr.switched || tr.via_points || tr.corrections ||
        tr.dropout_samples_in_reach)
      continue;
    const auto [p, r] = reach_profile(ep, tr, 2);
    peaks.push_back(p);
    ratios.push_back(r);
  }
  REQUIRE(peaks.size() >= 15);
  CHECK(stats::median(peaks) >= 0.33);
  CHECK(stats::median(peaks) <= 0.45);
  CHECK(stats::median(ratios) == Approx(1.8).margin(0.12));
}

TEST_CASE("without noise or disturbances the reach is exactly the warped minimum-jerk profile", "[sim]") {
  sim::PickPlaceConfig cfg;
  cfg.episodes = 8;
  cfg.scene.obstacles_min = cfg.scene.obstacles_max = 0;
  cfg.op.noise_signal = cfg.op.noise_const_m = 0;
  cfg.op.hesitation_prob = cfg.op.switch_hazard = 0;
  cfg.sensor = {};
  cfg.sensor.bias_sd_m = cfg.sensor.noise_base_m = cfg.sensor.velocity_noise_mps = 0;
  cfg.sensor.angle_noise_deg = cfg.sensor.p_loss = cfg.sensor.period_jitter_s = 0;
  const auto d = sim::simulate_pick_place(cfg, 3, 1);
  for (size_t i = 0; i < d.dataset.episodes.size(); ++i) {
    const auto [p, r] = reach_profile(d.dataset.episodes[i], d.truth[i], 0);
    CHECK(p == Approx(0.386).margin(0.02));
    CHECK(r == Approx(1.80).margin(0.03));
    CHECK(d.truth[i].corrections == 0);
  }
}

TEST_CASE("every reach ends at the grasped object and carries to the goal", "[sim]") {
  const auto& ds = default_dataset().dataset;
  int far = 0;
  for (const auto& ep : ds.episodes) {
    REQUIRE(ep.grab_step > 0);
    REQUIRE(ep.release_step > ep.grab_step);
    const auto& o = ep.scene.objects[ep.target];
    const double d = xy_dist(ep.effector_position[ep.grab_step], o.x, o.y);
    CHECK(d < 2.0 * o.radius);
    far += d > o.radius;
    const double g = xy_dist(ep.effector_position[ep.release_step], ep.scene.goal[0], ep.scene.goal[1]);
    CHECK(g < 0.06);
  }
  CHECK(far < 0.02 * ds.episodes.size());
}

TEST_CASE("obstacles are never penetrated", "[sim]") {
  const auto& ds = default_dataset().dataset;
  const double rg = sim::SceneConfig{}.gripper_radius;
  double worst = 1e9;
  for (const auto& ep : ds.episodes)
    for (const auto& p : ep.effector_position)
      for (const auto& o : ep.scene.obstacles) worst = std::min(worst, xy_dist(p, o.x, o.y) - (o.radius + rg));
  CHECK(worst > 0.0);
}

TEST_CASE("sensor noise statistics match the configuration", "[sim]") {
  const auto& d = default_dataset();
  const sim::SensorConfig se;
  std::vector<double> z, angles2, biases;
  for (size_t i = 0; i < d.dataset.episodes.size(); ++i) {
    const auto& ep = d.dataset.episodes[i];
    const auto& tr = d.truth[i];
    biases.push_back(tr.session_bias[0]);
    for (int64_t k = 0; k < ep.num_samples(); ++k) {
      if (!ep.hand_tracked[k]) continue;
      const double h = tr.hand_position[k][1];
      const double sigma = se.noise_base_m * (1 + std::max(0.0, h - se.noise_height_ref_m) / se.noise_height_scale_m);
      for (int a = 0; a < 3; ++a) z.push_back((ep.hand_position[k][a] - tr.hand_position[k][a] - tr.session_bias[a]) / sigma);
      double dot = 0;
      for (int a = 0; a < 3; ++a) dot += ep.hand_palm_normal[k][a] * tr.hand_normal[k][a];
      const double ang = std::acos(std::clamp(dot, -1.0, 1.0));
      angles2.push_back(ang * ang);
    }
  }
  CHECK(stats::mean(z) == Approx(0).margin(0.02));
  CHECK(stats::stddev(z) == Approx(1.0).margin(0.03));  // float32 storage adds a little
  const double rms_deg = std::sqrt(stats::mean(angles2)) * 180 / M_PI;
  CHECK(rms_deg == Approx(se.angle_noise_deg).epsilon(0.05));
  CHECK(stats::stddev(biases) == Approx(se.bias_sd_m).epsilon(0.15));
  // Sample period 1/60 s +- 2 ms.
  const auto& ep = d.dataset.episodes[0];
  for (int64_t k = 1; k < ep.num_samples(); ++k) {
    const double dt = ep.time[k] - ep.time[k - 1];
    CHECK(dt >= 1.0 / 60 - 0.002 - 1e-12);
    CHECK(dt <= 1.0 / 60 + 0.002 + 1e-12);
  }
}

TEST_CASE("tracking dropouts occur at the configured rate and gap length", "[sim]") {
  for (double p_loss : {0.003, 0.02}) {
    sim::PickPlaceConfig cfg;
    cfg.sensor.p_loss = p_loss;
    const auto d = sim::simulate_pick_place(cfg, 7, 2);
    int64_t lost = 0, total = 0, gaps = 0;
    for (const auto& ep : d.dataset.episodes) {
      CHECK(ep.hand_tracked[0] == 1);
      for (int64_t k = 0; k < ep.num_samples(); ++k) {
        total++;
        if (!ep.hand_tracked[k]) {
          lost++;
          gaps += ep.hand_tracked[k - 1] == 1;
          // a lost row repeats the last tracked values
          CHECK(ep.hand_position[k] == ep.hand_position[k - 1]);
        }
      }
    }
    const double q = 1.0 / cfg.sensor.mean_gap_frames;
    INFO("p_loss " << p_loss);
    CHECK(double(lost) / total == Approx(p_loss / (p_loss + q)).epsilon(0.2));
    CHECK(double(lost) / gaps == Approx(cfg.sensor.mean_gap_frames).epsilon(0.15));
  }
}

TEST_CASE("goal switches are stored and end at a different object", "[sim]") {
  const auto& ds = default_dataset().dataset;
  int switches = 0;
  for (const auto& ep : ds.episodes) {
    if (ep.switch_step < 0) {
      CHECK(ep.initial_target == ep.target);
      continue;
    }
    ++switches;
    CHECK(ep.group == "goal_switch");
    CHECK(ep.initial_target != ep.target);
    CHECK(ep.switch_step < ep.grab_step);
  }
  // hazard 0.15/s over the first 60 % of ~1.5-2.5 s reaches
  CHECK(switches > 0.08 * ds.episodes.size());
  CHECK(switches < 0.35 * ds.episodes.size());
}

TEST_CASE("hand start and relative position differ across episodes", "[sim]") {
  const auto& ds = default_dataset().dataset;
  std::vector<double> x0, h0;
  for (const auto& ep : ds.episodes) {
    x0.push_back(ep.hand_position[0][0]);
    h0.push_back(ep.hand_position[0][1]);
  }
  CHECK(stats::quantile(x0, 0.0) < -0.06);
  CHECK(stats::quantile(x0, 1.0) > 0.06);
  CHECK(stats::quantile(h0, 0.0) < 0.17);
  CHECK(stats::quantile(h0, 1.0) > 0.28);
}

TEST_CASE("the same seed gives byte-identical files for any thread count", "[sim]") {
  TempDir t;
  sim::PickPlaceConfig cfg;
  cfg.episodes = 40;
  cfg.splits.test_per_group = 2;
  data::write_dataset(t / "a.h5", sim::simulate_pick_place(cfg, 9, 1).dataset);
  data::write_dataset(t / "b.h5", sim::simulate_pick_place(cfg, 9, 3).dataset);
  data::write_dataset(t / "c.h5", sim::simulate_pick_place(cfg, 10, 2).dataset);
  const auto a = testutil::read_file(t / "a.h5");
  CHECK(a == testutil::read_file(t / "b.h5"));
  CHECK(a != testutil::read_file(t / "c.h5"));
}


namespace {

// Documented statistics of an operator style (docs/simulator.md, Operator
// styles), each a median over episodes of the reach (start until grab >= 0.5).
struct StyleStats {
  double mean_speed = 0;   // m/s, effector path length / reach time
  double pause_share = 0;  // mean over episodes: fraction of the reach slower than 5 cm/s, from the first motion until 5 cm from the target
  double curvature = 0;    // effector path length / straight start-object distance
  double jitter = 0;       // mm, mean |second difference| of the effector position
  double onset = 0;        // s, first time the effector is 1 cm from its start
  double start_spread = 0; // m, largest |measured hand start x| over the episodes (bias and noise included)
};

StyleStats style_stats(const std::string& style) {
  sim::PickPlaceConfig cfg;
  cfg.episodes = 60;
  cfg.splits.test_per_group = 2;
  cfg.op.style = style;
  const auto ds = sim::simulate_pick_place(cfg, 5, 2).dataset;
  std::vector<double> speed, pause, curv, jit, onset;
  StyleStats s;
  for (const auto& ep : ds.episodes) {
    const int64_t n = ep.grab_step;
    REQUIRE(n > 10);
    const auto& p = ep.effector_position;
    const auto& o = ep.scene.objects[ep.target];
    double len = 0, slow = 0, moving = 0, j = 0, t_on = -1;
    for (int64_t k = 1; k < n; ++k) {
      const double d = xy_dist(p[k], p[k - 1][0], p[k - 1][1]);
      len += d;
      if (t_on < 0 && xy_dist(p[k], p[0][0], p[0][1]) > 0.01) t_on = ep.time[k];
      if (t_on >= 0 && xy_dist(p[k], o.x, o.y) > 0.05) {
        moving += 1;
        slow += d / (ep.time[k] - ep.time[k - 1]) < 0.05;
      }
      if (k + 1 < n) j += std::hypot(p[k + 1][0] - 2 * p[k][0] + p[k - 1][0], p[k + 1][1] - 2 * p[k][1] + p[k - 1][1]);
    }
    speed.push_back(len / ep.time[n - 1]);
    pause.push_back(moving > 0 ? slow / moving : 0);
    if (ep.switch_step < 0) curv.push_back(len / xy_dist(p[0], o.x, o.y));
    jit.push_back(1000 * j / (n - 2));
    onset.push_back(t_on);
    s.start_spread = std::max(s.start_spread, double(std::abs(ep.hand_position[0][0])));
    CHECK(ep.operator_style == (style == "default" ? "" : style));
  }
  s.mean_speed = stats::quantile(speed, 0.5);
  s.pause_share = stats::mean(pause);  // mean: pauses happen in the episodes that pass an obstacle
  s.curvature = stats::quantile(curv, 0.5);
  s.jitter = stats::quantile(jit, 0.5);
  s.onset = stats::quantile(onset, 0.5);
  return s;
}

}  // namespace

TEST_CASE("operator styles differ from the default operator in their documented statistics", "[sim][styles]") {
  std::map<std::string, StyleStats> st;
  for (const auto& name : sim::operator_styles()) {
    st[name] = style_stats(name);
    const auto& s = st[name];
    WARN(name << ": speed " << s.mean_speed << " pause " << s.pause_share << " curvature " << s.curvature << " jitter "
              << s.jitter << " onset " << s.onset << " spread " << s.start_spread);
  }
  const auto& d = st["default"];
  CHECK(st["fast"].mean_speed > 1.3 * d.mean_speed);
  CHECK(st["cautious"].mean_speed < d.mean_speed / 1.3);
  CHECK(st["cautious"].pause_share > d.pause_share + 0.05);
  CHECK(st["curved"].curvature > d.curvature + 0.03);
  CHECK(st["tremor"].jitter > 2 * d.jitter);
  CHECK(st["delayed"].onset > d.onset + 0.25);
  CHECK(st["drift"].start_spread > 0.12);
  CHECK(d.start_spread < 0.1);
}

TEST_CASE("style mixed draws a recorded style per episode, identical to that style's own episode", "[sim][styles]") {
  TempDir t;
  sim::PickPlaceConfig cfg;
  cfg.episodes = 30;
  cfg.splits.test_per_group = 2;
  cfg.op.style = "mixed";
  const auto mixed = sim::simulate_pick_place(cfg, 4, 1).dataset;
  data::write_dataset(t / "a.h5", mixed);
  data::write_dataset(t / "b.h5", sim::simulate_pick_place(cfg, 4, 3).dataset);
  CHECK(testutil::read_file(t / "a.h5") == testutil::read_file(t / "b.h5"));
  const auto back = data::read_dataset(t / "a.h5");
  std::set<std::string> seen;
  for (size_t i = 0; i < mixed.episodes.size(); ++i) {
    const auto& ep = mixed.episodes[i];
    seen.insert(ep.operator_style);
    CHECK(back.episodes[i].operator_style == ep.operator_style);
    sim::PickPlaceConfig one = cfg;
    one.op.style = ep.operator_style;
    const auto alone = sim::simulate_pick_place_episode(one, 4, static_cast<int64_t>(i)).episode;
    CHECK(alone.hand_position == ep.hand_position);
  }
  CHECK(seen.size() >= 5);
  cfg.op.styles = {"fast"};
  for (const auto& ep : sim::simulate_pick_place(cfg, 4, 2).dataset.episodes) CHECK(ep.operator_style == "fast");
  CHECK_THROWS_AS(sim::apply_operator_style(cfg.op, "mixed"), ConfigError);
}
