#include "teleintent/runtime/grasp_predictor.h"

#include <torch/torch.h>

#include <cmath>

#include "teleintent/core/error.h"
#include "teleintent/runtime/fused.h"
#include "teleintent/runs/mdn_run.h"

namespace teleintent::runtime {

struct GraspPredictor::Impl {
  runs::MdnRun run;
  int S = 7;
  int64_t H = 0, W = 0, F = 0;
  runs::FrameInput input;  // depth frame -> the autoencoder's input image (table input: per camera)
  bool input_needs_camera = false;
  torch::Tensor frame, feats, hand;  // (1,1,1,H,W), (S, F) ring, (S, D) ring
  std::vector<torch::Tensor> maps;   // `scene: mask` with an autoencoder with skips: (S, c, h, w) rings of encoder maps
  data::GraspHandSet hand_set = data::GraspHandSet::kCamera;
  int D = 11;  // hand features per sample (data/grasp_hand.h)
  data::GraspCamera camera;
  bool have_camera = false;
  int64_t n = 0;
  double last_time = 0;
  data::Vec3 origin{};
  GraspPrediction pred;
  Backend backend = Backend::kFused;
  int64_t mask_grid = 0;  // > 0: a `scene: mask` run (libtorch backend)
  bool on_object = false;  // set_on_object: decode the window's mask each step
  // fused path: layers and every buffer, sized at construction
  std::vector<FusedConv2d> conv;
  FusedDense efc, fc, mdn, palm;
  FusedLstm enc_fwd, enc_bwd, hand_lstm;
  std::vector<float> img, img4, act[4], feat_ring, hand_ring, joint, z, raw, pn;
  int K = 5;
  double scale_floor = 0;

  void build_fused();
  void step_fused(const float* hrow);
  void push_frame();
  void decode_on_object();
  // the window's mean encoder maps for a decoder with skips, each (1, c, h, w); none otherwise
  std::vector<torch::Tensor> window_skips() const {
    std::vector<torch::Tensor> batch;  // the rings as a batch of one window: (1, S, c, h, w)
    for (const auto& m : maps) batch.push_back(m.unsqueeze(0));
    return models::ConvBiLstmAutoencoderImpl::window_skips(batch);
  }
  bool frames_needed() const { return run.cfg.model.encoder || on_object; }

  const GraspPrediction& hold(StaleReason r) {
    pred.stale = true;
    pred.reason = r;
    return pred;
  }
  // After pred.mixture and pred.palm are set: the point estimates and the step bookkeeping.
  const GraspPrediction& finish(double time) {
    pred.palm = data::grasp_palm_to_world(hand_set, camera, pred.palm);  // from the palm head's frame
    pred.mean = pred.mixture.mean_point();
    const int top = pred.mixture.top_component();
    pred.top = {pred.mixture.mean[2 * top], pred.mixture.mean[2 * top + 1]};
    if (on_object) decode_on_object();
    pred.time = time;
    pred.stale = false;
    pred.reason = StaleReason::kNone;
    last_time = time;
    pred.steps = ++n;
    return pred;
  }
};

namespace {
std::vector<float> values(const torch::Tensor& t) {
  const auto c = t.detach().to(torch::kFloat32).contiguous();
  return std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
}
FusedDense dense(const torch::nn::Linear& l, bool relu) {
  const auto w = values(l->weight), b = values(l->bias);
  return FusedDense(l->weight.size(1), l->weight.size(0), w.data(), b.data(), relu);
}
FusedLstm lstm_dir(const std::vector<torch::Tensor>& w, size_t first) {
  const auto wih = values(w[first]), whh = values(w[first + 1]), bih = values(w[first + 2]), bhh = values(w[first + 3]);
  return FusedLstm(w[first].size(1), w[first + 1].size(1), wih.data(), whh.data(), bih.data(), bhh.data(), 1);
}

// Conv weights and bias with the eval-mode BatchNorm after it folded in:
// w' = w g / sqrt(var + eps), b' = (b - mean) g / sqrt(var + eps) + beta.
std::pair<std::vector<float>, std::vector<float>> folded(const torch::nn::Conv2d& c, const torch::nn::BatchNorm2d& bn) {
  if (!bn) return {values(c->weight), values(c->bias)};
  const auto s = bn->weight / torch::sqrt(bn->running_var + bn->options.eps());
  const auto w = c->weight * s.view({-1, 1, 1, 1});
  const auto b = (c->bias - bn->running_mean) * s + bn->bias;
  return {values(w), values(b)};
}
}  // namespace

void GraspPredictor::Impl::build_fused() {
  auto& ae = run.autoencoder.model;
  const torch::nn::Conv2d layers[4] = {ae->e1, ae->e2, ae->e3, ae->e4};
  const torch::nn::BatchNorm2d norms[4] = {ae->be1, ae->be2, ae->be3, ae->be4};
  const bool s2d = ae->options.space_to_depth();
  int64_t c = s2d ? 4 : 1, h = s2d ? H / 2 : H, w = s2d ? W / 2 : W;
  for (int l = 0; l < 4; ++l) {
    const auto& o = layers[l]->options;
    const auto [wt, bs] = folded(layers[l], norms[l]);
    conv.emplace_back(c, o.out_channels(), o.kernel_size()->at(0), o.stride()->at(0),
                      c10::get<torch::ExpandingArray<2>>(o.padding())->at(0), h, w, wt.data(), bs.data(), true);
    act[l].assign(static_cast<size_t>(conv.back().out_size()), 0.0f);
    c = o.out_channels(), h = conv.back().out_h(), w = conv.back().out_w();
  }
  efc = dense(ae->efc, ae->options.feature_relu());
  const auto ew = ae->enc_lstm->all_weights();  // forward then reverse direction
  enc_fwd = lstm_dir(ew, 0);
  enc_bwd = lstm_dir(ew, 4);
  auto& m = run.model;
  hand_lstm = lstm_dir(m->hand_lstm->all_weights(), 0);
  fc = dense(m->fc, true);
  mdn = dense(m->mdn, false);
  palm = dense(m->palm, false);
  K = static_cast<int>(run.cfg.model.components);
  scale_floor = run.cfg.model.scale_floor;
  img.assign(static_cast<size_t>(H * W), 0.0f);
  if (s2d) img4.assign(static_cast<size_t>(H * W), 0.0f);
  feat_ring.assign(static_cast<size_t>(S * F), 0.0f);
  hand_ring.assign(static_cast<size_t>(S * D), 0.0f);
  joint.assign(static_cast<size_t>(fc.in()), 0.0f);
  z.assign(static_cast<size_t>(fc.out()), 0.0f);
  raw.assign(static_cast<size_t>(5 * K), 0.0f);
  pn.assign(3, 0.0f);
  pred.mixture.logits.assign(K, 0.0);
  pred.mixture.mean.assign(2 * K, 0.0);
  pred.mixture.scale.assign(2 * K, 0.0);
}

// The new frame (in img) and hand row -> pred, with the buffers above only.
void GraspPredictor::Impl::step_fused(const float* hrow) {
  // false: the MDN reads no latent (a hand-only model, or a mask-prior one whose mask is its prior only)
  const bool encoder = run.cfg.model.encoder && mask_grid == 0;
  const float* x = img.data();
  if (encoder && !img4.empty()) {  // space-to-depth: channel 2 i + j holds the pixels (2 y + i, 2 x + j)
    const int64_t h2 = H / 2, w2 = W / 2;
    for (int64_t i = 0; i < 2; ++i)
      for (int64_t j = 0; j < 2; ++j)
        for (int64_t y = 0; y < h2; ++y)
          for (int64_t xx = 0; xx < w2; ++xx) img4[((2 * i + j) * h2 + y) * w2 + xx] = img[(2 * y + i) * W + 2 * xx + j];
    x = img4.data();
  }
  for (int l = 0; l < 4 && encoder; ++l) {
    conv[l].forward(x, act[l].data());
    x = act[l].data();
  }
  float* feat_new = feat_ring.data() + (S - 1) * F;
  float* hand_new = hand_ring.data() + (S - 1) * D;
  if (n == 0) {
    if (encoder) efc.forward(x, feat_ring.data());
    std::copy_n(hrow, D, hand_ring.data());
    for (int s = 1; s < S; ++s) {
      std::copy_n(feat_ring.data(), F, feat_ring.data() + s * F);
      std::copy_n(hrow, D, hand_ring.data() + s * D);
    }
  } else {
    std::memmove(feat_ring.data(), feat_ring.data() + F, sizeof(float) * (S - 1) * F);
    std::memmove(hand_ring.data(), hand_ring.data() + D, sizeof(float) * (S - 1) * D);
    if (encoder) efc.forward(x, feat_new);
    std::copy_n(hrow, D, hand_new);
  }
  // encoder BiLSTM over the window: forward direction's last step, reverse direction's first
  enc_fwd.reset_all();
  enc_bwd.reset_all();
  hand_lstm.reset_all();
  for (int s = 0; s < S; ++s) {
    if (encoder) {
      enc_fwd.step(feat_ring.data() + s * F, 1);
      enc_bwd.step(feat_ring.data() + (S - 1 - s) * F, 1);
    }
    hand_lstm.step(hand_ring.data() + s * D, 1);
  }
  const int64_t He = encoder ? enc_fwd.hidden() : 0, Hh = hand_lstm.hidden();
  if (encoder) {
    std::copy_n(enc_fwd.h(0), He, joint.data());
    std::copy_n(enc_bwd.h(0), He, joint.data() + He);
  }
  std::copy_n(hand_lstm.h(0), Hh, joint.data() + 2 * He);
  fc.forward(joint.data(), z.data());
  mdn.forward(z.data(), raw.data());
  palm.forward(z.data(), pn.data());
  const double norm = std::max(1e-6, std::sqrt(double(pn[0]) * pn[0] + double(pn[1]) * pn[1] + double(pn[2]) * pn[2]));
  auto& m = pred.mixture;
  for (int k = 0; k < K; ++k) {
    m.logits[k] = raw[k];
    m.mean[2 * k] = raw[K + 2 * k] * double(W);
    m.mean[2 * k + 1] = raw[K + 2 * k + 1] * double(H);
    for (int j = 0; j < 2; ++j) {
      const double r = raw[3 * K + 2 * k + j];
      const double sp = r > 20 ? r : std::log1p(std::exp(r));  // torch's softplus (threshold 20)
      m.scale[2 * k + j] = (sp + scale_floor) * double(j == 0 ? W : H);
    }
  }
  for (int j = 0; j < 3; ++j) pred.palm[j] = pn[j] / norm;
}

// The new frame (in `frame`) through the libtorch encoder CNN into the feature
// ring, and its encoder maps into the map rings when the decoder takes skips
// and a mask is decoded (scene: mask, on_object). The window's earlier frames
// are in the rings; before the start the first frame is repeated, as in training.
void GraspPredictor::Impl::push_frame() {
  torch::NoGradGuard ng;
  auto& ae = run.autoencoder.model;
  std::vector<torch::Tensor> fm;  // (1, 1, c, h, w) per level
  const auto f = ae->frame_features(frame, mask_grid > 0 || on_object ? &fm : nullptr).reshape({F});
  if (n == 0) {
    feats.copy_(f.unsqueeze(0).expand({S, F}));
    maps.clear();
    for (const auto& m : fm) maps.push_back(m[0].expand({S, m.size(2), m.size(3), m.size(4)}).contiguous());
    return;
  }
  feats = torch::cat({feats.narrow(0, 1, S - 1), f.unsqueeze(0)});
  for (size_t l = 0; l < fm.size(); ++l) maps[l] = torch::cat({maps[l].narrow(0, 1, S - 1), fm[l][0]});
}

// pred.on_object from pred.mixture and the window's decoded mask (as the
// grasp evaluation's mask method: Mixture2::map_pixel over the sigmoid mask).
void GraspPredictor::Impl::decode_on_object() {
  torch::NoGradGuard ng;
  auto& ae = run.autoencoder.model;
  const auto z = ae->latent(feats.unsqueeze(0));                                          // (1, latent)
  const auto mask = torch::sigmoid(ae->decode(z, S, window_skips()).select(1, -1)).contiguous();  // (1, 1, H, W)
  pred.on_object = pred.mixture.map_pixel(mask.data_ptr<float>(), int(H), int(W));
}

GraspPredictor::GraspPredictor(const std::string& dir, Backend backend) : impl_(std::make_unique<Impl>()) {
  auto& I = *impl_;
  I.backend = backend;
  I.run = runs::load_mdn_run(dir);
  I.mask_grid = runs::mdn_mask_grid(I.run.cfg.model, I.run.autoencoder);
  // docs/runtime.md: a `scene: mask` run with heads decodes each window's mask through libtorch
  if (!runs::mdn_has_fused_path(I.run.cfg.model) && backend == Backend::kFused)
    throw ConfigError(dir + ": an lstm_mdn run with model.scene: mask and attention heads has no fused run-time path; "
                      "use the libtorch backend (--backend libtorch or auto)");
  I.on_object = I.run.cfg.model.mask_prior;  // such a run's prediction is the on-object point
  I.S = I.run.window;
  I.H = I.W = I.run.autoencoder.model->options.image();
  I.F = I.run.autoencoder.model->options.feature();
  const auto& fd = I.run.autoencoder.cfg.data;
  I.input_needs_camera = I.frames_needed() && runs::FrameInput::needs_camera(fd);
  if (!I.input_needs_camera) I.input = runs::FrameInput(fd, {{}, {}, I.W, I.H});
  I.run.autoencoder.model->eval();
  I.frame = torch::zeros({1, 1, 1, I.H, I.W});
  I.feats = torch::zeros({I.S, I.F});
  I.hand_set = I.run.cfg.data.hand_set();
  I.D = data::grasp_hand_dim(I.hand_set);
  I.hand = torch::zeros({I.S, I.D});
  if (I.backend == Backend::kFused) I.build_fused();
}

GraspPredictor::~GraspPredictor() = default;
GraspPredictor::GraspPredictor(GraspPredictor&&) noexcept = default;

void GraspPredictor::reset() {
  auto& I = *impl_;
  I.n = 0;
  I.last_time = 0;
  auto& m = I.pred.mixture;
  for (auto* v : {&m.logits, &m.mean, &m.scale}) std::fill(v->begin(), v->end(), 0.0);  // keeps their capacity
  I.pred.time = 0, I.pred.mean = {}, I.pred.top = {}, I.pred.palm = {}, I.pred.on_object = {NAN, NAN};
  I.pred.stale = true, I.pred.reason = StaleReason::kNoSample, I.pred.steps = 0;
}

void GraspPredictor::set_on_object(bool on) {
  auto& I = *impl_;
  I.on_object = on;
  I.pred.on_object = {NAN, NAN};
  const auto& fd = I.run.autoencoder.cfg.data;
  I.input_needs_camera = I.frames_needed() && runs::FrameInput::needs_camera(fd);
  if (!I.input_needs_camera) I.input = runs::FrameInput(fd, {{}, {}, I.W, I.H});
  else if (I.have_camera) I.input = runs::FrameInput(fd, I.camera);
}

bool GraspPredictor::on_object() const { return impl_->on_object; }

int GraspPredictor::window() const { return impl_->S; }
int64_t GraspPredictor::image() const { return impl_->H; }
const std::string& GraspPredictor::run_dir() const { return impl_->run.dir; }
double GraspPredictor::trained_rate_hz() const { return impl_->run.rate_hz; }
const GraspPrediction& GraspPredictor::missing(double) { return impl_->hold(StaleReason::kMissing); }
bool GraspPredictor::needs_camera() const {
  return data::grasp_hand_needs_camera(impl_->hand_set) || impl_->input_needs_camera;
}

void GraspPredictor::set_camera(const data::GraspCamera& cam) {
  auto finite = [](const auto& a) {
    for (float x : a)
      if (!std::isfinite(x)) return false;
    return true;
  };
  if (!finite(cam.K) || !finite(cam.T_world_cam) || cam.K[0] <= 0 || cam.K[4] <= 0 || cam.K[8] != 1.0f)
    throw DataError("grasp predictor: camera K must be finite with fx, fy > 0 and K[2][2] = 1; T_world_cam finite");
  if (cam.width != impl_->W || cam.height != impl_->H)
    throw DataError("grasp predictor: camera of " + std::to_string(cam.width) + "x" + std::to_string(cam.height) +
                    ", the model takes " + std::to_string(impl_->W) + "x" + std::to_string(impl_->H) + " frames");
  impl_->camera = cam;
  if (impl_->input_needs_camera) impl_->input = runs::FrameInput(impl_->run.autoencoder.cfg.data, cam);
  impl_->have_camera = true;
}

const GraspPrediction& GraspPredictor::step(const HandSample& s, const uint16_t* depth, int64_t height, int64_t width) {
  auto& I = *impl_;
  auto finite3 = [](const data::Vec3& v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); };
  if (!depth || height != I.H || width != I.W) return I.hold(StaleReason::kMissing);
  if (!std::isfinite(s.time) || !finite3(s.velocity) || !finite3(s.position) || !finite3(s.palm_normal))
    return I.hold(StaleReason::kNan);
  if (!s.tracked) return I.hold(StaleReason::kUntracked);
  if (I.n > 0 && s.time <= I.last_time) return I.hold(StaleReason::kLate);
  if (I.input_needs_camera && !I.have_camera) return I.hold(StaleReason::kNoCamera);
  if (data::grasp_hand_needs_camera(I.hand_set)) {
    if (!I.have_camera) return I.hold(StaleReason::kNoCamera);
    if (!std::isfinite(s.effector[0]) || !std::isfinite(s.effector[1]) || !std::isfinite(s.effector[2]))
      return I.hold(StaleReason::kNan);
  }
  if (I.n == 0) I.origin = s.position;
  float hnorm[16];  // grasp_hand_dim <= 16
  data::grasp_hand_row(I.hand_set, {s.velocity, s.position, s.palm_normal, s.effector}, I.origin, I.camera, hnorm);
  for (int j = 0; j < I.D; ++j) hnorm[j] = (hnorm[j] - I.run.hand_mean[j]) / I.run.hand_std[j];
  auto& P = I.pred;
  if (I.backend == Backend::kFused) {
    I.input(depth, I.img.data());
    I.step_fused(hnorm);
    if (I.on_object) {  // the decoder's inputs through the libtorch encoder (no fused decoder)
      std::copy(I.img.begin(), I.img.end(), I.frame.data_ptr<float>());
      I.push_frame();
    }
    return I.finish(s.time);
  }
  torch::NoGradGuard ng;
  auto& ae = I.run.autoencoder.model;
  if (I.frames_needed()) {  // a hand-only run without the on-object point reads no frame: no encoder CNN
    I.input(depth, I.frame.data_ptr<float>());
    I.push_frame();
  }
  const auto hrow = torch::empty({I.D});
  std::copy_n(hnorm, I.D, hrow.data_ptr<float>());
  if (I.n == 0) I.hand.copy_(hrow.unsqueeze(0).expand({I.S, I.D}));
  else I.hand = torch::cat({I.hand.narrow(0, 1, I.S - 1), hrow.unsqueeze(0)});
  auto lat = I.run.cfg.model.encoder ? ae->latent(I.feats.unsqueeze(0)) : torch::empty({1, 0});  // (1, latent)
  if (I.mask_grid > 0) lat = runs::mask_cells(ae, lat, I.S, I.mask_grid, I.window_skips());  // (1, G*G)
  I.run.model->eval();
  const auto [mraw, palm] = I.run.model->forward(lat, I.hand.unsqueeze(0));
  const auto head = dist::mdn_head(mraw, I.run.cfg.model.components, I.run.cfg.model.scale_floor);
  auto m = dist::to_mixture(head, 0);
  for (int c = 0; c < m.components(); ++c) {
    m.mean[2 * c] *= double(I.W), m.mean[2 * c + 1] *= double(I.H);
    m.scale[2 * c] *= double(I.W), m.scale[2 * c + 1] *= double(I.H);
  }
  P.mixture = m;
  const auto pc = palm.contiguous();
  for (int j = 0; j < 3; ++j) P.palm[j] = pc.data_ptr<float>()[j];
  return I.finish(s.time);
}

}  // namespace teleintent::runtime
