#include "teleintent/eval/grasp_eval.h"

#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "teleintent/baselines/grasp_ray.h"
#include "teleintent/core/error.h"
#include "teleintent/core/json.h"
#include "teleintent/core/plot.h"
#include "teleintent/core/run_dir.h"
#include "teleintent/data/grasp_hand.h"
#include "teleintent/data/h5_store.h"
#include "teleintent/dist/mixture.h"
#include "teleintent/core/table.h"
#include "teleintent/core/text.h"
#include "teleintent/eval/figures.h"
#include "teleintent/eval/meters.h"
#include "teleintent/eval/png_file.h"
#include "teleintent/eval/target_eval.h"
#include "teleintent/runs/loss_total.h"
#include "teleintent/runs/mdn_run.h"
#include "teleintent/runs/target_data.h"

namespace fs = std::filesystem;

namespace teleintent::eval {

using namespace teleintent::tables;

double palm_cosine(const std::array<double, 3>& p, const float truth[3]) {
  const double pn = std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
  const double tn = std::sqrt(double(truth[0]) * truth[0] + double(truth[1]) * truth[1] + double(truth[2]) * truth[2]);
  if (!std::isfinite(pn) || !std::isfinite(tn)) return std::numeric_limits<double>::quiet_NaN();
  return pn > 0 && tn > 0 ? (p[0] * truth[0] + p[1] * truth[1] + p[2] * truth[2]) / (pn * tn) : 0.0;
}

namespace {

// A method scored: its keys and labels, and the object segment it predicts
// at a step from the network's mixture (stored-pixel coordinates), the
// autoencoder's decoded mask of the step's window (H x W probabilities) and
// the ray baseline's segment of that step.
struct Method {
  const char* key;     // results.json
  const char* column;  // prefix of its curve-data columns
  const char* name;    // table rows
  const char* title;  // figure legends
  // Table 4.6 of the thesis scores the mixture mean (§4.2); it has no top-component row.
  const char* thesis_all;
  const char* thesis_before;
  int (*segment)(const data::Episode& e, const dist::Mixture2& m, const float* mask, int ray);
};
int mean_segment(const data::Episode& e, const dist::Mixture2& m, const float*, int) {
  const auto mp = m.mean_point();
  return baselines::segment_from_pixel(e, mp[0], mp[1]);
}
int top_segment(const data::Episode& e, const dist::Mixture2& m, const float*, int) {
  const int top = m.top_component();
  return baselines::segment_from_pixel(e, m.mean[2 * top], m.mean[2 * top + 1]);
}
// The scene encoder as a prior over where a grasp can land: the pixel that
// maximises the mixture density times the decoded mask's object probability
// (the most probable on-object pixel; docs/grasp.md).
int mask_segment(const data::Episode& e, const dist::Mixture2& m, const float* mask, int) {
  const auto p = m.map_pixel(mask, int(e.grasp.height), int(e.grasp.width));
  return baselines::segment_from_pixel(e, p[0], p[1]);
}
int ray_segment(const data::Episode&, const dist::Mixture2&, const float*, int ray) { return ray; }

// The methods scored, in table order; a method is one more line here. The
// paired table compares the first with the last (network - ray) and the
// mask posterior with the first.
const std::vector<Method> kMethods = {
    {"mixture_mean", "mean", "Network (mixture mean)", "network (mixture mean)", "50.1", "39.5", mean_segment},
    {"top_component", "top", "Network (top component)", "network (top component)", "-", "-", top_segment},
    {"mask_posterior", "mask", "Network x encoder mask", "network x encoder mask", "-", "-", mask_segment},
    {"ray_baseline", "ray", "Ray baseline", "ray baseline", "58.1", "36.9", ray_segment}};

size_t method_index(const std::string& key) {
  for (size_t m = 0; m < kMethods.size(); ++m)
    if (key == kMethods[m].key) return m;
  throw Error("grasp evaluation: no method '" + key + "'");
}

struct EpisodeEval {
  const data::Episode* e = nullptr;
  int64_t T = 0, tc = 0;                 // steps, contact step (>= 1)
  std::vector<double> tau_all, tau_before;  // per step: (t - t0) / (t_end - t0) and (t - t0) / (t_contact - t0), from time
  std::vector<std::vector<int>> seg;     // per method (kMethods order), per step: the predicted segment
  std::vector<double> cosine;            // per step: palm-normal cosine similarity
  std::vector<double> cosine_current;    // per step: the same for the measured palm normal (baseline)
  std::vector<dist::Mixture2> mixture;   // per step, in stored-pixel coordinates
  std::vector<std::array<double, 3>> palm;
};

// Mixture over image-size units -> stored-pixel coordinates.
dist::Mixture2 to_pixels(dist::Mixture2 m, double W, double H) {
  for (int k = 0; k < m.components(); ++k) {
    m.mean[2 * k] *= W, m.mean[2 * k + 1] *= H;
    m.scale[2 * k] *= W, m.scale[2 * k + 1] *= H;
  }
  return m;
}

// World point -> continuous stored-image coordinates; false behind the camera.
bool project(const data::GraspData& g, const std::array<double, 3>& p, double& u, double& v) {
  const auto& T = g.T_world_cam;  // camera -> world
  const double d[3] = {p[0] - T[3], p[1] - T[7], p[2] - T[11]};
  double c[3];
  for (int i = 0; i < 3; ++i) c[i] = T[0 * 4 + i] * d[0] + T[1 * 4 + i] * d[1] + T[2 * 4 + i] * d[2];
  if (c[2] <= 1e-6) return false;
  u = g.K[0] * c[0] / c[2] + g.K[2];
  v = g.K[4] * c[1] / c[2] + g.K[5];
  return true;
}

// The sum of the per-epoch seconds (column 6) of a run's metrics.csv, as
// the table's "train s": "0.0" when the file is absent, "-" with a warning
// naming the file and line when a row's seconds are not a finite number >= 0
// (an edited or damaged log; the checkpoint it describes is checked apart).
std::string training_seconds(const std::string& run_dir) {
  const std::string path = run_dir + "/metrics.csv";
  std::ifstream in(path);
  std::string line;
  double s = 0;
  std::getline(in, line);
  for (int64_t n = 2; std::getline(in, line); ++n) {
    std::stringstream ls(line);
    std::string f;
    for (int i = 0; i < 6 && std::getline(ls, f, ','); ++i) {
      if (i != 5) continue;
      char* stop = nullptr;
      const double v = std::strtod(f.c_str(), &stop);
      if (f.empty() || *stop != '\0' || !std::isfinite(v) || v < 0) {
        spdlog::warn("{} line {}: seconds '{}' is not a finite number >= 0; its run's training time is shown as -",
                     path, n, printable(f));
        return "-";
      }
      s += v;
    }
  }
  return fmt(s, 1);
}


// ---- OpenCV drawing ---------------------------------------------------------

constexpr int kScale = 3;  // 100x100 -> 300x300 tiles

cv::Mat depth_tile(const data::GraspData& g, int64_t f) {
  const int H = static_cast<int>(g.height), W = static_cast<int>(g.width);
  cv::Mat d(H, W, CV_16U, const_cast<uint16_t*>(g.depth.data() + f * H * W)), d8, col;
  double lo = 0, hi = 0;
  cv::minMaxLoc(d, &lo, &hi, nullptr, nullptr, d > 0);
  d.convertTo(d8, CV_8U, -200.0 / std::max(1.0, hi - lo), 230.0 + 200.0 * lo / std::max(1.0, hi - lo));  // near = bright
  d8.setTo(0, d == 0);
  cv::cvtColor(d8, col, cv::COLOR_GRAY2BGR);
  cv::resize(col, col, cv::Size(W * kScale, H * kScale), 0, 0, cv::INTER_NEAREST);
  return col;
}

cv::Mat gray_tile(const float* img, int H, int W) {
  cv::Mat f(H, W, CV_32F, const_cast<float*>(img)), g8, col;
  f.convertTo(g8, CV_8U, 255.0);
  cv::cvtColor(g8, col, cv::COLOR_GRAY2BGR);
  cv::resize(col, col, cv::Size(W * kScale, H * kScale), 0, 0, cv::INTER_NEAREST);
  return col;
}

cv::Point px(double u, double v) { return {static_cast<int>(std::lround(u * kScale)), static_cast<int>(std::lround(v * kScale))}; }

void label(cv::Mat& m, const std::string& s, cv::Scalar colour = cv::Scalar(255, 255, 255)) {
  cv::putText(m, s, {6, 18}, cv::FONT_HERSHEY_SIMPLEX, 0.5, colour, 1, cv::LINE_AA);
}

void draw_mixture(cv::Mat& img, const dist::Mixture2& m, bool weights_text) {
  const auto w = m.weights();
  for (int k = 0; k < m.components(); ++k) {
    const cv::Point c = px(m.mean[2 * k], m.mean[2 * k + 1]);
    const int thick = 1 + static_cast<int>(std::lround(3 * w[k]));
    for (double n : {1.0, 2.0})
      cv::ellipse(img, c, cv::Size(std::max(1, int(n * m.scale[2 * k] * kScale)), std::max(1, int(n * m.scale[2 * k + 1] * kScale))),
                  0, 0, 360, cv::Scalar(0, 220, 0), n == 1.0 ? thick : 1, cv::LINE_AA);
    if (weights_text && w[k] >= 0.02) {
      char buf[16];
      std::snprintf(buf, sizeof buf, "%.2f", w[k]);
      cv::putText(img, buf, c + cv::Point(6, -6), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 255, 0), 1, cv::LINE_AA);
    }
  }
}

void overlay_density(cv::Mat& img, const dist::Mixture2& m, int H, int W) {
  const auto d = m.density_image(H, W);
  const float mx = *std::max_element(d.begin(), d.end());
  cv::Mat a(H, W, CV_32F, const_cast<float*>(d.data())), big;
  cv::resize(a / std::max(mx, 1e-20f), big, img.size(), 0, 0, cv::INTER_LINEAR);
  for (int i = 0; i < img.rows; ++i)
    for (int j = 0; j < img.cols; ++j) {
      const float al = 0.7f * big.at<float>(i, j);
      auto& p = img.at<cv::Vec3b>(i, j);
      p = cv::Vec3b(static_cast<uchar>(p[0] * (1 - al)), static_cast<uchar>(p[1] * (1 - al) + 255 * al),
                    static_cast<uchar>(p[2] * (1 - al)));
    }
}

void arrow(cv::Mat& img, const data::GraspData& g, const std::array<double, 3>& from, const std::array<double, 3>& dir,
           double len, cv::Scalar colour) {
  double u0, v0, u1, v1;
  const std::array<double, 3> to{from[0] + len * dir[0], from[1] + len * dir[1], from[2] + len * dir[2]};
  if (project(g, from, u0, v0) && project(g, to, u1, v1))
    cv::arrowedLine(img, px(u0, v0), px(u1, v1), colour, 2, cv::LINE_AA, 0, 0.25);
}

std::array<double, 3> d3(const data::Vec3& v) { return {v[0], v[1], v[2]}; }


// The runs and data scored and each episode's per-step predictions.
struct GraspScoring {
  std::string mdn_dir, file;
  runs::MdnRun mdn;
  data::Dataset ds;
  std::vector<const data::Episode*> eps;
  int64_t H = 0, W = 0, K = 0;
  std::vector<EpisodeEval> ev;
  std::vector<size_t> methods;  // the scored kMethods indices (eval.mask_posterior drops the mask method)
  bool with_mask = true;        // eval.mask_posterior: decode every window's mask
  double nll_sum = 0, mse_sum = 0;
  int64_t rows = 0;
};

// One episode's per-step segments (mixture mean, top component, ray), palm cosine and mixture.
void predict_grasp_episode(GraspScoring& s, const runs::MdnEpisode& in, const data::Episode& e, EpisodeEval& x) {
  x.e = &e;
  x.T = e.num_samples();
  x.tc = std::clamp<int64_t>(e.grasp.contact_step, 1, x.T - 1);
  x.tau_all = normalised_time(e.time, x.T, x.T - 1);
  x.tau_before = normalised_time(e.time, x.T, x.tc);
  const auto tr = runs::predict_mdn(s.mdn, in);
  const auto head = dist::mdn_head(tr.raw, s.K, s.mdn.cfg.model.scale_floor);
  const auto target = torch::tensor({in.target[0], in.target[1]}).expand({x.T, 2});
  s.nll_sum += dist::mdn_nll(head, target).sum().item<double>();
  const auto truth = torch::tensor({in.palm[0], in.palm[1], in.palm[2]});
  s.mse_sum += (tr.palm - truth).pow(2).sum(1).sum().item<double>();
  s.rows += x.T;
  const auto ray = baselines::ray_baseline(e);
  const float* pp = tr.palm.data_ptr<float>();
  // the decoded mask of every window, full resolution: (T, H*W), when the mask method is scored
  auto& ae = s.mdn.autoencoder;
  const auto masks = s.with_mask ? runs::prepare_mdn_episodes(ae.model, {&e}, s.mdn.cfg.data.hand_set(), ae.cfg.data.window,
                                                              ae.cfg.data, ae.model->options.image())[0].latent
                                 : std::vector<float>{};
  const int64_t px = s.with_mask ? s.H * s.W : 0;
  const auto hs = s.mdn.cfg.data.hand_set();
  const auto cam = data::grasp_camera(e);
  const auto& cw = e.grasp.contact_palm_normal;
  const std::array<float, 3> truth_w{cw[0], cw[1], cw[2]};
  x.seg.assign(kMethods.size(), {});
  for (int64_t t = 0; t < x.T; ++t) {
    const auto m = to_pixels(dist::to_mixture(head, t), double(s.W), double(s.H));
    for (size_t k : s.methods) x.seg[k].push_back(kMethods[k].segment(e, m, masks.data() + t * px, ray[t]));
    // the palm head's frame (data::grasp_palm_label) back to the world
    const auto p = data::grasp_palm_to_world(hs, cam, {pp[3 * t], pp[3 * t + 1], pp[3 * t + 2]});
    x.cosine.push_back(palm_cosine(p, truth_w.data()));
    x.cosine_current.push_back(palm_cosine(data::sensor_dir_to_world(e.hand_palm_normal[t]), truth_w.data()));
    x.palm.push_back(p);
    x.mixture.push_back(m);
  }
}

void load_and_predict(const GraspEvalRunConfig& cfg, GraspScoring& s) {
  const auto& ec = cfg.eval;
  s.mdn_dir = resolve_run(ec.mdn_run, cfg.common.runs_dir, "lstm_mdn", "mdn_run");
  s.mdn = runs::load_mdn_run(s.mdn_dir);
  auto& ae = s.mdn.autoencoder;
  s.file = ec.file.empty() ? ae.cfg.data.file : ec.file;
  spdlog::info("scoring {} ({} split) with LSTM-MDN {} on the frozen encoder {}", s.file, ec.split, s.mdn_dir, ae.dir);
  s.ds = data::read_dataset(s.file, true);
  runs::warn_other_rate(s.mdn_dir, s.mdn.rate_hz, s.file, s.ds.info.rate_hz);
  if (s.ds.info.scenario != data::Scenario::kGrasp)
    throw DataError(s.file + ": scenario is '" + data::scenario_name(s.ds.info.scenario) +
                    "', the grasp evaluation needs grasp");
  s.eps = runs::pick(s.ds, split_names(s.ds, ec.split, s.file));
  if (s.eps.empty()) throw DataError(s.file + ": no episodes to score");
  with_file(s.file, [&] { runs::check_frame_size(ae, s.eps); });
  for (const auto* e : s.eps)
    if (e->num_samples() < std::max(2, ae.cfg.data.window))
      throw DataError(s.file + ": episode '" + e->name + "' has " + std::to_string(e->num_samples()) +
                      " samples; scoring needs at least the autoencoder window (" + std::to_string(ae.cfg.data.window) + ")");
  s.H = s.eps[0]->grasp.height, s.W = s.eps[0]->grasp.width;
  s.K = s.mdn.cfg.model.components;
  s.with_mask = ec.mask_posterior;
  if (s.mdn.cfg.model.mask_prior && !s.with_mask)
    throw ConfigError("config key 'eval.mask_posterior': " + s.mdn_dir +
                      " was trained with model.mask_prior, so its prediction is the mask posterior; expected true");
  for (size_t m = 0; m < kMethods.size(); ++m)
    if (s.with_mask || m != method_index("mask_posterior")) s.methods.push_back(m);
  const auto inputs = runs::mdn_model_inputs(s.mdn.cfg.model, ae, s.eps, s.mdn.cfg.data.hand_set());
  s.ev.resize(s.eps.size());
  for (size_t i = 0; i < s.eps.size(); ++i) predict_grasp_episode(s, inputs[i], *s.eps[i], s.ev[i]);
}

// Meters of one per-step value over an episode's steps, all episode
// (tau = t / t_end) and before contact (tau = t / t_contact), times from the clock.
struct PhaseMeters {
  EpisodeRateMeter all, before;
  BinCurveMeter curve_all, curve_before;
  explicit PhaseMeters(int bins) : curve_all(bins), curve_before(bins) {}
  void add_episode(const EpisodeEval& x, int bins, const std::function<bool(int64_t)>& ok) {
    for (int64_t t = 0; t < x.T; ++t) {
      const bool v = ok(t);
      all.add(v);
      curve_all.add(tau_bin(x.tau_all[t], bins), v);
      if (t < x.tc) before.add(v), curve_before.add(tau_bin(x.tau_before[t], bins), v);
    }
    all.end_episode(), before.end_episode(), curve_all.end_episode(), curve_before.end_episode();
  }
};

// Method m's segment correct rates, all episode and before contact, with their curves.
GraspMethodScore score_grasp_method(const GraspScoring& s, size_t m, const GraspEvalRunConfig& cfg) {
  const auto& ec = cfg.eval;
  const auto seed = static_cast<uint64_t>(cfg.common.seed);
  PhaseMeters pm(ec.bins);
  for (const auto& x : s.ev) pm.add_episode(x, ec.bins, [&](int64_t t) { return x.seg[m][t] == x.e->grasp.segment; });
  GraspMethodScore sc;
  sc.key = kMethods[m].key;
  sc.method = kMethods[m].name;
  sc.thesis_all = kMethods[m].thesis_all, sc.thesis_before = kMethods[m].thesis_before;
  sc.all = pm.all.interval(seed, ec.bootstrap);
  sc.before = pm.before.interval(seed, ec.bootstrap);
  sc.episode_all = pm.all.rates(), sc.episode_before = pm.before.rates();
  sc.curve_all = pm.curve_all.curve(), sc.curve_before = pm.curve_before.curve();
  return sc;
}

// Correct rates (all episode, before contact) per method, network - ray
// paired over episodes, and the palm cosine.
void score_grasp(const GraspScoring& s, const GraspEvalRunConfig& cfg, GraspEvalResult& res) {
  const auto& ec = cfg.eval;
  const auto seed = static_cast<uint64_t>(cfg.common.seed);
  for (size_t m : s.methods) res.methods.push_back(score_grasp_method(s, m, cfg));
  for (const auto& x : s.ev) res.episode_names.push_back(x.e->name);
  res.seed = seed, res.bootstrap = ec.bootstrap;
  const auto& net = res.methods.front();
  const auto& ray = res.methods.back();
  res.mean_minus_ray_all = paired_difference(net.episode_all, ray.episode_all, seed, ec.bootstrap);
  res.mean_minus_ray_before = paired_difference(net.episode_before, ray.episode_before, seed, ec.bootstrap);
  res.network = s.mdn.cfg.model.mask_prior ? "mask_posterior" : "mixture_mean";
  for (const auto& own : res.methods) {
    if (own.key != res.network) continue;
    res.network_minus_ray_all = paired_difference(own.episode_all, ray.episode_all, seed, ec.bootstrap);
    res.network_minus_ray_before = paired_difference(own.episode_before, ray.episode_before, seed, ec.bootstrap);
  }
  for (const auto& mask : res.methods) {
    if (mask.key != "mask_posterior") continue;
    res.mask_scored = true;
    res.mask_minus_mean_all = paired_difference(mask.episode_all, net.episode_all, seed, ec.bootstrap);
    res.mask_minus_mean_before = paired_difference(mask.episode_before, net.episode_before, seed, ec.bootstrap);
  }
  std::vector<double> cos_ep, cur_ep;
  BinCurveMeter cos_curve(ec.bins);
  for (const auto& x : s.ev) {
    cos_ep.push_back(stats::mean(x.cosine)), cur_ep.push_back(stats::mean(x.cosine_current));
    for (int64_t t = 0; t < x.T; ++t) cos_curve.add(tau_bin(x.tau_all[t], ec.bins), x.cosine[t]);
    cos_curve.end_episode();
  }
  res.cosine = stats::bootstrap_mean(cos_ep, seed, ec.bootstrap);
  res.cosine_current = stats::bootstrap_mean(cur_ep, seed, ec.bootstrap);
  res.angle_deg = std::acos(std::clamp(res.cosine.estimate, -1.0, 1.0)) * 180.0 / M_PI;
  res.cosine_curve = cos_curve.curve();
}

// Autoencoder scores on the scored episodes' windows (same stride as training):
// its training loss, the thesis's MSE of the sigmoid masks, and the MSE of the
// mean-mask predictor (the per-pixel average of the training split's masks),
// which an autoencoder that ignores its input would match.
AutoencoderScores autoencoder_scores(runs::AutoencoderRun& ae, const std::vector<const data::Episode*>& eps,
                                     const std::vector<const data::Episode*>& train) {
  torch::NoGradGuard ng;
  AutoencoderScores r;
  const int64_t px = eps.empty() ? 0 : eps[0]->grasp.height * eps[0]->grasp.width;
  std::vector<double> mean(static_cast<size_t>(px), 0.0);
  int64_t frames = 0;
  for (const auto* e : train) {
    if (e->grasp.height * e->grasp.width != px) continue;
    for (size_t i = 0; i < e->grasp.mask.size(); ++i) mean[i % px] += e->grasp.mask[i];
    frames += e->num_samples();
  }
  for (auto& m : mean) m = frames ? m / frames : NAN;
  const auto mean_t = torch::tensor(std::vector<float>(mean.begin(), mean.end())).view({1, 1, 1, eps[0]->grasp.height, -1});
  const auto w = runs::make_frame_windows(eps, ae.cfg.data.window, ae.cfg.data.stride);
  std::vector<int64_t> idx(w.size());
  for (size_t i = 0; i < w.size(); ++i) idx[i] = static_cast<int64_t>(i);
  double mse = 0, mean_mse = 0;
  const auto total = runs::batched_loss_total(0, static_cast<int64_t>(w.size()), 32, [&](int64_t s, int64_t n) {
    const auto b = runs::make_frame_batch(eps, w, idx.data() + s, n, ae.cfg.data.window, ae.cfg.data,
                                          static_cast<int>(ae.model->decoded_steps(ae.cfg.data.window)));
    const auto logits = ae.model->forward(b.x);
    const auto y = runs::decoded_targets(b, logits.size(1));
    mse += torch::mse_loss(torch::sigmoid(logits), y).item<double>() * n;
    mean_mse += (y - mean_t).pow(2).mean().item<double>() * n;
    return runs::mask_loss(ae.cfg.model.loss, logits, y).item<double>();
  });
  if (total.weight <= 0) return r;
  r.loss = total.sum / total.weight;
  r.mse = mse / total.weight;
  r.mean_mask_mse = mean_mse / total.weight;
  return r;
}

// LSTM-MDN train-set NLL and MSE with dropout off (the checkpoint's training loss has dropout on).
std::pair<double, double> mdn_train_losses(GraspScoring& s) {
  if (s.ds.splits.train.empty()) return {NAN, NAN};
  const auto tin = runs::mdn_model_inputs(s.mdn.cfg.model, s.mdn.autoencoder, runs::pick(s.ds, s.ds.splits.train),
                                          s.mdn.cfg.data.hand_set());
  double ns = 0, ms = 0;
  int64_t nr = 0;
  for (const auto& m : tin) {
    const auto tr = runs::predict_mdn(s.mdn, m);
    const auto head = dist::mdn_head(tr.raw, s.K, s.mdn.cfg.model.scale_floor);
    ns += dist::mdn_nll(head, torch::tensor({m.target[0], m.target[1]}).expand({m.T, 2})).sum().item<double>();
    ms += (tr.palm - torch::tensor({m.palm[0], m.palm[1], m.palm[2]})).pow(2).sum(1).sum().item<double>();
    nr += m.T;
  }
  return {ns / nr, ms / nr};
}

// Tables 4.4, 4.5, 4.6, the palm cosine and the Figs. 4.4/4.5 data, in report order.
std::vector<Table> grasp_tables(const GraspScoring& s, const GraspEvalResult& res, const GraspEvalConfig& ec,
                                std::pair<double, double> train_loss) {
  const auto& ae = s.mdn.autoencoder;
  const auto& mdn = s.mdn;
  const std::string n_eps = std::to_string(res.episodes) + " " + ec.split + " episodes";
  Table t44{"Table 4.4 - training results of the CNN-BiLSTM autoencoder",
            {"Model", "Epochs", "Best epoch", "Batch size", "Train set loss", "Validation loss", "Test set loss",
             "Test MSE", "Training time (s)", "Thesis epochs", "Thesis train loss", "Thesis test loss"},
            {},
            "Loss: " + ae.cfg.model.loss + " of the sigmoid masks per pixel. Train set loss: mean training loss of the best "
            "epoch; validation loss: early-stopping set; test set loss and MSE (the thesis's loss): the " + n_eps +
            ", windows of " + std::to_string(ae.cfg.data.window) + " every " + std::to_string(ae.cfg.data.stride) +
            " frames. Mean-mask predictor: the training split's per-pixel mean mask, whatever the input; an "
            "autoencoder that has learned nothing matches its MSE."};
  t44.rows.push_back({"Autoencoder", std::to_string(ae.info.epochs_run), std::to_string(ae.info.state.best_epoch),
                      std::to_string(ae.cfg.train.batch_size), fmt(ae.info.state.best_train_loss, 6),
                      fmt(ae.info.state.best_val, 6), fmt(res.ae.loss, 6), fmt(res.ae.mse, 6),
                      training_seconds(ae.dir), "165", "5.43E-05", "1.20E-04"});
  t44.rows.push_back({"Mean-mask predictor", "-", "-", "-", "-", "-", "-", fmt(res.ae.mean_mask_mse, 6), "-", "-", "-", "-"});
  Table t45{"Table 4.5 - training results of the LSTM-MDN",
            {"Model", "Epochs", "Best epoch", "Batch size", "Train NLL", "Train MSE", "Test NLL", "Test MSE",
             "Training time (s)", "Thesis epochs", "Thesis train NLL / MSE", "Thesis test NLL / MSE"},
            {},
            "NLL of the contact pixel in image-size units (x / W, y / H) under the mixture; MSE: squared error of the palm "
            "normal (sum over x, y, z). Both per step with dropout off, train = the train split, test = the " + n_eps +
            ". The thesis's NLL has another scale (its pixel units are not given)." +
                std::string(s.mdn.cfg.model.mask_prior
                                ? " This network was trained on the mixture x the decoded mask (model.mask_prior): both "
                                  "NLLs are of its mixture alone, not of the masked density it was trained on."
                                : "")};
  t45.rows.push_back({"LSTM-MDN", std::to_string(mdn.info.epochs_run), std::to_string(mdn.info.state.best_epoch),
                      std::to_string(mdn.cfg.train.batch_size), fmt(train_loss.first, 4), fmt(train_loss.second, 6),
                      fmt(res.test_nll, 4), fmt(res.test_mse, 6), training_seconds(mdn.dir), "45",
                      "-0.6562 / 2.23E-04", "-0.2086 / 2.24E-04"});
  Table t46{"Table 4.6 - correct rate of the point-of-grasp prediction (segment)",
            {"Method", "All episode (%)", "95% CI low", "95% CI high", "Before contact (%)", "95% CI low", "95% CI high",
             "Thesis all (%)", "Thesis before (%)"},
            {},
            "A prediction is correct when its pixel, cast through the camera model against the scene's cylinders, hits "
            "the true segment (object x top/side, 8 segments); a miss is wrong. All episode: every step, tau = t / t_end; "
            "before contact: the steps before label/contact_step. Mean over the " + n_eps +
            " of each episode's correct fraction; percentile bootstrap over episodes (" + std::to_string(ec.bootstrap) +
            " resamples). The ray baseline has no prediction until the hand moves (counted wrong). Network x encoder mask: "
            "the pixel where the mixture density times the frozen autoencoder's decoded object mask of the step's window "
            "is largest (the most probable pixel on an object)." +
                std::string(s.mdn.cfg.model.mask_prior
                                ? " This network was trained on that product (model.mask_prior): its prediction is the "
                                  "'Network x encoder mask' row; its mixture alone is not meant to be read."
                                : "")};
  for (const auto& r : res.methods)
    t46.rows.push_back({r.method, pct(r.all.estimate), pct(r.all.lo), pct(r.all.hi), pct(r.before.estimate),
                        pct(r.before.lo), pct(r.before.hi), r.thesis_all, r.thesis_before});
  Table tc{"Palm-normal cosine similarity (Fig. 4.5)",
           {"Predictor", "Mean cosine", "95% CI low", "95% CI high", "Angle (deg)", "Thesis cosine", "Thesis angle (deg)"},
           {},
           "Cosine between the predicted palm normal and the palm normal at contact, every step, mean per episode then "
           "over the " + n_eps + ". Current palm normal (a baseline beyond the thesis): the measured palm normal of the "
           "step, sensor axes to world (x, -z, y), as the prediction."};
  auto deg = [](double c) { return std::acos(std::clamp(c, -1.0, 1.0)) * 180.0 / M_PI; };
  tc.rows.push_back({"LSTM-MDN", fmt(res.cosine.estimate, 4), fmt(res.cosine.lo, 4), fmt(res.cosine.hi, 4),
                     fmt(res.angle_deg, 2), "0.948", "18.55"});
  tc.rows.push_back({"Current palm normal", fmt(res.cosine_current.estimate, 4), fmt(res.cosine_current.lo, 4),
                     fmt(res.cosine_current.hi, 4), fmt(deg(res.cosine_current.estimate), 2), "-", "-"});
  Table tp{"Paired over episodes: network - ray baseline, and what the encoder mask adds (segment correct rate, points)",
           {"Comparison", "All episode", "95% CI low", "95% CI high", "Before contact", "95% CI low", "95% CI high"},
           {},
           "Mean over the same " + n_eps + " of the per-episode difference; percentile bootstrap over episodes. A lower "
           "bound above 0 means the first method is better on these episodes. The row ending in 'network (mixture mean)' "
           "is what the scene encoder's decoded mask adds to the same network." +
               std::string(res.network != "mixture_mean"
                               ? " The first row is this network's own prediction (model.mask_prior) against the ray."
                               : "")};
  auto paired = [&](const char* name, const stats::Interval& da, const stats::Interval& db) {
    tp.rows.push_back({name, pct(da.estimate), pct(da.lo), pct(da.hi), pct(db.estimate), pct(db.lo), pct(db.hi)});
  };
  if (res.network != "mixture_mean")  // this network's own prediction first
    paired((kMethods[method_index(res.network)].name + std::string(" - ray baseline")).c_str(), res.network_minus_ray_all,
           res.network_minus_ray_before);
  paired("Network (mixture mean) - ray baseline", res.mean_minus_ray_all, res.mean_minus_ray_before);
  if (res.mask_scored)
    paired("Network x encoder mask - network (mixture mean)", res.mask_minus_mean_all, res.mask_minus_mean_before);
  Table cv_{"Figures 4.4 and 4.5 data - per normalised-time bin", {"tau"}, {},
            "All-episode columns and the cosine use tau = t / t_end; before-contact columns tau = t / t_contact."};
  for (const char* phase : {"_all", "_before"})
    for (const auto& m : res.methods) cv_.header.push_back(std::string(kMethods[method_index(m.key)].column) + phase);
  cv_.header.push_back("palm_cosine");
  for (int b = 0; b < ec.bins; ++b) {
    std::vector<std::string> row{fmt((b + 0.5) / ec.bins, 3)};
    for (const auto& m : res.methods) row.push_back(fmt(m.curve_all[b], 4));
    for (const auto& m : res.methods) row.push_back(fmt(m.curve_before[b], 4));
    row.push_back(fmt(res.cosine_curve[b], 4));
    cv_.rows.push_back(row);
  }
  return {t44, t45, t46, tp, tc, cv_};
}

// Figs. 4.4a/b (correct rate per tau bin, one line per method) and 4.5 (palm cosine).
std::vector<std::string> plot_grasp_curves(const std::string& out, const GraspEvalResult& res, int nb) {
  std::vector<std::vector<double>> cols;
  std::vector<std::string> titles;
  for (const auto& m : res.methods) cols.push_back(m.curve_all);
  for (const auto& m : res.methods) cols.push_back(m.curve_before);
  cols.push_back(res.cosine_curve);
  for (const auto& m : res.methods) titles.push_back(kMethods[method_index(m.key)].title);
  write_columns(out, "fig_4_4.dat", bin_centres(nb), cols);
  const int n = static_cast<int>(titles.size());
  LineFigure a{"fig_4_4a_all_episode", "fig_4_4.dat", "Grasp-point correct rate, all episode time",
               "normalised time t / t_end", "correct rate"};
  LineFigure b{"fig_4_4b_before_contact", "fig_4_4.dat", "Grasp-point correct rate before contact",
               "normalised time t / t_contact", "correct rate"};
  add_method_series(a, 2, titles);
  add_method_series(b, 2 + n, titles);
  LineFigure c{"fig_4_5_palm_cosine", "fig_4_4.dat", "Cosine similarity of the palm-normal prediction",
               "normalised time t / t_end", "cosine similarity", "[*:1.02]"};
  c.key = "bottom left";
  c.series.push_back({2 + 2 * n, "mean per bin", 1, "w lp lw 2 lc rgb '#00b0c0'"});
  if (std::isfinite(res.cosine.estimate))
    c.extra_after = fmt(res.cosine.estimate, 4) + " w l lw 2 lc rgb '#d02020' title sprintf('overall mean %.3f (%.1f deg)', " +
                    fmt(res.cosine.estimate, 4) + ", " + fmt(res.angle_deg, 2) + ")";
  return {render_lines(out, a), render_lines(out, b), render_lines(out, c)};
}

// The example of Figs. 4.3, 4.6, 4.7: the named episode, else the first whose
// top component is right just before contact.
size_t grasp_example_index(const std::vector<EpisodeEval>& ev, const std::string& name) {
  for (size_t i = 0; i < ev.size(); ++i) {
    const auto& top = ev[i].seg[method_index("top_component")];
    const bool found = !name.empty() ? ev[i].e->name == name : top[ev[i].tc - 1] == ev[i].e->grasp.segment;
    if (found) return i;
  }
  if (!name.empty()) throw ConfigError("config key 'eval.example_episode': '" + name + "' is not among the scored episodes");
  return 0;
}

// Fig. 4.3: input / truth / reconstruction of the window ending at contact.
void fig_reconstruction(const std::string& out, runs::AutoencoderRun& ae, const EpisodeEval& x, int Hi, int Wi) {
  torch::NoGradGuard ng;
  const auto& g = x.e->grasp;
  const int S = ae.cfg.data.window;
  const std::vector<const data::Episode*> one{x.e};
  const std::vector<runs::FrameWindow> w{{0, static_cast<int32_t>(std::clamp<int64_t>(x.tc, S - 1, x.T - 1))}};
  const int64_t i0 = 0;
  const auto b = runs::make_frame_batch(one, w, &i0, 1, S, ae.cfg.data);
  const auto rec = torch::sigmoid(ae.model->forward(b.x)).contiguous();
  std::vector<cv::Mat> rows_img;
  for (int r = 0; r < 3; ++r) {
    std::vector<cv::Mat> tiles;
    for (int s = 0; s < S; ++s) {
      const int64_t f = w[0].end - (S - 1) + s;
      cv::Mat tile;
      const int64_t So = rec.size(1), sr = s - (S - So);  // decode_last: only the last mask is reconstructed
      if (r == 0) tile = depth_tile(g, f);
      else if (r == 2 && sr < 0) tile = cv::Mat::zeros(Hi * kScale, Wi * kScale, CV_8UC3);
      else tile = gray_tile((r == 1 ? b.y : rec).data_ptr<float>() + (r == 1 ? s : sr) * int64_t(Hi) * Wi, Hi, Wi);
      if (s == 0) label(tile, r == 0 ? "input depth" : r == 1 ? "ground truth" : "reconstruction", cv::Scalar(0, 200, 255));
      cv::rectangle(tile, {0, 0}, {tile.cols - 1, tile.rows - 1}, cv::Scalar(80, 80, 80));
      tiles.push_back(tile);
    }
    cv::Mat row;
    cv::hconcat(tiles, row);
    rows_img.push_back(row);
  }
  cv::Mat fig;
  cv::vconcat(rows_img, fig);
  write_png(out + "/fig_4_3_reconstruction.png", fig);
}

// Fig. 4.6: mixture over the depth frame, its density, palm normals (truth red, prediction blue).
void fig_mdn_example(const std::string& out, const EpisodeEval& x, int Hi, int Wi) {
  const auto& g = x.e->grasp;
  const int64_t t = x.tc / 2;
  const auto& m = x.mixture[t];
  cv::Mat left = depth_tile(g, t);
  draw_mixture(left, m, true);
  const auto mp = m.mean_point();
  cv::drawMarker(left, px(mp[0], mp[1]), cv::Scalar(0, 255, 255), cv::MARKER_CROSS, 14, 2);
  cv::drawMarker(left, px(g.contact_pixel[0], g.contact_pixel[1]), cv::Scalar(0, 0, 255), cv::MARKER_TILTED_CROSS, 14, 2);
  label(left, "mixture (green), mean (yellow), truth (red)");
  const auto d = m.density_image(Hi, Wi);
  const float mx = *std::max_element(d.begin(), d.end());
  cv::Mat df(Hi, Wi, CV_32F, const_cast<float*>(d.data())), d8, mid;
  cv::Mat(df / std::max(mx, 1e-20f)).convertTo(d8, CV_8U, 255.0);
  cv::applyColorMap(d8, mid, cv::COLORMAP_VIRIDIS);
  cv::resize(mid, mid, cv::Size(Wi * kScale, Hi * kScale), 0, 0, cv::INTER_LINEAR);
  label(mid, "density");
  cv::Mat right = depth_tile(g, t);
  const auto cp = d3(g.contact_point);
  arrow(right, g, cp, d3(g.contact_palm_normal), 0.08, cv::Scalar(0, 0, 255));
  arrow(right, g, cp, x.palm[t], 0.08, cv::Scalar(255, 80, 0));
  label(right, "palm normal: truth (red), prediction (blue)");
  cv::Mat fig;
  cv::hconcat(std::vector<cv::Mat>{left, mid, right}, fig);
  write_png(out + "/fig_4_6_mdn_example.png", fig);
}

// Fig. 4.7: the density over four instants up to contact, predicted palm normal from the palm (cyan).
void fig_density_sequence(const std::string& out, const EpisodeEval& x, int Hi, int Wi) {
  const auto& g = x.e->grasp;
  std::vector<cv::Mat> tiles;
  for (double f : {0.25, 0.5, 0.75, 1.0}) {
    const int64_t t = std::min<int64_t>(x.T - 1, static_cast<int64_t>(std::lround(f * x.tc)));
    cv::Mat tile = depth_tile(g, t);
    overlay_density(tile, x.mixture[t], Hi, Wi);
    draw_mixture(tile, x.mixture[t], true);
    arrow(tile, g, d3(x.e->effector_position[t]), x.palm[t], 0.08, cv::Scalar(255, 255, 0));
    char buf[64];
    std::snprintf(buf, sizeof buf, "t = %.2f s (%.0f%% of contact)", x.e->time[t] - x.e->time[0], 100 * f);
    label(tile, buf);
    tiles.push_back(tile);
  }
  cv::Mat fig;
  cv::hconcat(tiles, fig);
  write_png(out + "/fig_4_7_density_sequence.png", fig);
}

// results.json: the test losses, the palm cosines and each method's segment correct rates.
json::Json grasp_results_json(const GraspEvalResult& res) {
  using json::Json;
  Json methods = Json::object();
  auto rates = [](const std::vector<double>& v) {
    Json a = Json::array();
    for (double x : v) a.push_back(json::number(x));
    return a;
  };
  for (const auto& r : res.methods) {
    // per-episode rates (in episode_names' order): paired differences between evaluations of the same episodes
    methods[r.key] = {{"all", json::number(r.all.estimate)},
                         {"all_ci", json::pair(r.all.lo, r.all.hi)},
                         {"before_contact", json::number(r.before.estimate)},
                         {"before_contact_ci", json::pair(r.before.lo, r.before.hi)},
                         {"episode_all", rates(r.episode_all)},
                         {"episode_before", rates(r.episode_before)}};
  }
  auto paired = [](const stats::Interval& a, const stats::Interval& b) -> Json {
    return {{"all", json::number(a.estimate)},
            {"all_ci", json::pair(a.lo, a.hi)},
            {"before_contact", json::number(b.estimate)},
            {"before_contact_ci", json::pair(b.lo, b.hi)}};
  };
  return {{"episodes", res.episodes},
          {"steps", res.steps},
          {"episode_names", res.episode_names},
          {"bootstrap", {{"seed", res.seed}, {"resamples", res.bootstrap}}},
          {"test_nll", json::number(res.test_nll)},
          {"test_mse", json::number(res.test_mse)},
          {"autoencoder_test_loss", json::number(res.ae.loss, 8)},
          {"autoencoder_test_mse", json::number(res.ae.mse, 8)},
          {"mean_mask_test_mse", json::number(res.ae.mean_mask_mse, 8)},
          {"palm_cosine", json::number(res.cosine.estimate)},
          {"palm_cosine_ci", json::pair(res.cosine.lo, res.cosine.hi)},
          {"palm_angle_deg", json::number(res.angle_deg, 4)},
          {"palm_cosine_current", json::number(res.cosine_current.estimate)},
          {"methods", methods},
          {"mean_minus_ray", paired(res.mean_minus_ray_all, res.mean_minus_ray_before)},
          {"network", res.network},
          {"network_minus_ray", paired(res.network_minus_ray_all, res.network_minus_ray_before)},
          {"mask_minus_mean", res.mask_scored ? paired(res.mask_minus_mean_all, res.mask_minus_mean_before) : Json()}};
}

// REPORT.md and results.json.
void write_grasp_report(const std::string& out, const GraspScoring& s, const GraspEvalConfig& ec,
                        const std::vector<Table>& tables, const std::string& example, GraspEvalResult& res) {
  const std::string n_eps = std::to_string(res.episodes) + " " + ec.split + " episodes";
  std::string md = "# Point-of-grasp prediction: evaluation\n\nData: `" + s.file + "` (" + ec.split + " split, " + n_eps +
                   ", " + std::to_string(res.steps) + " steps).\nLSTM-MDN run: `" + s.mdn_dir + "`; autoencoder run: `" +
                   s.mdn.autoencoder.dir + "`; commit " + git_commit() + ".\n\n";
  for (size_t i = 0; i + 1 < tables.size(); ++i) md += tables[i].markdown() + "\n";  // all but the curve data
  if (ec.plots)
    md += "### Figures (example episode " + example + ")\n\n![Fig. 4.3](fig_4_3_reconstruction.png)\n"
          "![Fig. 4.4a](fig_4_4a_all_episode.png)\n![Fig. 4.4b](fig_4_4b_before_contact.png)\n"
          "![Fig. 4.5](fig_4_5_palm_cosine.png)\n![Fig. 4.6](fig_4_6_mdn_example.png)\n"
          "![Fig. 4.7](fig_4_7_density_sequence.png)\n";
  write_file_atomic(out + "/REPORT.md", md);
  res.files.push_back(out + "/REPORT.md");
  write_file_atomic(out + "/results.json", json::text(grasp_results_json(res)));
  res.files.push_back(out + "/results.json");
}

}  // namespace

// Load and predict, score, write the tables, the figures and the report.
GraspEvalResult evaluate_grasp(const GraspEvalRunConfig& cfg, const std::string& out) {
  const auto& ec = cfg.eval;
  GraspScoring s;
  load_and_predict(cfg, s);
  GraspEvalResult res;
  res.episodes = static_cast<int64_t>(s.ev.size());
  res.steps = s.rows;
  res.test_nll = s.nll_sum / s.rows;
  res.test_mse = s.mse_sum / s.rows;
  score_grasp(s, cfg, res);
  if (!ec.example_episode.empty()) grasp_example_index(s.ev, ec.example_episode);  // named, so checked, plots or not
  res.ae = autoencoder_scores(s.mdn.autoencoder, s.eps, runs::pick(s.ds, s.ds.splits.train));
  const auto tables = grasp_tables(s, res, ec, mdn_train_losses(s));
  res.files = write_tables(out, tables, {"table_4_4_autoencoder", "table_4_5_lstm_mdn",
                                          "table_4_6_correct_rate", "table_paired_network_ray", "table_palm_cosine",
                                          "fig_4_4_4_5_curves"});
  std::string example;
  if (ec.plots) {
    for (const auto& f : plot_grasp_curves(out, res, ec.bins)) res.files.push_back(f);
    const auto& x = s.ev[grasp_example_index(s.ev, ec.example_episode)];
    example = x.e->name;
    const int Hi = static_cast<int>(s.H), Wi = static_cast<int>(s.W);
    fig_reconstruction(out, s.mdn.autoencoder, x, Hi, Wi);
    fig_mdn_example(out, x, Hi, Wi);
    fig_density_sequence(out, x, Hi, Wi);
    for (const char* p : {"fig_4_3_reconstruction.png", "fig_4_6_mdn_example.png", "fig_4_7_density_sequence.png"})
      res.files.push_back(out + "/" + p);
  }
  write_grasp_report(out, s, ec, tables, example, res);
  return res;
}

}  // namespace teleintent::eval
