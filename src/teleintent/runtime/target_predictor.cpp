#include "teleintent/runtime/target_predictor.h"

#include <torch/torch.h>

#include <algorithm>
#include <array>
#include <cmath>

#include <yaml-cpp/yaml.h>

#include "teleintent/baselines/goal_posterior.h"
#include "teleintent/core/config.h"
#include "teleintent/core/error.h"
#include "teleintent/core/run_dir.h"
#include "teleintent/dist/beta.h"
#include "teleintent/models/beta_lstm.h"
#include "teleintent/runtime/fused.h"
#include "teleintent/runs/beta_seq_run.h"
#include "teleintent/runs/blended_run.h"
#include "teleintent/runs/mdn_run.h"

namespace teleintent::runtime {

const char* stale_reason_name(StaleReason r) {
  switch (r) {
    case StaleReason::kNone: return "";
    case StaleReason::kNoSample: return "no sample yet";
    case StaleReason::kUntracked: return "untracked";
    case StaleReason::kNan: return "nan";
    case StaleReason::kLate: return "late";
    case StaleReason::kMissing: return "missing";
    case StaleReason::kNoCamera: return "no camera";
  }
  return "";
}

HandSample episode_sample(const data::Episode& ep, int64_t t) { return data::episode_feature_sample(ep, t); }

namespace {


torch::Tensor param(torch::nn::Module& m, const std::string& name) {
  for (const auto& p : m.named_parameters())
    if (p.key() == name) return p.value().detach().to(torch::kFloat).contiguous();
  throw Error("runtime: the trained module has no parameter '" + name + "'");
}

FusedDense dense_of(torch::nn::Linear& l, bool relu) {
  const auto w = l->weight.detach().contiguous(), b = l->bias.detach().contiguous();
  return FusedDense(w.size(1), w.size(0), w.data_ptr<float>(), b.data_ptr<float>(), relu);
}

bool finite3(const data::Vec3& v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

}  // namespace

struct TargetPredictor::Impl {
  Backend backend;
  runs::BetaSeqRun lstm;
  runs::BlendedRun blend;
  std::unique_ptr<data::FeatureExtractor> fx;  // the training features (data/features.h)
  bool use_grab = false, use_vel = false, use_pos = false, use_yaw = false, use_palm = false;
  int K = 0, L = 0, F = 0, max_obs = 0;
  double k_max = 100;
  // fused path
  FusedLstm flstm;
  FusedDense fc1, fc2, out, b1, b2, b3;
  // buffers (sized at load)
  std::vector<float> x, x0, d1, d2, raw, bin, bh1, bh2, blog;
  std::array<float, models::kBlendPoolGate> gate{};  // pool: the gate's inputs
  std::array<float, 2> pw{};                         // pool: w_lstm, w_base
  std::vector<float> ring;  // libtorch path: the last L rows
  std::vector<torch::Tensor> state;  // libtorch path, look-back 0: the recurrent state
  // scene (sized at reset)
  std::vector<double> u, lo, hi;
  std::vector<float> obstacle_feats;
  double sx = 0, sy = 0;
  std::unique_ptr<baselines::GoalPosterior> gp;
  int64_t n = 0;
  double last_time = 0;
  TargetPrediction pred;
  bool has_scene = false;

  data::Scene scene;

  void lstm_forward_fused() {
    if (L == 0) {
      flstm.step(x.data(), 1);
    } else {
      if (n == 0) {  // the first L windows start before the episode: their leading rows repeat sample 0
        for (int e = 0; e < L; ++e) {
          flstm.reset_slot(e);
          for (int r = 0; r < L - 1 - e; ++r) flstm.step_slot(x.data(), e);
        }
      }
      flstm.step(x.data(), L);
    }
    const int slot = L == 0 ? 0 : static_cast<int>(n % L);
    fc1.forward(flstm.h(slot), d1.data());
    fc2.forward(d1.data(), d2.data());
    out.forward(d2.data(), raw.data());
    if (L > 0) flstm.reset_slot(slot);  // now the window ending L samples ahead
  }

  void lstm_forward_torch() {
    torch::NoGradGuard ng;
    auto& m = *lstm.model;
    torch::Tensor y;
    if (L == 0) {
      y = m.forward_step(torch::from_blob(x.data(), {1, 1, F}), state);
    } else {
      if (n == 0)
        for (int r = 0; r < L; ++r) std::copy(x.begin(), x.end(), ring.begin() + r * F);
      else {
        std::copy(ring.begin() + F, ring.end(), ring.begin());
        std::copy(x.begin(), x.end(), ring.end() - F);
      }
      y = m.forward_last(torch::from_blob(ring.data(), {1, L, F})).reshape({2});
    }
    const auto yc = y.contiguous();
    raw[0] = yc.data_ptr<float>()[0], raw[1] = yc.data_ptr<float>()[1];
  }

  // The fused path's copies of the Beta-LSTM's weights and its buffers.
  void load_fused(models::BetaLstmImpl& m) {
    const auto wih = param(*m.lstm, "weight_ih_l0"), whh = param(*m.lstm, "weight_hh_l0"),
               bih = param(*m.lstm, "bias_ih_l0"), bhh = param(*m.lstm, "bias_hh_l0");
    flstm = FusedLstm(F, whh.size(1), wih.data_ptr<float>(), whh.data_ptr<float>(), bih.data_ptr<float>(),
                      bhh.data_ptr<float>(), std::max(1, L));
    flstm.reset_all();
    fc1 = dense_of(m.fc1, true);
    fc2 = dense_of(m.fc2, true);
    out = dense_of(m.out, false);
    d1.resize(fc1.out());
    d2.resize(fc2.out());
  }

  // BlendedMlpImpl::forward with `pool`, in float: the gate's two weights
  // (softplus as torch's, linear above 20), then the weighted log-probabilities.
  void pool_forward() {
    const size_t off = static_cast<size_t>(blend.model->options.baseline_offset());
    models::blend_pool_gate(bin.data(), K, static_cast<int64_t>(off), gate.data());
    b1.forward(gate.data(), bh1.data());
    b2.forward(bh1.data(), bh2.data());
    b3.forward(bh2.data(), pw.data());
    for (float& w : pw) w = w > 20.f ? w : std::log1p(std::exp(w));
    constexpr float kFloor = models::BlendedMlpImpl::kBaselineFloor;
    for (int k = 0; k < K; ++k)
      blog[k] = pw[0] * std::log(std::max(bin[size_t(k)], kFloor)) + pw[1] * std::log(std::max(bin[off + size_t(k)], kFloor));
  }

  void blended_forward() {
    const auto& o = blend.model->options;
    if (backend == Backend::kFused && o.pool()) {
      pool_forward();
    } else if (backend == Backend::kFused) {
      b1.forward(bin.data(), bh1.data());
      b2.forward(bh1.data(), bh2.data());
      b3.forward(bh2.data(), blog.data());
      if (o.residual())  // as BlendedMlpImpl::forward, in float
        for (int k = 0; k < K; ++k)
          blog[k] += std::log(std::max(bin[size_t(o.baseline_offset() + k)], models::BlendedMlpImpl::kBaselineFloor));
    } else {
      torch::NoGradGuard ng;
      const auto y = blend.model->forward(torch::from_blob(bin.data(), {1, static_cast<int64_t>(bin.size())})).contiguous();
      std::copy_n(y.data_ptr<float>(), K, blog.data());
    }
    double mx = -1e300, z = 0;
    for (int k = 0; k < K; ++k) mx = std::max(mx, double(blog[k]));
    for (int k = 0; k < K; ++k) z += pred.blended_p[k] = std::exp(double(blog[k]) - mx);
    int best = 0;
    for (int k = 0; k < K; ++k) {
      pred.blended_p[k] /= z;
      if (pred.blended_p[k] > pred.blended_p[best]) best = k;
    }
    pred.choice = best;
  }

  const TargetPrediction& hold(StaleReason r) {
    pred.stale = true;
    pred.reason = r;
    return pred;
  }

  const TargetPrediction& accept(const HandSample& s) {
    fx->row(s, x.data());
    for (int j = 0; j < F; ++j) x[j] = (x[j] - lstm.norm.mean[j]) / lstm.norm.stdev[j];
    if (backend == Backend::kFused) lstm_forward_fused();
    else lstm_forward_torch();
    // Beta head in float, as training computes it
    const float m = 1.0f / (1.0f + std::exp(-raw[0]));
    const float k = static_cast<float>(2.0 + (k_max - 2.0) * (1.0 / (1.0 + std::exp(-double(raw[1])))));
    const float a = 1.0f + m * (k - 2.0f), b = 1.0f + (1.0f - m) * (k - 2.0f);
    pred.alpha = a, pred.beta = b;
    pred.raw[0] = raw[0], pred.raw[1] = raw[1];
    for (int i = 0; i < K; ++i) pred.lstm_p[i] = std::max(0.0, dist::betainc(a, b, hi[i]) - dist::betainc(a, b, lo[i]));
    const baselines::Point2 e{s.effector[0], s.effector[1]};
    if (n == 0) gp->reset(e);
    const auto& bp = n == 0 ? gp->posterior() : gp->update(e);
    for (int i = 0; i < K; ++i) pred.baseline_p[i] = bp[i];
    // blended input: [lstm_p | alpha, beta / k_max | baseline | u | obstacles | effector - start]
    float* o = bin.data();
    for (int i = 0; i < K; ++i) *o++ = static_cast<float>(pred.lstm_p[i]);
    *o++ = static_cast<float>(a / k_max);
    *o++ = static_cast<float>(b / k_max);
    for (int i = 0; i < K; ++i) *o++ = static_cast<float>(pred.baseline_p[i]);
    for (int i = 0; i < K; ++i) *o++ = static_cast<float>(u[i]);
    o = std::copy(obstacle_feats.begin(), obstacle_feats.end(), o);
    *o++ = static_cast<float>(e.x - sx);
    *o++ = static_cast<float>(e.y - sy);
    blended_forward();
    pred.time = s.time;
    pred.stale = false;
    pred.reason = StaleReason::kNone;
    last_time = s.time;
    pred.steps = ++n;
    return pred;
  }
};

TargetPredictor::TargetPredictor(const std::string& dir, Backend backend) : impl_(std::make_unique<Impl>()) {
  auto& I = *impl_;
  I.backend = backend;
  I.blend = runs::load_blended_run(dir);
  I.lstm = runs::load_beta_seq_run(I.blend.lstm_run);
  runs::check_blend_lstm(I.blend, I.lstm);
  auto* beta_lstm = dynamic_cast<models::BetaLstmImpl*>(I.lstm.model.get());
  if (backend == Backend::kFused && !(I.lstm.kind->fused_runtime && beta_lstm))
    throw ConfigError(I.blend.lstm_run + ": a " + I.lstm.kind->name +
                      " run has no fused run-time path; use the libtorch backend (--backend libtorch or auto)");
  // the libtorch backend is the reference: torch::nn::LSTM's own forward
  if (backend == Backend::kLibtorch && beta_lstm) beta_lstm->options.fused(false);
  I.lstm.model->eval();
  I.blend.model->eval();
  const auto& spec = I.lstm.cfg.data.features;
  I.fx = std::make_unique<data::FeatureExtractor>(spec, I.lstm.num_objects);
  using FK = data::FeatureExtractor::Kind;
  I.use_grab = I.fx->uses(FK::kGrab);
  I.use_vel = I.fx->uses(FK::kHandVelocity);
  I.use_pos = I.fx->uses(FK::kHandPositionAbs) || I.fx->uses(FK::kHandPositionRel);
  I.use_yaw = I.fx->uses(FK::kHandYaw);
  I.use_palm = I.fx->uses(FK::kPalmNormal);
  I.K = I.lstm.num_objects;
  if (I.K > kMaxObjects) throw DataError(dir + ": " + std::to_string(I.K) + " objects; the run-time predictor supports up to 8");
  I.F = I.lstm.norm.dim();
  I.L = I.lstm.cfg.data.lookback;
  I.k_max = I.lstm.cfg.data.k_max;
  I.max_obs = I.blend.cfg.blend.max_obstacles;
  if (backend == Backend::kFused) I.load_fused(*beta_lstm);
  I.b1 = dense_of(I.blend.model->fc1, true);
  I.b2 = dense_of(I.blend.model->fc2, true);
  I.b3 = dense_of(I.blend.model->out, false);
  I.x.resize(I.F);
  I.raw.resize(2);
  I.bin.resize(static_cast<size_t>(I.blend.dim));
  I.bh1.resize(I.b1.out());
  I.bh2.resize(I.b2.out());
  I.blog.resize(static_cast<size_t>(I.K));
  I.ring.resize(static_cast<size_t>(std::max(1, I.L) * I.F));
}

TargetPredictor::~TargetPredictor() = default;
TargetPredictor::TargetPredictor(TargetPredictor&&) noexcept = default;

void TargetPredictor::reset(const data::Scene& scene) {
  auto& I = *impl_;
  if (static_cast<int>(scene.objects.size()) != I.K)
    throw DataError("runtime: the scene has " + std::to_string(scene.objects.size()) + " objects, the model was trained on " +
                    std::to_string(I.K));
  if (!scene.has_line) throw DataError("runtime: the scene has no object line (a pick_place scene is needed)");
  {
    const double dx = scene.line[1][0] - scene.line[0][0], dy = scene.line[1][1] - scene.line[0][1];
    if (!(dx * dx + dy * dy > 1e-12))  // also false for NaN ends
      throw DataError("runtime: the scene's object line needs two distinct, finite ends");
  }
  I.scene = scene;
  I.fx->reset(scene);
  I.u.clear();
  for (const auto& o : scene.objects) {
    const auto& a = scene.line[0];
    const auto& b = scene.line[1];
    const double dx = b[0] - a[0], dy = b[1] - a[1];
    I.u.push_back(((o.x - a[0]) * dx + (o.y - a[1]) * dy) / (dx * dx + dy * dy));
  }
  dist::cell_edges(I.u, I.lo, I.hi);
  I.sx = scene.start[0], I.sy = scene.start[1];
  I.obstacle_feats.clear();
  for (int m = 0; m < I.max_obs; ++m) {
    if (m < static_cast<int>(scene.obstacles.size())) {
      const auto& o = scene.obstacles[m];
      I.obstacle_feats.insert(I.obstacle_feats.end(),
                              {static_cast<float>(o.x - I.sx), static_cast<float>(o.y - I.sy), o.radius, 1.f});
    } else {
      I.obstacle_feats.insert(I.obstacle_feats.end(), {0.f, 0.f, 0.f, 0.f});
    }
  }
  std::vector<baselines::Point2> goals;
  for (const auto& o : scene.objects) goals.push_back({o.x, o.y});
  I.gp = std::make_unique<baselines::GoalPosterior>(goals, I.blend.baseline_beta);
  I.flstm.reset_all();
  I.state.clear();
  I.n = 0;
  I.last_time = 0;
  I.pred = TargetPrediction{};
  I.pred.K = I.K;
  for (int k = 0; k < I.K; ++k) I.pred.lstm_p[k] = I.pred.baseline_p[k] = I.pred.blended_p[k] = 1.0 / I.K;
  I.has_scene = true;
}

const TargetPrediction& TargetPredictor::step(const HandSample& s) {
  auto& I = *impl_;
  if (!I.has_scene) throw Error("runtime: step() before reset(scene)");
  // only the fields the models read must be finite
  if (!std::isfinite(s.time) || !std::isfinite(s.effector[0]) || !std::isfinite(s.effector[1]) ||
      (I.use_grab && !std::isfinite(s.grab)) || (I.use_yaw && !std::isfinite(s.yaw)) ||
      (I.use_vel && !finite3(s.velocity)) || (I.use_pos && !finite3(s.position)) || (I.use_palm && !finite3(s.palm_normal)))
    return I.hold(StaleReason::kNan);
  if (!s.tracked) return I.hold(StaleReason::kUntracked);
  if (I.n > 0 && s.time <= I.last_time) return I.hold(StaleReason::kLate);
  return I.accept(s);
}

const TargetPrediction& TargetPredictor::missing(double) { return impl_->hold(StaleReason::kMissing); }
const TargetPrediction& TargetPredictor::last() const { return impl_->pred; }
int TargetPredictor::num_objects() const { return impl_->K; }
int TargetPredictor::lookback() const { return impl_->L; }
Backend TargetPredictor::backend() const { return impl_->backend; }
const std::string& TargetPredictor::lstm_run() const { return impl_->blend.lstm_run; }
double TargetPredictor::trained_rate_hz() const { return impl_->lstm.rate_hz; }

namespace {
// runs::mdn_has_fused_path of an LSTM-MDN run's stored config.
bool mdn_reads_mask(const std::string& run_dir) {
  try {
    return !runs::mdn_has_fused_path(config::resolve<runs::MdnRunConfig>(YAML::LoadFile(run_dir + "/config.yaml")).model);
  } catch (const std::exception&) {
    return false;  // the loader reports a bad config
  }
}
}  // namespace

Backend default_backend(const std::string& run_dir) {
  const std::string kind = run_model_kind(run_dir);
  if (kind == "lstm_mdn") return mdn_reads_mask(run_dir) ? Backend::kLibtorch : Backend::kFused;
  if (kind != runs::BlendedModelConfig{}.kind) return Backend::kFused;
  const auto seq = runs::load_blended_run(run_dir).lstm_run;
  return runs::run_kind(seq, runs::ModelTask::kTargetSequence).fused_runtime ? Backend::kFused : Backend::kLibtorch;
}

Backend parse_backend(const std::string& name, const std::string& run_dir) {
  if (name == "fused") return Backend::kFused;
  if (name == "libtorch") return Backend::kLibtorch;
  if (name == "auto") return default_backend(run_dir);
  throw ConfigError("--backend: expected auto|fused|libtorch, got '" + name + "'");
}

}  // namespace teleintent::runtime
