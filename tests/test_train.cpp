// The target-object pipeline: features, normalisation, windows, batches,
// shuffles, splits, the modules and checkpoint fallback.
#include <catch2/catch.hpp>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>
#include <sstream>
#include <torch/torch.h>

#include <cmath>
#include <filesystem>
#include <type_traits>
#include <set>
#include <sstream>

#include "teleintent/core/config.h"
#include "teleintent/data/mirror.h"
#include "teleintent/sim/simulate.h"
#include "teleintent/models/beta_gru.h"
#include "teleintent/models/beta_lstm.h"
#include "teleintent/models/fused_lstm.h"
#include "teleintent/train/beta_seq_task.h"
#include "teleintent/runs/checkpoint.h"
#include "test_util.h"

using namespace teleintent;
using testutil::TempDir;

namespace {
const data::Dataset& small() {
  static const data::Dataset ds = [] {
    sim::PickPlaceConfig cfg;
    cfg.episodes = 40;
    cfg.splits.test_per_group = 2;
    return sim::simulate_pick_place(cfg, 4, 2).dataset;
  }();
  return ds;
}
std::vector<const data::Episode*> all_eps() {
  std::vector<const data::Episode*> v;
  for (const auto& e : small().episodes) v.push_back(&e);
  return v;
}
}  // namespace

TEST_CASE("the thesis feature sets have 7 and 13 columns", "[train]") {
  data::FeatureSpec f;
  CHECK(f.dim(3) == 7);
  CHECK(f.columns(3) == std::vector<std::string>{"grab", "hand_velocity_x", "hand_velocity_y", "hand_velocity_z",
                                                 "hand_position_rel_x", "hand_position_rel_y", "hand_position_rel_z"});
  f.names.push_back("object_positions");
  CHECK(f.dim(3) == 13);
  f.axes = "xy";
  CHECK(f.dim(3) == 11);
  CHECK(f.columns(3)[1] == "hand_velocity_x");
  CHECK(f.columns(3)[2] == "hand_velocity_z");  // xy = the sensor's horizontal plane
  CHECK_THROWS_WITH(config::resolve<data::FeatureSpec>(YAML::Load("features: [grab, speed]")),
                    Catch::Contains("config key 'features'") && Catch::Contains("got 'speed'"));
}

TEST_CASE("feature rows: relative position starts at zero, absolute is the reported one", "[train]") {
  const auto& ep = small().episodes[0];
  data::FeatureSpec f;
  f.names = {"hand_position_rel", "hand_position_abs", "grab", "tracked", "object_positions"};
  std::vector<float> rows;
  data::extract_features(ep, f, rows);
  const int F = f.dim(3);
  REQUIRE(rows.size() == static_cast<size_t>(F * ep.num_samples()));
  CHECK(rows[0] == 0.f);
  CHECK(rows[3] == ep.hand_position[0][0]);
  const int64_t t = 50;
  CHECK(rows[t * F + 1] == Approx(ep.hand_position[t][1] - ep.hand_position[0][1]));
  CHECK(rows[t * F + 6] == ep.hand_grab[t]);
  CHECK(rows[t * F + 8] == ep.scene.objects[0].x);
}

TEST_CASE("line-frame features are the same for a rotated, shifted and scaled scene", "[train]") {
  const auto& ep = small().episodes[3];
  data::FeatureSpec f;
  f.names = {"effector_line", "effector_velocity_line", "objects_line"};
  REQUIRE(f.dim(3) == 2 + 2 + 9);
  CHECK(f.columns(3)[0] == "effector_line_u");
  std::vector<float> a, b;
  data::extract_features(ep, f, a);
  // the whole world turned by 0.7 rad, scaled by 1.5 and moved by (2, -1)
  const double c = std::cos(0.7), s = std::sin(0.7), k = 1.5;
  auto move = [&](auto& x, auto& y) {
    const double nx = k * (c * x - s * y) + 2.0, ny = k * (s * x + c * y) - 1.0;
    x = static_cast<std::remove_reference_t<decltype(x)>>(nx), y = static_cast<std::remove_reference_t<decltype(y)>>(ny);
  };
  data::Episode m = ep;
  for (auto& o : m.scene.objects) move(o.x, o.y);
  for (auto& e : m.scene.line) move(e[0], e[1]);
  for (auto& e : m.effector_position) move(e[0], e[1]);
  data::extract_features(m, f, b);
  REQUIRE(a.size() == b.size());
  for (size_t i = 0; i < a.size(); ++i) CHECK(a[i] == Approx(b[i]).margin(2e-4));
  // the values mean what they say: u of the line's far end is 1, an object's du is its u minus the effector's
  const int F = f.dim(3);
  const double dx = ep.scene.line[1][0] - ep.scene.line[0][0], dy = ep.scene.line[1][1] - ep.scene.line[0][1];
  const double u0 = ((ep.effector_position[0][0] - ep.scene.line[0][0]) * dx + (ep.effector_position[0][1] - ep.scene.line[0][1]) * dy) /
                    (dx * dx + dy * dy);
  CHECK(a[0] == Approx(u0).margin(1e-5));
  CHECK(a[2] == 0.f);  // no velocity at the first sample
  CHECK(a[3] == 0.f);
  const int64_t t = 40;
  const double dt = ep.time[t] - ep.time[t - 1];
  CHECK(a[t * F + 2] == Approx((a[t * F] - a[(t - 1) * F]) / dt).margin(1e-3));
  // a scene without an object line cannot give line features
  data::Episode noline = ep;
  noline.scene.has_line = false;
  std::vector<float> r;
  CHECK_THROWS_WITH(data::extract_features(noline, f, r), Catch::Contains("object line"));
}

TEST_CASE("an episode's mirror image: x negated, the line and objects renumbered, the effector on the operator's side", "[train]") {
  const auto& ep = small().episodes[5];
  const data::Episode m = data::mirror_x(ep);
  const int K = static_cast<int>(ep.scene.objects.size());
  REQUIRE(K == 3);
  CHECK(m.name == ep.name + "~mirror");
  CHECK(m.target == K - 1 - ep.target);
  // every x negated, nothing else; the line's ends swapped, the objects reversed
  CHECK(m.scene.objects[0].x == -ep.scene.objects[2].x);
  CHECK(m.scene.objects[0].y == ep.scene.objects[2].y);
  CHECK(m.scene.objects[1].x == -ep.scene.objects[1].x);
  CHECK(m.scene.line[0][0] == -ep.scene.line[1][0]);
  CHECK(m.scene.line[0][1] == ep.scene.line[1][1]);
  CHECK(m.scene.goal[0] == -ep.scene.goal[0]);
  CHECK(m.scene.goal[1] == ep.scene.goal[1]);
  CHECK(m.scene.start[0] == -ep.scene.start[0]);
  for (size_t i = 0; i < ep.scene.obstacles.size(); ++i) CHECK(m.scene.obstacles[i].x == -ep.scene.obstacles[i].x);
  const size_t t = 30;
  CHECK(m.hand_yaw[t] == -ep.hand_yaw[t]);
  CHECK(m.effector_yaw[t] == -ep.effector_yaw[t]);
  const std::vector<std::pair<data::Vec3, data::Vec3>> points{{m.hand_position[t], ep.hand_position[t]},
                                                               {m.hand_velocity[t], ep.hand_velocity[t]},
                                                               {m.hand_palm_normal[t], ep.hand_palm_normal[t]},
                                                               {m.effector_position[t], ep.effector_position[t]}};
  for (const auto& [a, b] : points) {
    CHECK(a[0] == -b[0]);
    CHECK(a[1] == b[1]);
    CHECK(a[2] == b[2]);
  }
  CHECK(m.hand_grab == ep.hand_grab);
  // the model's features: sensor vx negated; in the line frame u -> 1 - u (du -> -du), v kept,
  // objects in line order, so object j of the image is object K-1-j of the episode
  data::FeatureSpec f;
  f.names = {"grab", "hand_velocity", "effector_line", "effector_velocity_line", "objects_line"};
  const int F = f.dim(K);
  REQUIRE(F == 1 + 3 + 2 + 2 + 3 * K);
  std::vector<float> a, b;
  data::extract_features(ep, f, a);
  data::extract_features(m, f, b);
  REQUIRE(a.size() == b.size());
  auto expected = [&](const float* r, int j) -> double {
    if (j == 1 || j == 6) return -r[j];  // hand_velocity x, du
    if (j == 4) return 1.0 - r[j];       // u
    if (j >= 8) {
      const int k = (j - 8) / 3, c = (j - 8) % 3;
      const double v = r[8 + 3 * (K - 1 - k) + c];
      return c == 0 ? -v : v;  // u_k - u negated; v_k - v and the distance kept
    }
    return r[j];
  };
  const size_t T = a.size() / F;
  for (size_t s = 0; s < T; ++s)
    for (int j = 0; j < F; ++j) {
      INFO("sample " << s << " column " << f.columns(K)[j]);
      CHECK(b[s * F + j] == Approx(expected(&a[s * F], j)).margin(2e-4));
    }
  CHECK(b[5] < 0);  // the effector starts in front of the line, as in the episode
  // mirrored twice is the episode again
  const data::Episode mm = data::mirror_x(m);
  CHECK(mm.target == ep.target);
  CHECK(mm.effector_position[40] == ep.effector_position[40]);
  CHECK(mm.scene.line == ep.scene.line);
  CHECK(mm.scene.objects[0].x == ep.scene.objects[0].x);
  // with the mirror images: the normaliser's mean of u is 0.5, of vx and du 0, of v the episodes' own
  auto eps = runs::pick(small(), small().splits.train);
  const auto plain = runs::fit_normalizer(eps, f);
  const size_t n = eps.size();
  std::vector<data::Episode> storage;
  runs::add_mirror_images(eps, storage);
  REQUIRE(eps.size() == 2 * n);
  CHECK(eps[n]->name == eps[0]->name + "~mirror");
  const auto norm = runs::fit_normalizer(eps, f);
  CHECK(norm.mean[4] == Approx(0.5).margin(1e-5));
  CHECK(norm.mean[1] == Approx(0).margin(1e-5));
  CHECK(norm.mean[6] == Approx(0).margin(1e-4));
  CHECK(norm.mean[5] == Approx(plain.mean[5]).margin(1e-5));
  // a storage already in use is refused (its pointers would dangle)
  CHECK_THROWS_WITH(runs::add_mirror_images(eps, storage), Catch::Contains("must start empty"));
  // grasp episodes (images, contact labels) are not mirrored
  data::Episode g = ep;
  g.grasp.depth.assign(4, 1);
  CHECK_THROWS_WITH(data::mirror_x(g), Catch::Contains("pick_place"));
  data::Episode g2 = ep;
  g2.grasp.grasp_type = "top";
  CHECK_THROWS_WITH(data::mirror_x(g2), Catch::Contains("pick_place"));
}

TEST_CASE("model.input_noise perturbs the training batches only", "[train]") {
  const auto tr = runs::pick(small(), small().splits.train);
  runs::BetaSeqRunConfig cfg;
  cfg.data.lookback = 3;
  cfg.model.hidden = 8, cfg.model.dense1 = 8, cfg.model.dense2 = 4, cfg.model.dropout = 0.0;
  cfg.model.loss = "cell";
  const auto norm = runs::fit_normalizer(tr, cfg.data.features);
  const auto prep = runs::prepare_episodes(tr, cfg.data.features, norm, cfg.data.C, cfg.data.k_max);
  torch::manual_seed(3);
  auto model = runs::find_model_kind("beta_lstm", "test").build_sequence(cfg.model, norm.dim());
  auto noisy_cfg = cfg;
  noisy_cfg.model.input_noise = 0.5;
  train::BetaSeqTask plain(cfg, model, prep, prep, norm, {}, 3), noisy(noisy_cfg, model, prep, prep, norm, {}, 3);
  const auto windows = runs::make_windows(prep, "all");
  std::vector<int64_t> index(64);
  for (int64_t i = 0; i < 64; ++i) index[size_t(i)] = i * 7;
  const auto b = runs::make_window_batch(prep, windows, index.data(), 64, 3);
  model->eval();  // validation: no noise
  const double clean = plain.batch_loss(b).item<double>();
  CHECK(noisy.batch_loss(b).item<double>() == clean);
  CHECK(noisy.validation_total().sum == plain.validation_total().sum);
  model->train();  // training (no dropout here): only the noise changes the loss, a fresh draw each batch
  CHECK(plain.batch_loss(b).item<double>() == clean);
  const double n1 = noisy.batch_loss(b).item<double>(), n2 = noisy.batch_loss(b).item<double>();
  CHECK(n1 != clean);
  CHECK(n1 != n2);
  CHECK(std::isfinite(n1));
}

TEST_CASE("normalisation is fitted on the given episodes only", "[train]") {
  const auto& ds = small();
  const auto tr = runs::pick(ds, ds.splits.train);
  const auto norm = runs::fit_normalizer(tr, data::FeatureSpec{});
  const auto prep = runs::prepare_episodes(tr, data::FeatureSpec{}, norm, 1.0, 100.0);
  std::vector<double> s(7, 0), s2(7, 0);
  double n = 0;
  for (const auto& p : prep)
    for (int64_t t = 0; t < p.T; ++t, n += 1)
      for (int j = 0; j < 7; ++j) s[j] += p.x[t * 7 + j], s2[j] += p.x[t * 7 + j] * p.x[t * 7 + j];
  for (int j = 0; j < 7; ++j) {
    CHECK(s[j] / n == Approx(0).margin(1e-4));
    CHECK(std::sqrt(s2[j] / n) == Approx(1).margin(1e-3));
  }
  const auto other = runs::fit_normalizer(runs::pick(ds, ds.splits.test), data::FeatureSpec{});
  CHECK(other.mean[1] != norm.mean[1]);
  // data.normalize: false keeps the raw features (the identity of the same width)
  const auto raw = runs::fit_normalizer(tr, data::FeatureSpec{}, false);
  REQUIRE(raw.dim() == 7);
  const auto same = runs::prepare_episodes(tr, data::FeatureSpec{}, raw, 1.0, 100.0);
  std::vector<float> x;
  data::extract_features(*tr[0], data::FeatureSpec{}, x);
  CHECK(same[0].x == x);
}

TEST_CASE("Beta targets follow the distance to the target", "[train]") {
  const auto eps = all_eps();
  const auto norm = runs::fit_normalizer(eps, data::FeatureSpec{});
  const auto prep = runs::prepare_episodes(eps, data::FeatureSpec{}, norm, 1.0, 100.0);
  for (const auto& p : prep) {
    CHECK(p.m == Approx(p.u[p.target]));
    CHECK(p.cell_lo < p.m);
    CHECK(p.m < p.cell_hi);
    // at the grab the gripper is at the object: k hits k_max
    CHECK(p.alpha[p.reach_end] + p.beta[p.reach_end] > 30.0);
    CHECK(p.alpha[0] + p.beta[0] < 3.0);  // ~0.55 m away: k = 1/0.55 -> clamped to 2 + eps
  }
}

TEST_CASE("windows index episodes and repeat the first sample before the start", "[train]") {
  const auto eps = all_eps();
  const auto norm = runs::fit_normalizer(eps, data::FeatureSpec{});
  const auto prep = runs::prepare_episodes(eps, data::FeatureSpec{}, norm, 1.0, 100.0);
  const auto w = runs::make_windows(prep, "all");
  int64_t total = 0, reach = 0;
  for (const auto& p : prep) total += p.T, reach += p.reach_end;
  CHECK(static_cast<int64_t>(w.size()) == total);
  CHECK(static_cast<int64_t>(runs::make_windows(prep, "reach").size()) == reach);
  const int64_t idx[2] = {1, 40};  // episode 0, t = 1 and t = 40
  const auto b = runs::make_window_batch(prep, w, idx, 2, 7);
  CHECK(b.x.sizes() == torch::IntArrayRef({2, 7, 7}));
  const auto& e = prep[0];
  for (int j = 0; j < 5; ++j) CHECK(b.x[0][j][2].item<float>() == e.x[0 * 7 + 2]);  // padded with sample 0
  CHECK(b.x[0][5][2].item<float>() == e.x[0 * 7 + 2]);
  CHECK(b.x[0][6][2].item<float>() == e.x[1 * 7 + 2]);
  CHECK(b.x[1][6][4].item<float>() == e.x[40 * 7 + 4]);
  CHECK(b.x[1][0][4].item<float>() == e.x[34 * 7 + 4]);
  CHECK(b.alpha[1].item<float>() == e.alpha[40]);
  const int64_t eidx[2] = {0, 3};
  const auto s = runs::make_sequence_batch(prep, eidx, 2, "reach");
  CHECK(s.x.size(1) == std::max(prep[0].T, prep[3].T));
  CHECK(s.mask.sum().item<float>() == float(prep[0].reach_end + prep[3].reach_end));
}

TEST_CASE("the shuffle is a permutation seeded by (seed, epoch)", "[train]") {
  const auto a = runs::epoch_order(1000, 7, 1), b = runs::epoch_order(1000, 7, 1), c = runs::epoch_order(1000, 7, 2);
  CHECK(a == b);
  CHECK(a != c);
  CHECK(std::set<int64_t>(a.begin(), a.end()).size() == 1000);
}

TEST_CASE("the loader thread delivers batches in order and surfaces errors", "[train]") {
  train::Prefetcher<int64_t> p([](int64_t i) { return i * i; }, 50);
  for (int64_t i = 0; i < 50; ++i) CHECK(p.next() == i * i);
  train::Prefetcher<int64_t> bad([](int64_t i) -> int64_t { if (i == 3) throw std::runtime_error("boom"); return i; }, 10);
  for (int i = 0; i < 3; ++i) bad.next();
  CHECK_THROWS_WITH(bad.next(), "boom");
}

TEST_CASE("the LSTM never sees the blend split; splits come from the file", "[train]") {
  const auto& ds = small();
  const auto s = runs::make_target_splits(ds.splits, ds.episodes, 0.3, 1);
  std::set<std::string> lstm(s.lstm_train.begin(), s.lstm_train.end());
  for (const auto& n : s.blend) CHECK(!lstm.count(n));
  CHECK(s.lstm_train.size() + s.blend.size() == ds.splits.train.size());
  CHECK(s.test == ds.splits.test);
  CHECK_THROWS_WITH(runs::make_target_splits({}, ds.episodes, 0.3, 1), Catch::Contains("no /splits"));
}

TEST_CASE("folds partition the names; out-of-fold splits give the LSTM the whole train split", "[train]") {
  const auto& ds = small();
  const auto folds = runs::make_folds(ds.splits.train, 3, 9);
  std::set<std::string> seen;
  size_t n = 0;
  for (const auto& f : folds) {
    CHECK(f.size() >= ds.splits.train.size() / 3);
    seen.insert(f.begin(), f.end());
    n += f.size();
  }
  CHECK(n == ds.splits.train.size());
  CHECK(seen.size() == n);
  const auto s = runs::make_target_splits(ds.splits, ds.episodes, 0.3, 1, 3);
  CHECK(s.lstm_train.size() == ds.splits.train.size());
  CHECK(s.blend == s.lstm_train);
}

TEST_CASE("the modules have the thesis shapes", "[train]") {
  models::BetaLstm m(models::BetaLstmOptions(7));
  const auto y = m->forward(torch::randn({4, 7, 7}));
  CHECK(y.sizes() == torch::IntArrayRef({4, 7, 2}));
  CHECK(m->lstm->options.hidden_size() == 100);
  CHECK(m->fc1->options.out_features() == 50);
  CHECK(m->fc2->options.out_features() == 20);
  CHECK_THROWS_WITH(m->forward(torch::randn({4, 7, 5})), Catch::Contains("BetaLstm expects (batch, seq, 7)"));
  models::BlendedMlp b(models::BlendedMlpOptions(21, 3));
  CHECK(b->forward(torch::randn({5, 21})).sizes() == torch::IntArrayRef({5, 3}));
}

TEST_CASE("the Beta-GRU matches PyTorch and its three forwards agree", "[train]") {
  // Reference: torch 1.13 (python3-torch), GRU(3, 4) -> Linear(4, 5) -> ReLU -> Linear(5, 3) -> ReLU -> Linear(3, 2),
  // parameter i (in registration order) element j = 0.5 sin(0.37 j + i), x[k] = cos(0.5 k) for x (2, 4, 3).
  const float ref[] = {7.9802847e-01f, 7.3084563e-02f,  7.2972596e-01f, -1.5522931e-02f, 7.3258507e-01f, -2.4587248e-02f,
                       7.5142837e-01f, 2.3643166e-02f,  7.9883909e-01f, 7.3178306e-02f,  7.4981642e-01f, 2.0733975e-02f,
                       7.3437119e-01f, -2.3121551e-02f, 7.3960352e-01f, 2.3028776e-03f};
  auto m = std::make_shared<models::BetaGruImpl>(models::BetaGruOptions(3).hidden(4).dense1(5).dense2(3).dropout(0.3));
  m->eval();
  torch::NoGradGuard ng;
  int i = 0;
  for (auto& p : m->parameters()) {
    const auto v = torch::arange(p.numel(), torch::kFloat).mul(0.37).add(i++).sin().mul(0.5);
    p.copy_(v.reshape(p.sizes()));
  }
  CHECK(i == 10);
  const auto x = torch::arange(24, torch::kFloat).mul(0.5).cos().reshape({2, 4, 3});
  const auto y = m->forward(x);
  REQUIRE(y.sizes() == torch::IntArrayRef({2, 4, 2}));
  for (int k = 0; k < 16; ++k) CHECK(y.flatten()[k].item<float>() == Approx(ref[k]).margin(1e-6));
  // the last step alone, and step by step with the state carried (run time, look-back 0)
  CHECK(torch::allclose(m->forward_last(x), y.select(1, 3), 1e-6, 1e-6));
  std::vector<torch::Tensor> state;
  for (int t = 0; t < 4; ++t) CHECK(torch::allclose(m->forward_step(x.slice(0, 0, 1).slice(1, t, t + 1), state), y[0][t], 1e-6, 1e-6));
  CHECK_THROWS_WITH(m->forward(torch::randn({2, 4, 5})), Catch::Contains("BetaGru expects (batch, seq, 3)"));
  // the Beta-LSTM's step-by-step forward agrees with its sequence forward too
  models::BetaLstm l(models::BetaLstmOptions(3).hidden(4));
  l->eval();
  const auto yl = l->forward(x);
  state.clear();
  for (int t = 0; t < 4; ++t) CHECK(torch::allclose(l->forward_step(x.slice(0, 1, 2).slice(1, t, t + 1), state), yl[1][t], 1e-5, 1e-6));
}

TEST_CASE("model kinds come from one registry: sequence kinds build, other names are refused", "[train]") {
  CHECK(runs::model_kind_names(runs::ModelTask::kTargetSequence) == std::vector<std::string>{"beta_lstm", "beta_gru"});
  for (const auto& k : runs::model_kinds()) {
    INFO(k.name);
    CHECK(&runs::find_model_kind(k.name, "x") == &k);
    CHECK(static_cast<bool>(k.build_sequence) == (k.task == runs::ModelTask::kTargetSequence));
  }
  YAML::Node root = YAML::Load("model: {kind: beta_gru, hidden: 12}");
  const auto cfg = config::resolve<runs::BetaSeqRunConfig>(root);
  const auto net = runs::find_model_kind(cfg.model.kind, "x").build_sequence(cfg.model, 9);
  REQUIRE(std::dynamic_pointer_cast<models::BetaGruImpl>(net));
  CHECK(net->input_size() == 9);
  CHECK(std::dynamic_pointer_cast<models::BetaGruImpl>(net)->gru->options.hidden_size() == 12);
  CHECK_THROWS_WITH(config::resolve<runs::BetaSeqRunConfig>(YAML::Load("model: {kind: blended_mlp}")),
                    Catch::Contains("config key 'model.kind': expected one of beta_lstm|beta_gru, got 'blended_mlp'"));
  CHECK_THROWS_WITH(runs::find_model_kind("transformer", "config key 'model.kind'"),
                    Catch::Contains("expected one of beta_lstm|beta_gru|blended_mlp|conv_bilstm_ae|lstm_mdn"));
}

TEST_CASE("a corrupt latest checkpoint falls back to the previous one", "[train]") {
  TempDir t;
  const std::string p = t / "last.pt";
  auto write = [&](int64_t v) {
    runs::save_checkpoint(p, [&](torch::serialize::OutputArchive& ar) { ar.write("v", c10::IValue(v)); });
  };
  write(1);
  write(2);
  CHECK(std::filesystem::exists(runs::prev_path(p)));
  auto read = [&] {
    int64_t v = -1;
    runs::load_checkpoint(p, [&](torch::serialize::InputArchive& ar) {
      c10::IValue x;
      ar.read("v", x);
      v = x.toInt();
    });
    return v;
  };
  CHECK(read() == 2);
  testutil::write_file(p, "garbage, not a zip archive");
  {  // warns once per file, however often it is read, and uses last.prev.pt
    std::ostringstream log;
    auto sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(log);
    spdlog::default_logger()->sinks().push_back(sink);
    CHECK(read() == 1);
    CHECK(read() == 1);
    spdlog::default_logger()->sinks().pop_back();
    const std::string text = log.str();
    CHECK_THAT(text, Catch::Contains(p + " (corrupt: not a checkpoint archive") &&
                         Catch::Contains("using the previous checkpoint " + runs::prev_path(p) + " instead"));
    CHECK(text.find("using the previous") == text.rfind("using the previous"));
  }
  std::filesystem::remove(p);
  CHECK(read() == 1);
  std::filesystem::remove(runs::prev_path(p));
  CHECK_THROWS_WITH(read(), Catch::Contains("no loadable checkpoint"));
  // in words, not libtorch's reader internals: damaged, a folder
  testutil::write_file(p, "garbage, not a zip archive");
  CHECK_THROWS_WITH(read(), Catch::Contains(p + ": no loadable checkpoint (corrupt: not a checkpoint archive (truncated, "
                                                "damaged or another kind of file), and no usable") &&
                                !Catch::Contains("PytorchStreamReader"));
  std::filesystem::remove(p);
  std::filesystem::create_directories(p);
  CHECK_THROWS_WITH(read(), Catch::Contains(p + ": no loadable checkpoint (not a file (a folder or special file)"));
}

namespace {
// An archive as a reader sees it: serialised to bytes and loaded back.
void reload(torch::serialize::OutputArchive& out, torch::serialize::InputArchive& in) {
  std::ostringstream os;
  out.save_to(os);
  const std::string b = os.str();
  in.load_from(b.data(), b.size());
}
}  // namespace

TEST_CASE("a checkpoint carries a payload checksum; an edited one is refused, an old one without it loads", "[train]") {
  TempDir t;
  const std::string p = t / "best.pt";
  auto payload = [](torch::serialize::OutputArchive& ar, float w) {
    ar.write("kind", c10::IValue(std::string("beta_lstm")));
    torch::serialize::OutputArchive model;
    model.write("fc.weight", torch::full({2, 3}, w));
    ar.write("model", model);
  };
  runs::save_checkpoint(p, [&](torch::serialize::OutputArchive& ar) { payload(ar, 0.5f); });
  auto load = [&] { return runs::load_checkpoint(p, [](torch::serialize::InputArchive&) {}); };
  CHECK(load() == p);
  {  // the checksum covers nested tensors: the same checksum over another weight is refused
    torch::serialize::InputArchive good;
    good.load_from(p);
    c10::IValue sum;
    good.read("checksum", sum);
    CHECK(sum.toStringRef().size() == 16);
    torch::serialize::OutputArchive edited;
    payload(edited, 0.25f);
    edited.write("checksum", sum);
    edited.save_to(p);
  }
  CHECK_THROWS_WITH(load(), Catch::Contains("no loadable checkpoint") && Catch::Contains("payload checksum") &&
                                Catch::Contains("a damaged or edited checkpoint"));
  {
    torch::serialize::OutputArchive bare;  // written by torch directly: no checksum
    payload(bare, 0.5f);
    bare.save_to(p);
  }
  CHECK(load() == p);  // with a warning: not verified
  // the hash distinguishes values, keys and nesting
  auto sum_of = [](const std::function<void(torch::serialize::OutputArchive&)>& w) {
    torch::serialize::OutputArchive out;
    w(out);
    torch::serialize::InputArchive in;
    reload(out, in);
    return runs::archive_checksum(in);
  };
  const auto a = sum_of([&](auto& ar) { payload(ar, 0.5f); });
  CHECK(a == sum_of([&](auto& ar) { payload(ar, 0.5f); }));
  CHECK(a != sum_of([&](auto& ar) { payload(ar, 0.5000001f); }));
  CHECK(a != sum_of([&](auto& ar) {
    payload(ar, 0.5f);
    ar.write("epoch", c10::IValue(int64_t{3}));
  }));
  CHECK(sum_of([](auto& ar) { ar.write("x", c10::IValue(1.0)); }) !=
        sum_of([](auto& ar) { ar.write("x", c10::IValue(int64_t{1})); }));
}

TEST_CASE("a checkpoint with a damaged byte fails its zip CRC check before libtorch parses it", "[train]") {
  TempDir t;
  const std::string p = t / "best.pt";
  runs::save_checkpoint(p, [](torch::serialize::OutputArchive& ar) {
    ar.write("kind", c10::IValue(std::string("beta_lstm")));
    ar.write("w", torch::full({64}, 0.5f));  // 0x3f000000 repeated: a run of bytes to damage
  });
  auto load = [&] { return runs::load_checkpoint(p, [](torch::serialize::InputArchive&) {}); };
  CHECK(load() == p);
  const std::string clean = testutil::read_file(p);
  // the zip folder is PyTorch's "archive", not the temporary file's name
  CHECK(clean.find("archive/data/0") != std::string::npos);
  CHECK(clean.find(".best.pt") == std::string::npos);
  const std::string run(std::string("\x00\x00\x00\x3f\x00\x00\x00\x3f", 8));
  const size_t at = clean.find(run);
  REQUIRE(at != std::string::npos);
  std::string bytes = clean;
  bytes[at + 3] = '\x3e';  // one weight 0.5 -> 0.125: still a well-formed archive
  testutil::write_file(p, bytes);
  CHECK_THROWS_WITH(load(), Catch::Contains(p + ": no loadable checkpoint (corrupt: zip entry '") &&
                                Catch::Contains("archive/data/0' fails its CRC-32 check (damaged bytes), and no usable"));
  // the central directory cut off: not a zip for minizip, and libtorch's reader refuses it in words
  testutil::write_file(p, clean.substr(0, clean.size() - 30));
  CHECK_THROWS_WITH(load(), Catch::Contains("no loadable checkpoint (corrupt: "));
  testutil::write_file(p, clean);
  CHECK(load() == p);
}

TEST_CASE("a checkpoint's identity: config hash and architecture signature", "[train]") {
  models::BetaLstm m(models::BetaLstmOptions(7).hidden(8).dense1(8).dense2(4));
  const std::string sig = runs::module_signature(*m);
  CHECK_THAT(sig, Catch::Contains("[8, 7]") || Catch::Contains("[32, 7]"));
  models::BetaLstm other(models::BetaLstmOptions(7).hidden(16).dense1(8).dense2(4));
  CHECK(sig != runs::module_signature(*other));
  torch::serialize::OutputArchive out;
  runs::write_model_identity(out, "beta_lstm", "seed: 1\n", *m);
  runs::write_train_state(out, runs::TrainState{});
  torch::serialize::InputArchive in;
  reload(out, in);
  const auto info = runs::read_checkpoint_info(in);
  CHECK(info.kind == "beta_lstm");
  CHECK(info.signature == sig);
  CHECK(info.config_hash == runs::config_hash("seed: 1\n"));
  CHECK(info.config_hash != runs::config_hash("seed: 2\n"));
  torch::serialize::OutputArchive bad;  // a config text edited after its hash was written
  runs::write_model_identity(bad, "beta_lstm", "seed: 1\n", *m);
  bad.write("config", c10::IValue(std::string("seed: 2\n")));
  runs::write_train_state(bad, runs::TrainState{});
  torch::serialize::InputArchive in2;
  reload(bad, in2);
  CHECK_THROWS_WITH(runs::read_checkpoint_info(in2), Catch::Contains("does not match the stored config"));
}

TEST_CASE("the fused LSTM matches torch::nn::LSTM in outputs and every gradient", "[train]") {
  for (auto [B, L, F, H] : std::vector<std::array<int64_t, 4>>{{5, 4, 3, 6}, {3, 1, 2, 4}, {64, 7, 7, 100}}) {
    INFO("B " << B << " L " << L << " F " << F << " H " << H);
    torch::manual_seed(11);
    torch::nn::LSTM lstm(torch::nn::LSTMOptions(F, H).batch_first(true));
    const auto x0 = torch::randn({B, L, F});
    const auto dy = torch::randn({B, L, H});
    auto run = [&](bool fused, torch::Tensor& dx, std::vector<torch::Tensor>& dw) {
      for (auto& p : lstm->parameters()) p.mutable_grad() = torch::Tensor();
      auto x = x0.clone().requires_grad_(true);
      auto y = fused ? teleintent::models::fused_lstm(lstm, x) : std::get<0>(lstm->forward(x));
      (y * dy).sum().backward();
      dx = x.grad().clone();
      dw.clear();
      for (auto& p : lstm->parameters()) dw.push_back(p.grad().clone());
      return y.detach();
    };
    torch::Tensor dx_ref, dx_fused;
    std::vector<torch::Tensor> dw_ref, dw_fused;
    const auto y_ref = run(false, dx_ref, dw_ref);
    const auto y_fused = run(true, dx_fused, dw_fused);
    CHECK(y_fused.sizes() == y_ref.sizes());
    CHECK((y_fused - y_ref).abs().max().item<double>() <= 1e-5);
    CHECK((dx_fused - dx_ref).abs().max().item<double>() <= 1e-5);
    REQUIRE(dw_fused.size() == 4);
    for (size_t i = 0; i < dw_ref.size(); ++i) {
      INFO("parameter " << i);
      const double scale = std::max(1.0, dw_ref[i].abs().max().item<double>());
      CHECK((dw_fused[i] - dw_ref[i]).abs().max().item<double>() <= 1e-5 * scale);
    }
    // data input (no gradient wanted): no input gradient, same weight gradients
    for (auto& p : lstm->parameters()) p.mutable_grad() = torch::Tensor();
    (teleintent::models::fused_lstm(lstm, x0) * dy).sum().backward();
    CHECK((lstm->parameters()[0].grad() - dw_ref[0]).abs().max().item<double>() <= 1e-5 * std::max(1.0, dw_ref[0].abs().max().item<double>()));
  }
  // a NaN input stays visible (no fast-math)
  torch::nn::LSTM lstm(torch::nn::LSTMOptions(2, 3).batch_first(true));
  auto x = torch::zeros({1, 2, 2});
  x[0][1][0] = std::nan("");
  CHECK(torch::isnan(teleintent::models::fused_lstm(lstm, x)[0][1]).all().item<bool>());
}

#include "teleintent/runs/blended_run.h"

TEST_CASE("the residual blender at initialisation is the baseline; the thesis's MLP is not", "[train]") {
  const int64_t K = 3, dim = teleintent::runs::blend_input_dim(3, 2);
  torch::manual_seed(3);
  auto x = torch::rand({64, dim});
  // baseline posterior columns (after K cell probabilities and alpha, beta): a softmax, with some tiny entries
  auto base = torch::softmax(8 * torch::randn({64, K}), 1);
  base[0] = torch::tensor({1.0f - 2e-7f, 1e-7f, 1e-7f});
  x.narrow(1, K + 2, K).copy_(base);
  teleintent::runs::BlendedModelConfig mc;
  mc.combine = "residual";
  auto m = teleintent::runs::make_blended_model(mc, dim, K);
  m->eval();
  const auto p = torch::softmax(m->forward(x), 1);
  CHECK((p - base).abs().max().item<float>() < 1e-6f);
  // a wrong offset or size is an error, not a silent read of other columns
  CHECK_THROWS(teleintent::models::BlendedMlp(teleintent::models::BlendedMlpOptions(dim, K).residual(true).baseline_offset(dim - 1)));
  mc.combine = "mlp";
  auto plain = teleintent::runs::make_blended_model(mc, dim, K);
  plain->eval();
  CHECK((torch::softmax(plain->forward(x), 1) - base).abs().max().item<float>() > 0.05f);
  // the correction learns: one gradient step on the baseline's wrong rows moves the output off it
  m->train();
  torch::optim::Adam opt(m->parameters(), 1e-2);
  const auto y = torch::full({64}, 1, torch::kLong);
  for (int i = 0; i < 20; ++i) {
    opt.zero_grad();
    torch::nll_loss(torch::log_softmax(m->forward(x), 1), y).backward();
    opt.step();
  }
  m->eval();
  CHECK(torch::softmax(m->forward(x), 1).select(1, 1).mean().item<float>() > base.select(1, 1).mean().item<float>() + 0.05f);
}

TEST_CASE("blended runs saved before model.combine load with the blender they were trained with", "[train]") {
  namespace R = teleintent::runs;
  auto combine_of = [](const std::string& yaml) {
    YAML::Node n = YAML::Load(yaml);
    R::upgrade_blended_config(n);
    return teleintent::config::resolve<R::BlendedRunConfig>(n).model.combine;
  };
  CHECK(combine_of("model: {kind: blended_mlp, residual: true}") == "residual");
  CHECK(combine_of("model: {kind: blended_mlp, residual: false}") == "mlp");
  CHECK(combine_of("model: {kind: blended_mlp}") == "mlp");  // before model.residual existed
  CHECK(combine_of("model: {kind: blended_mlp, combine: pool}") == "pool");
  CHECK_THROWS_AS(combine_of("model: {kind: blended_mlp, combine: sum}"), teleintent::ConfigError);
  // a user's config that still sets the old key is told what replaced it
  CHECK_THROWS_WITH(teleintent::config::resolve<R::BlendedRunConfig>(YAML::Load("model: {residual: true}")),
                    Catch::Contains("'model.residual' no longer exists: use model.combine"));
}

TEST_CASE("the pooling blender starts as the product of its two inputs and keeps its weights >= 0", "[train]") {
  namespace M = teleintent::models;
  const int64_t K = 3, dim = teleintent::runs::blend_input_dim(3, 2);
  torch::manual_seed(5);
  auto x = torch::rand({32, dim});
  const auto lstm = torch::softmax(4 * torch::randn({32, K}), 1), base = torch::softmax(4 * torch::randn({32, K}), 1);
  x.narrow(1, 0, K).copy_(lstm);
  x.narrow(1, K + 2, K).copy_(base);
  teleintent::runs::BlendedModelConfig mc;
  mc.combine = "pool";
  auto m = teleintent::runs::make_blended_model(mc, dim, K);
  m->eval();
  CHECK(m->fc1->weight.size(1) == M::kBlendPoolGate);  // the gate reads the confidence features only
  const auto prod = lstm * base / (lstm * base).sum(1, true);
  CHECK((torch::softmax(m->forward(x), 1) - prod).abs().max().item<float>() < 1e-5f);
  // the gate's inputs, by hand for one row
  std::vector<float> row(static_cast<size_t>(dim));
  const float lp[3] = {0.7f, 0.2f, 0.1f}, bp[3] = {0.25f, 0.25f, 0.5f};
  for (int k = 0; k < 3; ++k) row[size_t(k)] = lp[k], row[size_t(K + 2 + k)] = bp[k];
  row[3] = 0.3f, row[4] = 0.1f;  // alpha / k_max, beta / k_max
  float g[M::kBlendPoolGate];
  M::blend_pool_gate(row.data(), K, K + 2, g);
  const double hl = -(0.7 * std::log(0.7) + 0.2 * std::log(0.2) + 0.1 * std::log(0.1)) / std::log(3.0);
  const double hb = -(0.5 * std::log(0.25) + 0.5 * std::log(0.5)) / std::log(3.0);
  CHECK(g[0] == Approx(hl).epsilon(1e-6));
  CHECK(g[1] == Approx(hb).epsilon(1e-6));
  CHECK(g[2] == Approx(0.7));
  CHECK(g[3] == Approx(0.5));
  CHECK(g[4] == Approx(0.7 * 0.25 + 0.2 * 0.25 + 0.1 * 0.5));
  CHECK(g[5] == Approx(0.4));
  // trained towards the baseline's answer where the LSTM is wrong, the weights move but stay >= 0
  m->train();
  torch::optim::Adam opt(m->parameters(), 5e-2);
  const auto y = std::get<1>(base.max(1));
  for (int i = 0; i < 50; ++i) {
    opt.zero_grad();
    torch::nll_loss(torch::log_softmax(m->forward(x), 1), y).backward();
    opt.step();
  }
  m->eval();
  const auto w = m->pool_weights(x);
  CHECK(w.min().item<float>() >= 0.f);
  CHECK(w.select(1, 1).mean().item<float>() > w.select(1, 0).mean().item<float>());
  CHECK_THROWS(M::BlendedMlp(M::BlendedMlpOptions(dim, K).pool(true).residual(true).baseline_offset(K + 2)));
  CHECK_THROWS(M::BlendedMlp(M::BlendedMlpOptions(dim, K).pool(true).baseline_offset(1)));
}

TEST_CASE("a checkpoint of another architecture or with absurd weights is refused when loaded", "[train]") {
  auto archive_of = [](torch::nn::Module& m) {
    torch::serialize::OutputArchive out;
    m.save(out);
    std::ostringstream os;
    out.save_to(os);
    return os.str();
  };
  auto load_into = [](torch::nn::Module& m, const std::string& bytes) {
    torch::serialize::InputArchive in;
    std::istringstream is(bytes);
    in.load_from(is);
    runs::load_module_checked(m, in);
  };
  models::BetaLstm small(models::BetaLstmOptions(7).hidden(8));
  models::BetaLstm same(models::BetaLstmOptions(7).hidden(8));
  load_into(*same, archive_of(*small));
  CHECK(torch::equal(same->fc1->weight, small->fc1->weight));
  models::BetaLstm big(models::BetaLstmOptions(7).hidden(32));
  CHECK_THROWS_WITH(load_into(*big, archive_of(*small)), Catch::Contains("' has shape [") && Catch::Contains("expects [") &&
                                                             Catch::Contains("(a checkpoint of another architecture)"));
  {
    torch::NoGradGuard ng;
    small->fc2->weight[0][0] = 1e30;
  }
  CHECK_THROWS_WITH(load_into(*same, archive_of(*small)), Catch::Contains("holds 1000000015047466219876688855040") &&
                                                             Catch::Contains("a damaged checkpoint"));
}
