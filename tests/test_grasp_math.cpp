// Mixture math against torch.distributions reference values, the ray
// baseline and the pixel -> segment lifting of the grasp evaluation.
#include <catch2/catch.hpp>
#include <torch/torch.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "teleintent/baselines/grasp_ray.h"
#include "teleintent/dist/mixture.h"
#include "teleintent/core/table.h"
#include "teleintent/eval/grasp_eval.h"
#include "teleintent/models/grasp_models.h"
#include "teleintent/sim/depth_camera.h"
#include "teleintent/sim/simulate.h"
#include "teleintent/train/autoencoder_task.h"
#include "teleintent/train/mdn_task.h"
#include "test_util.h"

using namespace teleintent;

namespace {
std::vector<std::vector<double>> rows(const std::string& path) {
  std::ifstream in(path);
  REQUIRE(in);
  std::vector<std::vector<double>> out;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<double> r;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) r.push_back(std::stod(c));
    out.push_back(r);
  }
  return out;
}
}  // namespace

namespace {
// The episodes of one scene setting (seed `seed`), all in the train split.
data::Dataset one_scene(uint64_t seed) {
  sim::GraspConfig cfg;
  cfg.scenes = 1;
  cfg.splits.test_scenes = 0;
  cfg.splits.val_scenes = 0;
  return sim::simulate_grasp(cfg, seed, 2);
}

// The first (up to) 12 non-overlapping 7-frame windows of one_scene(seed)'s first episode.
struct FirstWindows {
  explicit FirstWindows(uint64_t seed) : ds(one_scene(seed)), eps{&ds.episodes[0]}, w(runs::make_frame_windows(eps, 7, 7)) {
    idx.resize(std::min<size_t>(w.size(), 12));
    for (size_t i = 0; i < idx.size(); ++i) idx[i] = static_cast<int64_t>(i);
  }
  int64_t n() const { return static_cast<int64_t>(idx.size()); }
  data::Dataset ds;
  std::vector<const data::Episode*> eps;
  std::vector<runs::FrameWindow> w;
  std::vector<int64_t> idx;
};
}  // namespace

TEST_CASE("mixture log-density and mean match torch.distributions", "[grasp_math]") {
  const auto ref = rows(testutil::fixture("reference/mixture_torch.csv"));
  REQUIRE(ref.size() == 120);
  for (const auto& r : ref) {
    dist::Mixture2 m;
    m.logits.assign(r.begin(), r.begin() + 5);
    m.mean.assign(r.begin() + 5, r.begin() + 15);
    m.scale.assign(r.begin() + 15, r.begin() + 25);
    CHECK(m.log_density(r[25], r[26]) == Approx(r[27]).epsilon(1e-10));
    const auto mu = m.mean_point();
    CHECK(mu[0] == Approx(r[28]).epsilon(1e-12));
    CHECK(mu[1] == Approx(r[29]).epsilon(1e-12));
    // the torch loss gives the same log-density
    auto raw = torch::zeros({1, 25}, torch::kDouble);
    for (int k = 0; k < 5; ++k) raw[0][k] = r[k];
    for (int k = 0; k < 10; ++k) raw[0][5 + k] = r[5 + k];
    for (int k = 0; k < 10; ++k) raw[0][15 + k] = std::log(std::expm1(r[15 + k]));  // inverse softplus, floor 0
    const auto h = dist::mdn_head(raw, 5, 0.0);
    const auto nll = dist::mdn_nll(h, torch::tensor({r[25], r[26]}, torch::kDouble).unsqueeze(0)).item<double>();
    CHECK(-nll == Approx(r[27]).epsilon(1e-9));
    const auto back = dist::to_mixture(h, 0);
    CHECK(back.scale[3] == Approx(r[18]).epsilon(1e-9));
  }
}

TEST_CASE("mixture head: scale floor, weights, top component, sampling, density image", "[grasp_math]") {
  const auto h = dist::mdn_head(torch::full({3, 25}, -30.0), 5, 0.5);
  CHECK((h.scale >= 0.5).all().item<bool>());
  CHECK_THROWS_WITH(dist::mdn_head(torch::zeros({2, 24}), 5, 0.1), Catch::Contains("mdn_head expects (N, 5K = 25)"));
  dist::Mixture2 m{{0.0, std::log(3.0)}, {20, 30, 70, 60}, {3, 4, 5, 2}};
  CHECK(m.weights()[1] == Approx(0.75));
  CHECK(m.top_component() == 1);
  Rng rng(3);
  double sx = 0;
  const int n = 100000;
  for (int i = 0; i < n; ++i) sx += m.sample(rng)[0];
  CHECK(sx / n == Approx(m.mean_point()[0]).epsilon(0.01));
  const auto img = m.density_image(100, 100);
  double total = 0;
  for (float v : img) total += v;
  CHECK(total == Approx(1.0).margin(0.01));  // unit pixels: the sum approximates the integral
  // the most probable pixel under a prior image: with a flat prior the mode (component 1's mean, x 70, y 60) ...
  std::vector<float> prior(100 * 100, 1.f);
  auto p = m.map_pixel(prior.data(), 100, 100);
  CHECK(p[0] == Approx(70.5).margin(1.0));
  CHECK(p[1] == Approx(60.5).margin(1.0));
  // ... with an object mask 6 px right of the mode, the object's nearest pixel (x 76.5) ...
  std::fill(prior.begin(), prior.end(), 0.f);
  for (int i = 55; i < 65; ++i)
    for (int j = 76; j < 86; ++j) prior[size_t(i) * 100 + j] = 1.f;
  p = m.map_pixel(prior.data(), 100, 100);
  CHECK(p[0] == 76.5);
  CHECK(p[1] == Approx(60.0).margin(0.6));  // 59.5 and 60.5 tie
  // ... but an object the mixture makes improbable (66 px from a mode of sd 0.5) does not pull: the mode wins
  dist::Mixture2 sharp{{0.0}, {10, 10}, {0.5, 0.5}};
  p = sharp.map_pixel(prior.data(), 100, 100);
  CHECK(p[0] == Approx(10.0).margin(0.6));
  CHECK(p[1] == Approx(10.0).margin(0.6));
}

TEST_CASE("rays hit cylinder tops and sides, the nearest first", "[grasp_math]") {
  const std::vector<data::Cylinder> objs{{0.f, 0.5f, 0.f, 0.03f, 0.1f}, {0.f, 0.7f, 0.f, 0.03f, 0.2f}};
  CHECK(baselines::ray_cylinders({0, 0, 0.05}, {0, 1, 0}, objs).segment == 1);   // side of object 0
  CHECK(baselines::ray_cylinders({0, 0.5, 0.5}, {0, 0, -1}, objs).segment == 0);  // top of object 0
  CHECK(baselines::ray_cylinders({0, 0, 0.15}, {0, 1, 0}, objs).segment == 3);   // above object 0: side of 1
  CHECK(baselines::ray_cylinders({0, 0, 0.05}, {1, 0, 0}, objs).segment == -1);
  CHECK(baselines::ray_cylinders({0, 0, 0.05}, {0, -1, 0}, objs).segment == -1);  // behind the ray
}

TEST_CASE("the ray baseline follows the motion, keeps its prediction when slow, starts at none", "[grasp_math]") {
  data::Episode ep;
  ep.scene.objects = {{0.f, 0.5f, 0.f, 0.03f, 0.1f}, {0.3f, 0.5f, 0.f, 0.03f, 0.1f}};
  for (int t = 0; t < 40; ++t) {
    ep.time.push_back(t / 60.0);
    const float y = t < 20 ? 0.01f * t : 0.2f;  // moves toward object 0, then stops
    ep.effector_position.push_back({0.f, y, 0.05f});
  }
  const auto p = baselines::ray_baseline(ep);
  CHECK(p[0] == -1);
  CHECK(p[10] == 1);   // side of object 0
  CHECK(p[39] == 1);   // standing still keeps it
}

TEST_CASE("a pixel is lifted to the segment its camera ray hits", "[grasp_math]") {
  sim::GraspConfig cfg;
  cfg.scenes = 2;
  cfg.splits.test_scenes = 1;
  cfg.splits.val_scenes = 0;
  const auto ds = sim::simulate_grasp(cfg, 11, 2);
  int tops = 0;
  for (const auto& e : ds.episodes) {
    const auto& g = e.grasp;
    const int seg = baselines::segment_from_pixel(e, g.contact_pixel[0], g.contact_pixel[1]);
    if (g.grasp_type == "top") {
      CHECK(seg == g.segment);  // the top contact is visible: its pixel lifts to the labelled segment
      ++tops;
    }
    CHECK(baselines::segment_from_pixel(e, 0.5, 99.5) == -1);  // the table
  }
  CHECK(tops == 8);
}

TEST_CASE("the CNN-BiLSTM autoencoder maps 7 frames of 100x100 to 7 masks and can fit them", "[grasp_math]") {
  torch::manual_seed(1);
  models::ConvBiLstmAutoencoder ae;
  CHECK(ae->grid() == 7);
  const auto x = torch::rand({2, 7, 1, 100, 100});
  CHECK(ae->frame_features(x).sizes() == torch::IntArrayRef({2, 7, 128}));
  CHECK(ae->latent(ae->frame_features(x)).sizes() == torch::IntArrayRef({2, 128}));
  CHECK(ae->forward(x).sizes() == torch::IntArrayRef({2, 7, 1, 100, 100}));
  CHECK_THROWS_WITH(ae->forward(torch::rand({2, 7, 1, 64, 64})), Catch::Contains("expects frames (batch, seq, 1, 100, 100)"));
  // a fixed mask (a disc) is learned quickly from depth-like input
  auto yy = torch::arange(100).view({100, 1}).expand({100, 100}), xx = torch::arange(100).view({1, 100}).expand({100, 100});
  const auto mask = (((yy - 40).pow(2) + (xx - 60).pow(2)) < 225).to(torch::kFloat).view({1, 1, 1, 100, 100}).expand({2, 7, 1, 100, 100});
  torch::optim::Adam opt(ae->parameters(), 3e-3);
  double first = 0, last = 0;
  for (int i = 0; i < 25; ++i) {
    auto loss = torch::nn::functional::binary_cross_entropy_with_logits(ae->forward(x), mask);
    if (i == 0) first = loss.item<double>();
    last = loss.item<double>();
    opt.zero_grad();
    loss.backward();
    opt.step();
  }
  CHECK(last < 0.7 * first);
}

TEST_CASE("the shipped autoencoder decodes the window's last mask and overfits one batch", "[grasp_math]") {
  torch::manual_seed(3);
  const runs::AutoencoderModelConfig mc;  // the shipped options: space-to-depth, BatchNorm, coordinates, last mask
  models::ConvBiLstmAutoencoder ae(mc.options(100));
  const auto x = torch::rand({2, 7, 1, 100, 100});
  CHECK(ae->forward(x).sizes() == torch::IntArrayRef({2, 1, 1, 100, 100}));
  CHECK(ae->latent(ae->frame_features(x)).sizes() == torch::IntArrayRef({2, 128}));
  // micro-batches of frames give the same features as one pass
  ae->eval();
  auto chunked = mc;
  chunked.frame_chunk = 3;
  models::ConvBiLstmAutoencoder ae3(chunked.options(100));
  {
    torch::NoGradGuard ng;
    const auto src = ae->named_parameters(), bufs = ae->named_buffers();
    for (auto& q : ae3->named_parameters()) q.value().copy_(src[q.key()]);
    for (auto& q : ae3->named_buffers()) q.value().copy_(bufs[q.key()]);
  }
  ae3->eval();
  CHECK((ae3->frame_features(x) - ae->frame_features(x)).abs().max().item<float>() < 1e-5);
  ae->train();
  // one batch of real windows from two scenes: the MSE must fall below the
  // batch's mean mask's, which is what an input-blind model reaches (the first
  // net sat there)
  sim::GraspConfig cfg;
  cfg.scenes = 2;
  cfg.splits.test_scenes = 1;
  cfg.splits.val_scenes = 0;
  const auto ds = sim::simulate_grasp(cfg, 4, 2);
  std::vector<const data::Episode*> eps{&ds.episodes[0], &ds.episodes.back()};
  const auto w = runs::make_frame_windows(eps, 7, 25);
  std::vector<int64_t> idx;
  for (int64_t i = 0; i < static_cast<int64_t>(w.size()) && idx.size() < 8; i += 2) idx.push_back(i);
  const auto b = runs::make_frame_batch(eps, w, idx.data(), static_cast<int64_t>(idx.size()), 7, runs::FrameDataConfig{});
  const auto y = runs::decoded_targets(b, 1);
  const double mean_mse = (y - y.mean(0, true)).pow(2).mean().item<double>();
  REQUIRE(mean_mse > 0.005);
  torch::optim::Adam opt(ae->parameters(), 3e-3);
  for (int i = 0; i < 150; ++i) {
    auto loss = runs::mask_loss("bce", ae->forward(b.x), y);
    opt.zero_grad();
    loss.backward();
    opt.step();
  }
  ae->eval();
  torch::NoGradGuard ng;
  const double mse = runs::mask_loss("mse", ae->forward(b.x), y).item<double>();
  INFO("mse " << mse << " mean-mask mse " << mean_mse << " mask share " << y.mean().item<double>());
  CHECK(mse < 0.1 * mean_mse);  // measured: 0.0012 against 0.028 after 150 steps (0.019 without the skips)
}

TEST_CASE("the table input is the height above the empty table along each pixel's ray", "[grasp_math]") {
  const auto ds = one_scene(5);
  const auto& ep = ds.episodes[0];
  const auto cam = data::grasp_camera(ep);
  // the table depth of a pixel is the camera depth of the table point it sees
  sim::DepthCamera dc(sim::CameraConfig{});
  const auto table = data::table_plane_depth(cam);
  for (const auto& p : {std::array<double, 3>{0.0, 0.6, 0.0}, {0.15, 0.45, 0.0}, {-0.2, 0.75, 0.0}}) {
    double u, v, z;
    REQUIRE(dc.project(p, u, v, z));
    const int64_t i = static_cast<int64_t>(v), j = static_cast<int64_t>(u);
    CHECK(table[i * cam.width + j] == Approx(z).margin(0.006));  // within the pixel's footprint
  }
  // objects stand out from a zero background; no return stays 0
  const runs::FrameInput in(runs::FrameDataConfig{}, cam);
  const int64_t px = cam.width * cam.height, f = ep.num_samples() - 1;
  std::vector<float> x(px);
  in(ep.grasp.depth.data() + f * px, x.data());
  std::vector<float> on, off;
  for (int64_t p = 0; p < px; ++p) (ep.grasp.mask[f * px + p] ? on : off).push_back(x[p]);
  std::sort(on.begin(), on.end());
  std::sort(off.begin(), off.end());
  REQUIRE(on.size() > 50);
  CHECK(on[on.size() / 2] > 0.5);                     // a cylinder of 5-20 cm is 0.5-2 (units of 10 cm)
  CHECK(std::abs(off[off.size() / 2]) < 0.02);        // the table, to 2 mm
  CHECK(std::abs(off[off.size() / 10]) < 0.05);
  std::vector<uint16_t> none(px, 0);
  in(none.data(), x.data());
  CHECK(*std::max_element(x.begin(), x.end()) == 0.0f);
  CHECK(*std::min_element(x.begin(), x.end()) == 0.0f);
}

TEST_CASE("autoencoder augmentation moves frames and masks together and mirrors exactly", "[grasp_math]") {
  const FirstWindows fw(7);
  const auto& idx = fw.idx;
  auto b = runs::make_frame_batch(fw.eps, fw.w, idx.data(), fw.n(), 7, runs::FrameDataConfig{});
  b.x = b.y.clone();  // frames equal to the masks: any transform must keep them equal
  const auto before = b.y.clone();
  runs::FrameDataConfig c;
  c.flip = true;
  c.shift_px = 0;
  runs::augment_frame_batch(b, c, 1, 0, idx.data());
  CHECK(torch::equal(b.x, b.y));
  int flipped = 0;
  for (int64_t i = 0; i < b.y.size(0); ++i) {
    const bool same = torch::equal(b.y[i], before[i]), mirrored = torch::equal(b.y[i], before[i].flip({-1}));
    CHECK((same || mirrored));
    flipped += mirrored && !same;
  }
  CHECK(flipped > 0);
  CHECK(flipped < b.y.size(0));
  c.flip = false;
  c.shift_px = 5;
  auto s = b;
  s.x = b.x.clone(), s.y = b.y.clone();
  runs::augment_frame_batch(s, c, 1, 1, idx.data());
  CHECK(torch::equal(s.x, s.y));
  CHECK_FALSE(torch::equal(s.y, b.y));
  // a shift moves mass by whole pixels: the mask keeps its pixels unless they leave the image
  CHECK(s.y.sum().item<double>() <= b.y.sum().item<double>());
  CHECK(s.y.sum().item<double>() > 0.8 * b.y.sum().item<double>());
}

TEST_CASE("a frame batch with only the last mask matches the full batch, augmented too", "[grasp_math]") {
  const FirstWindows fw(7);
  const auto& eps = fw.eps;
  const auto& idx = fw.idx;
  const auto& w = fw.w;
  const auto n = fw.n();
  runs::FrameDataConfig c;
  c.flip = true;
  c.shift_px = 6;
  auto full = runs::make_frame_batch(eps, w, idx.data(), n, 7, c);
  auto last = runs::make_frame_batch(eps, w, idx.data(), n, 7, c, 1);
  auto three = runs::make_frame_batch(eps, w, idx.data(), n, 7, c, 3);
  CHECK(full.y.size(1) == 7);
  CHECK(last.y.sizes() == torch::IntArrayRef({n, 1, 1, full.y.size(3), full.y.size(4)}));
  CHECK(torch::equal(last.x, full.x));
  CHECK(torch::equal(last.y, full.y.narrow(1, 6, 1)));
  CHECK(torch::equal(three.y, full.y.narrow(1, 4, 3)));
  CHECK(last.y.sum().item<double>() > 0);
  const auto orig = full.x.clone();
  for (auto* b : {&full, &last, &three}) runs::augment_frame_batch(*b, c, 1, 2, idx.data());
  // every window is its frames mirrored (or not), then shifted by whole pixels with zeros shifted in
  const int64_t H = orig.size(3), W = orig.size(4);
  auto moved = [&](const torch::Tensor& x, bool flip, int dx, int dy) {  // x (..., H, W)
    const auto f = flip ? x.flip({-1}) : x;
    auto out = torch::zeros_like(x);
    out.narrow(-2, std::max(0, dy), H - std::abs(dy)).narrow(-1, std::max(0, dx), W - std::abs(dx))
        .copy_(f.narrow(-2, std::max(0, -dy), H - std::abs(dy)).narrow(-1, std::max(0, -dx), W - std::abs(dx)));
    return out;
  };
  int matched = 0, moved_windows = 0;
  for (int64_t i = 0; i < n; ++i) {
    bool found = false;
    for (int flip = 0; flip < 2 && !found; ++flip)
      for (int dx = -c.shift_px; dx <= c.shift_px && !found; ++dx)
        for (int dy = -c.shift_px; dy <= c.shift_px && !found; ++dy)
          if (torch::equal(full.x[i], moved(orig[i], flip, dx, dy))) {
            found = true;
            moved_windows += flip || dx || dy;
          }
    matched += found;
  }
  CHECK(matched == n);
  CHECK(moved_windows > n / 2);
  CHECK(torch::equal(last.x, full.x));
  CHECK(torch::equal(last.y, full.y.narrow(1, 6, 1)));
  CHECK(torch::equal(three.y, full.y.narrow(1, 4, 3)));
  CHECK(torch::equal(runs::decoded_targets(last, 1), runs::decoded_targets(full, 1)));
  CHECK_THROWS_WITH(runs::decoded_targets(last, 7), Catch::Contains("only 1 masks"));
  CHECK_THROWS_WITH(runs::make_frame_batch(eps, w, idx.data(), n, 7, c, 8), Catch::Contains("targets 8 outside 0..7"));
}

TEST_CASE("the LSTM-MDN head gives 5 diagonal components and a unit palm normal", "[grasp_math]") {
  models::LstmMdn m(models::LstmMdnOptions(128, 9));
  const auto [raw, palm] = m->forward(torch::randn({4, 128}), torch::randn({4, 7, 9}));
  CHECK(raw.sizes() == torch::IntArrayRef({4, 25}));
  CHECK(palm.sizes() == torch::IntArrayRef({4, 3}));
  CHECK(palm.norm(2, 1).sub(1).abs().max().item<float>() < 1e-5);
  const auto h = dist::mdn_head(raw, 5, 0.01);
  const auto nll = dist::mdn_nll(h, torch::rand({4, 2}));
  CHECK(nll.sizes() == torch::IntArrayRef({4}));
  CHECK(std::isfinite(nll.sum().item<double>()));
  CHECK_THROWS_WITH(m->forward(torch::randn({4, 100}), torch::randn({4, 7, 9})), Catch::Contains("expects latent (batch, 128)"));
}

TEST_CASE("the mask-prior NLL renormalises mixture x mask with exact cell masses", "[grasp_math]") {
  // two components, 4 x 4 cells; reference: scipy.stats.norm (cdf, pdf) in double, 2026-12-21
  auto raw = torch::zeros({1, 10}, torch::kDouble);
  const double mu[4] = {0.30, 0.60, 0.90, 0.20}, sd[4] = {0.05, 0.10, 0.08, 0.04};
  raw[0][0] = std::log(0.3), raw[0][1] = std::log(0.7);
  for (int i = 0; i < 4; ++i) raw[0][2 + i] = mu[i], raw[0][6 + i] = std::log(std::expm1(sd[i]));
  const auto h = dist::mdn_head(raw, 2, 0.0);
  auto prior = torch::zeros({1, 16}, torch::kDouble);
  prior[0][2 * 4 + 1] = 0.8, prior[0][0 * 4 + 3] = 0.5, prior[0][3 * 4 + 3] = 1.0;  // row-major, row = y
  const auto y = torch::tensor({0.33, 0.58}, torch::kDouble).unsqueeze(0);
  CHECK(dist::mdn_nll(h, y).item<double>() == Approx(-2.056467495812755).epsilon(1e-9));
  // p(y) = f(y) m(y) / Z: y lies in row 2, column 1 (prior 0.8); component 1 is partly outside the image, whose
  // mass counts with the floor (Z 0.42709, 92.6 % of the mass inside)
  CHECK(dist::mdn_masked_nll(h, y, prior, 4, 1e-3).item<double>() == Approx(-2.684081010677098).epsilon(1e-9));
  // a component far narrower than a cell cannot shrink Z: all of its mass is in y's cell, so the prior cancels
  auto thin = torch::zeros({1, 5}, torch::kDouble);
  thin[0][1] = 0.33, thin[0][2] = 0.58, thin[0][3] = thin[0][4] = std::log(std::expm1(1e-4));
  const auto ht = dist::mdn_head(thin, 1, 0.0);
  const auto flat = torch::full({1, 16}, 0.5, torch::kDouble);
  CHECK(dist::mdn_masked_nll(ht, y, flat, 4, 1e-3).item<double>() == Approx(dist::mdn_nll(ht, y).item<double>()).epsilon(1e-9));
  // a target outside the image has the floor as its prior
  const auto out = torch::tensor({1.2, 0.5}, torch::kDouble).unsqueeze(0);
  const auto wide = torch::full({1, 16}, 1.0, torch::kDouble);
  CHECK(std::isfinite(dist::mdn_masked_nll(h, out, wide, 4, 1e-3).item<double>()));
  CHECK(dist::mdn_masked_nll(h, out, wide, 4, 1e-3).item<double>() - dist::mdn_nll(h, out).item<double>() ==
        Approx(-std::log(1e-3) + std::log(0.9260354770118793 + 1e-3 * (1 - 0.9260354770118793))).epsilon(1e-9));
  CHECK_THROWS_WITH(dist::mdn_masked_nll(h, y, prior, 5, 1e-3), Catch::Contains("expects a prior (N, G*G = 25)"));
}

TEST_CASE("mask attention reads the occupied cell nearest its query, in image-size units", "[grasp_math]") {
  // 4 x 4 cells, one head; the query's weights are zeroed so it sits at the image centre (sigmoid(0) = 0.5)
  // with the widest spread (log sd clamped at 0: sd = 1 image width)
  models::LstmMdn m(models::LstmMdnOptions(16, 9).mask_grid(4).heads(1));
  torch::NoGradGuard ng;
  m->query->weight.zero_();
  m->query->bias.zero_();
  auto occ = torch::zeros({2, 16});
  occ[0][1 * 4 + 3] = 1.0;                  // row 1, column 3: centre (x, y) = (3.5 / 4, 1.5 / 4)
  occ[1][0] = 1.0, occ[1][15] = 1.0;        // two cells the same distance from the query: their midpoint
  const auto a = m->attend(torch::zeros({2, 64}), occ);
  REQUIRE(a.sizes() == torch::IntArrayRef({2, 6}));
  CHECK(a[0][0].item<float>() == Approx(0.875).margin(2e-3));
  CHECK(a[0][1].item<float>() == Approx(0.375).margin(2e-3));
  CHECK(a[0][2].item<float>() == Approx(0.375).margin(2e-3));   // offset from the query, x
  CHECK(a[0][3].item<float>() == Approx(-0.125).margin(2e-3));  // y
  CHECK(a[0][4].item<float>() < 0.03);  // one cell: almost no spread (empty cells count as occupancy 1e-4)
  CHECK(a[1][0].item<float>() == Approx(0.5).margin(1e-3));
  CHECK(a[1][1].item<float>() == Approx(0.5).margin(1e-3));
  CHECK(a[1][4].item<float>() == Approx(std::sqrt(2.0) * 0.375).margin(2e-3));  // half the diagonal between them
  // a sharp query (sd = exp(-5) image widths) at the centre prefers the near cell over a far, fuller one
  m->query->bias[2] = -5.0;
  auto two = torch::full({1, 16}, 1e-4);
  two[0][1 * 4 + 1] = 0.5;                  // centre (0.375, 0.375), next to the query
  two[0][3 * 4 + 3] = 1.0;                  // (0.875, 0.875), far
  const auto b = m->attend(torch::zeros({1, 64}), two);
  CHECK(b[0][0].item<float>() == Approx(0.375).margin(1e-3));
  // the whole model: mixture and palm heads of the usual sizes; a latent of the wrong size is refused
  const auto [raw, palm] = m->forward(occ, torch::randn({2, 7, 9}));
  CHECK(raw.sizes() == torch::IntArrayRef({2, 25}));
  CHECK(palm.norm(2, 1).sub(1).abs().max().item<float>() < 1e-5);
  CHECK_THROWS_WITH(m->forward(torch::zeros({2, 128}), torch::randn({2, 7, 9})), Catch::Contains("expects latent (batch, 16)"));
  CHECK_THROWS_WITH(models::LstmMdn(models::LstmMdnOptions(128, 9).mask_grid(4)), Catch::Contains("needs latent 16"));
}

TEST_CASE("frame windows index the stored frames with the configured stride", "[grasp_math]") {
  sim::GraspConfig cfg;
  cfg.scenes = 2;
  cfg.splits.test_scenes = 1;
  cfg.splits.val_scenes = 0;
  const auto ds = sim::simulate_grasp(cfg, 4, 2);
  std::vector<const data::Episode*> eps{&ds.episodes[0], &ds.episodes[1]};
  const auto w7 = runs::make_frame_windows(eps, 7, 7), w1 = runs::make_frame_windows(eps, 7, 1);
  CHECK(w1.size() == size_t(eps[0]->num_samples() - 6 + eps[1]->num_samples() - 6));
  CHECK(w7.size() == size_t((eps[0]->num_samples() - 7) / 7 + 1 + (eps[1]->num_samples() - 7) / 7 + 1));
  const int64_t idx[2] = {0, 3};
  runs::FrameDataConfig depth_in;
  depth_in.input = "depth";
  const auto b = runs::make_frame_batch(eps, w1, idx, 2, 7, depth_in);
  CHECK(b.x.sizes() == torch::IntArrayRef({2, 7, 1, 100, 100}));
  const auto& g = eps[0]->grasp;
  // window 3 of episode 0 ends at frame 9: its first frame is frame 3
  CHECK(b.x[1][0][0][50][50].item<float>() == Approx(g.depth[3 * 10000 + 50 * 100 + 50] / 2000.0));
  CHECK(b.y[1][6][0][50][50].item<float>() == g.mask[9 * 10000 + 50 * 100 + 50]);
  CHECK(runs::common_frame_size(eps) == 100);
  // an episode with frames of another size is named, before a batch would overrun its rows
  data::Episode small = ds.episodes[1];
  small.grasp.height = small.grasp.width = 50;
  small.grasp.depth.resize(size_t(small.num_samples()) * 2500);
  small.grasp.mask.resize(size_t(small.num_samples()) * 2500);
  const std::vector<const data::Episode*> mixed{&ds.episodes[0], &small};
  CHECK_THROWS_WITH(runs::common_frame_size(mixed),
                    Catch::Contains("episode '" + small.name + "': depth frames of 50x50, expected 100x100 as episode '" +
                                    ds.episodes[0].name + "'"));
  const int64_t across[2] = {0, eps[0]->num_samples() - 6};  // the first window of each episode
  CHECK(w1[across[1]].episode == 1);
  CHECK_THROWS_WITH(runs::make_frame_batch(mixed, w1, across, 2, 7, depth_in), Catch::Contains("in a batch of 100x100"));
  small.grasp.width = 200;  // not square
  small.grasp.depth.resize(size_t(small.num_samples()) * 10000);
  CHECK_THROWS_WITH(runs::common_frame_size({&small}), Catch::Contains("depth frames of 50x200, expected 50x50"));
}

TEST_CASE("LSTM-MDN inputs: frozen-encoder latents per window end, hand features, normalised targets", "[grasp_math]") {
  const auto ds = one_scene(6);
  models::ConvBiLstmAutoencoder ae(models::ConvBiLstmAutoencoderOptions().c1(4).c2(4).c3(8).c4(8).feature(16).hidden(8));
  std::vector<const data::Episode*> eps{&ds.episodes[0], &ds.episodes[1]};
  const auto m = runs::prepare_mdn_episodes(ae, eps, data::GraspHandSet::kRelative, 7, runs::FrameDataConfig{});
  REQUIRE(m.size() == 2);
  CHECK(m[0].latent.size() == size_t(m[0].T * 16));
  CHECK(m[0].hand_dim == 9);
  CHECK(m[0].hand.size() == size_t(m[0].T * 9));
  CHECK(m[0].target[0] == Approx(ds.episodes[0].grasp.contact_pixel[0] / 100.0));
  CHECK(m[1].palm[0] == ds.episodes[1].grasp.contact_palm_normal[0]);
  CHECK(m[0].hand[3] == 0.f);  // relative position starts at zero
  const auto c = runs::prepare_mdn_episodes(ae, eps, data::GraspHandSet::kCamera, 7, runs::FrameDataConfig{});
  CHECK(c[0].hand_dim == 11);
  CHECK(c[0].hand.size() == size_t(c[0].T * 11));
  CHECK(c[0].latent == m[0].latent);
  // scene: mask: the decoded last mask of each window, pooled to 25 x 25 occupancy cells in [0, 1]
  const auto k = runs::prepare_mdn_episodes(ae, eps, data::GraspHandSet::kRelative, 7, runs::FrameDataConfig{}, 25);
  REQUIRE(k[0].latent.size() == size_t(k[0].T * 625));
  CHECK(*std::min_element(k[0].latent.begin(), k[0].latent.end()) >= 0.f);
  CHECK(*std::max_element(k[0].latent.begin(), k[0].latent.end()) <= 1.f);
  torch::NoGradGuard ng;
  ae->eval();
  const auto frames = runs::make_frame_batch({eps[0]}, {{0, 6}}, std::vector<int64_t>{0}.data(), 1, 7, runs::FrameDataConfig{}).x;
  const auto dec = torch::sigmoid(ae->decode(ae->latent(ae->frame_features(frames)), 7)).select(1, -1);  // window at t = 6
  const auto want = torch::avg_pool2d(dec, 4).flatten();
  const auto got = torch::from_blob(const_cast<float*>(k[0].latent.data()) + 6 * 625, {625});
  CHECK(torch::allclose(got, want, 1e-5, 1e-6));
  CHECK(k[0].hand == m[0].hand);
  SECTION("with skip connections, every window's mask takes the mean encoder maps of its own frames") {
    torch::manual_seed(4);
    models::ConvBiLstmAutoencoder sk(models::ConvBiLstmAutoencoderOptions().c1(4).c2(4).c3(8).c4(8).feature(16).hidden(8)
                                         .space_to_depth(true).batch_norm(true).coords(true).decode_last(true).skips(true));
    sk->eval();
    const auto ks = runs::prepare_mdn_episodes(sk, eps, data::GraspHandSet::kRelative, 7, runs::FrameDataConfig{}, 25);
    REQUIRE(ks[0].latent.size() == size_t(ks[0].T * 625));
    // the episode's frames one by one, then the windows ending at t = 2 (its first frame
    // repeated, as prepare_mdn_episodes pads) and t = 9, through forward()
    const int64_t T = ks[0].T;
    std::vector<runs::FrameWindow> fw;
    std::vector<int64_t> idx;
    for (int64_t f = 0; f < T; ++f) fw.push_back({0, int32_t(f)}), idx.push_back(f);
    const auto all = runs::make_frame_batch({eps[0]}, fw, idx.data(), T, 1, runs::FrameDataConfig{}).x.squeeze(1);  // (T, 1, H, W)
    for (int64_t t : {int64_t(2), int64_t(9)}) {
      std::vector<int64_t> rows;
      for (int s = 0; s < 7; ++s) rows.push_back(std::max<int64_t>(0, t - 6 + s));
      const auto win = all.index_select(0, torch::tensor(rows)).unsqueeze(0);  // (1, 7, 1, H, W)
      const auto want = torch::avg_pool2d(torch::sigmoid(sk->forward(win)).select(1, -1), 4).flatten();
      const auto got = torch::from_blob(const_cast<float*>(ks[0].latent.data()) + t * 625, {625});
      INFO("window ending at " << t);
      CHECK(torch::allclose(got, want, 1e-4, 1e-5));
    }
    // the skips reach the mask: other maps, another mask; none given is refused
    std::vector<torch::Tensor> maps;
    const auto win = all.narrow(0, 0, 7).unsqueeze(0);
    const auto z = sk->latent(sk->frame_features(win, &maps));
    REQUIRE(maps.size() == 3);
    CHECK(maps[0].sizes() == torch::IntArrayRef({1, 7, 4, 50, 50}));
    CHECK(maps[2].sizes() == torch::IntArrayRef({1, 7, 8, 13, 13}));
    auto skips = models::ConvBiLstmAutoencoderImpl::window_skips(maps);
    CHECK(skips[1].sizes() == torch::IntArrayRef({1, 4, 25, 25}));
    CHECK(torch::allclose(skips[1], maps[1].mean(1)));
    const auto a = sk->decode(z, 7, skips);
    CHECK(torch::allclose(a, sk->forward(win), 1e-5, 1e-6));
    skips[0] = skips[0] + 1.0;
    CHECK((sk->decode(z, 7, skips) - a).abs().max().item<float>() > 1e-3);
    CHECK_THROWS_WITH(sk->decode(z, 7), Catch::Contains("3 skip maps expected, got 0"));
    CHECK_THROWS_WITH(ae->decode(z, 7, skips), Catch::Contains("0 skip maps expected, got 3"));
  }
}

TEST_CASE("camera hand features locate the hand; the thesis's relative ones cannot", "[grasp_math]") {
  const auto ds = one_scene(3);
  const data::Episode& e = ds.episodes[0];
  const auto cam = data::grasp_camera(e);
  const int64_t c = e.grasp.contact_step;
  REQUIRE(c > 0);
  auto row = [&](const data::Episode& ep, data::GraspHandSet set, int64_t t) {
    std::vector<float> r(size_t(data::grasp_hand_dim(set)));
    const auto& q = ep.effector_position[t];
    data::grasp_hand_row(set, {ep.hand_velocity[t], ep.hand_position[t], ep.hand_palm_normal[t], {q[0], q[1], q[2]}},
                         ep.hand_position[0], cam, r.data());
    return r;
  };
  // at contact the hand's projected pixel is near the labelled contact pixel (the hand is
  // a few cm from the surface point it grasps)
  const auto at = row(e, data::GraspHandSet::kCamera, c);
  CHECK(std::abs(at[9] * e.grasp.width - e.grasp.contact_pixel[0]) < 12.0);
  CHECK(std::abs(at[10] * e.grasp.height - e.grasp.contact_pixel[1]) < 12.0);
  // the projection inverts segment_from_pixel's camera model: the camera-frame point
  // (x, y, z) maps back to the effector
  const auto& T = cam.T_world_cam;
  for (int i = 0; i < 3; ++i)
    CHECK(T[4 * i] * at[6] + T[4 * i + 1] * at[7] + T[4 * i + 2] * at[8] + T[4 * i + 3] ==
          Approx(e.effector_position[c][i]).margin(1e-5));
  // the same episode with the whole hand track shifted 5 cm along world x: the grasp
  // pixel (the label) is the same, the relative inputs are the same, the camera inputs move
  data::Episode s = e;
  for (auto& p : s.effector_position) p[0] += 0.05f;
  for (auto& p : s.hand_position) p[0] += 0.05f;  // sensor x = world x (sim/grasp.cpp)
  for (int64_t t : {int64_t(0), c / 2, c}) {
    const auto rs = row(s, data::GraspHandSet::kRelative, t), re = row(e, data::GraspHandSet::kRelative, t);
    for (size_t j = 0; j < rs.size(); ++j) CHECK(rs[j] == Approx(re[j]).margin(1e-6));  // float rounding of the shift
    const auto a = row(e, data::GraspHandSet::kCamera, t), b = row(s, data::GraspHandSet::kCamera, t);
    for (int j = 0; j < 6; ++j) CHECK(a[j] == b[j]);  // velocity and normal
    double moved = 0;
    for (int j = 6; j < 9; ++j) moved += (b[j] - a[j]) * (b[j] - a[j]);
    CHECK(std::sqrt(moved) == Approx(0.05).margin(1e-5));  // a rigid transform keeps the 5 cm
    CHECK(std::abs(b[9] - a[9]) + std::abs(b[10] - a[10]) > 0.02);  // and the pixel moves
  }
  CHECK_THROWS_WITH(data::grasp_hand_set("absolute"), Catch::Contains("data.hand_features") && Catch::Contains("relative|camera|camera_frame"));
}

TEST_CASE("camera-frame hand features rotate velocity and palm normal into the camera", "[grasp_math]") {
  const auto ds = one_scene(3);
  const data::Episode& e = ds.episodes[1];  // a side grasp: a horizontal palm normal
  const auto cam = data::grasp_camera(e);
  const auto& T = cam.T_world_cam;
  const int64_t c = e.grasp.contact_step;
  const auto hs = data::GraspHandSet::kCameraFrame;
  REQUIRE(data::grasp_hand_dim(hs) == 14);
  CHECK(data::grasp_hand_needs_camera(hs));
  CHECK(data::grasp_hand_set("camera_frame") == hs);
  for (int64_t t : {int64_t(3), c / 2, c}) {
    const auto& q = e.effector_position[t];
    const data::GraspHandSample s{e.hand_velocity[t], e.hand_position[t], e.hand_palm_normal[t], {q[0], q[1], q[2]}};
    std::vector<float> a(14), b(11);
    data::grasp_hand_row(hs, s, e.hand_position[0], cam, a.data());
    data::grasp_hand_row(data::GraspHandSet::kCamera, s, e.hand_position[0], cam, b.data());
    for (int j = 6; j < 11; ++j) CHECK(a[j] == b[j]);  // position and pixel as in the camera set
    // world up in the camera frame: a unit vector that R maps to (0, 0, 1)
    for (int i = 0; i < 3; ++i) CHECK(T[4 * i] * a[11] + T[4 * i + 1] * a[12] + T[4 * i + 2] * a[13] == Approx(i == 2).margin(1e-6));
    // R (camera -> world) brings them back to the world: (x, -z, y) of the sensor reading
    for (int i = 0; i < 3; ++i) {
      const double vw = T[4 * i] * a[0] + T[4 * i + 1] * a[1] + T[4 * i + 2] * a[2];
      const double nw = T[4 * i] * a[3] + T[4 * i + 1] * a[4] + T[4 * i + 2] * a[5];
      const float sv[3] = {s.velocity[0], -s.velocity[2], s.velocity[1]}, sn[3] = {s.palm_normal[0], -s.palm_normal[2], s.palm_normal[1]};
      CHECK(vw == Approx(sv[i]).margin(1e-5));
      CHECK(nw == Approx(sn[i]).margin(1e-5));
    }
  }
  // and that is the world: at contact the rotated reading is the labelled palm normal
  // (world) up to the sensor's 2 deg rotation noise
  std::vector<float> r(14);
  const auto& q = e.effector_position[c];
  data::grasp_hand_row(hs, {e.hand_velocity[c], e.hand_position[c], e.hand_palm_normal[c], {q[0], q[1], q[2]}},
                       e.hand_position[0], cam, r.data());
  double dot = 0;
  for (int i = 0; i < 3; ++i) dot += (T[4 * i] * r[3] + T[4 * i + 1] * r[4] + T[4 * i + 2] * r[5]) * e.grasp.contact_palm_normal[i];
  CHECK(dot > std::cos(8 * M_PI / 180));
  // the palm head of such a run works in the camera frame: label there, prediction back
  const auto lab = data::grasp_palm_label(hs, cam, e.grasp.contact_palm_normal);
  double cdot = 0;
  for (int i = 0; i < 3; ++i) cdot += lab[i] * r[3 + i];
  CHECK(cdot == Approx(dot).margin(1e-5));  // the same angle, seen from the camera
  const auto back = data::grasp_palm_to_world(hs, cam, {lab[0], lab[1], lab[2]});
  for (int i = 0; i < 3; ++i) CHECK(back[i] == Approx(e.grasp.contact_palm_normal[i]).margin(1e-6));
  const auto same = data::grasp_palm_label(data::GraspHandSet::kCamera, cam, e.grasp.contact_palm_normal);
  for (int i = 0; i < 3; ++i) CHECK(same[i] == e.grasp.contact_palm_normal[i]);  // the other sets: world
  const std::array<double, 3> w{0.6, 0, 0.8};
  CHECK(data::grasp_palm_to_world(data::GraspHandSet::kRelative, cam, w) == w);
}

TEST_CASE("the encoder-feature cache is keyed by the checkpoint and the frames, and survives damage", "[grasp_math]") {
  testutil::TempDir t;
  const auto ds = one_scene(6);
  runs::AutoencoderRun ae;
  ae.dir = t.path.string();
  ae.checkpoint = t / "best.pt";
  ae.cfg.model.hidden = 8;
  ae.model = models::ConvBiLstmAutoencoder(models::ConvBiLstmAutoencoderOptions().c1(4).c2(4).c3(8).c4(8).feature(16).hidden(8));
  testutil::write_file(ae.checkpoint, "weights v1");
  std::vector<const data::Episode*> eps{&ds.episodes[0], &ds.episodes[1]};
  const auto hs = data::GraspHandSet::kCamera;
  const auto direct = runs::prepare_mdn_episodes(ae.model, eps, hs, 7, ae.cfg.data);
  bool hit = true;
  const auto first = runs::cached_mdn_episodes(ae, eps, hs, &hit);
  CHECK_FALSE(hit);
  const std::string path = runs::mdn_cache_path(ae, eps);
  REQUIRE(std::filesystem::exists(path));
  const auto second = runs::cached_mdn_episodes(ae, eps, hs, &hit);
  CHECK(hit);
  REQUIRE(second.size() == 2);
  CHECK(second[1].latent == direct[1].latent);
  CHECK(second[1].hand == direct[1].hand);
  CHECK(first[0].target[1] == direct[0].target[1]);
  // other episodes or another checkpoint: another key
  std::vector<const data::Episode*> other{&ds.episodes[0], &ds.episodes[2]};
  CHECK(runs::mdn_cache_path(ae, other) != path);
  testutil::write_file(ae.checkpoint, "weights v2");
  CHECK(runs::mdn_cache_path(ae, eps) != path);
  testutil::write_file(ae.checkpoint, "weights v1");
  // a damaged file (one flipped latent byte, then a truncated one) is recomputed and rewritten
  std::string bytes = testutil::read_file(path);
  bytes[40] ^= 0x5a;
  testutil::write_file(path, bytes);
  const auto repaired = runs::cached_mdn_episodes(ae, eps, hs, &hit);
  CHECK_FALSE(hit);
  CHECK(repaired[0].latent == direct[0].latent);
  testutil::write_file(path, bytes.substr(0, 100));
  runs::cached_mdn_episodes(ae, eps, hs, &hit);
  CHECK_FALSE(hit);
  runs::cached_mdn_episodes(ae, eps, hs, &hit);
  CHECK(hit);
}

TEST_CASE("the palm cosine is 0 for a zero prediction and NaN for a non-finite one, not a plausible 90 degrees", "[grasp_math]") {
  namespace E = teleintent::eval;
  const float up[3] = {0.f, 0.f, 1.f};
  CHECK(E::palm_cosine({0, 0, 2}, up) == Approx(1));
  CHECK(E::palm_cosine({0, 0, -1}, up) == Approx(-1));
  CHECK(E::palm_cosine({1, 0, 1}, up) == Approx(std::sqrt(0.5)));
  CHECK(E::palm_cosine({0, 0, 0}, up) == 0.0);
  CHECK(std::isnan(E::palm_cosine({std::nan(""), 0, 1}, up)));
  CHECK(std::isnan(E::palm_cosine({INFINITY, 0, 0}, up)));
  const float bad[3] = {0.f, NAN, 1.f};
  CHECK(std::isnan(E::palm_cosine({0, 0, 1}, bad)));
  // and a NaN mean is written as nan in the tables
  CHECK(teleintent::tables::fmt(std::nan(""), 4) == "nan");
}
