#include "teleintent/runtime/grasp_predictor.h"

#include <torch/torch.h>

#include <cmath>

#include "teleintent/core/error.h"
#include "teleintent/train/mdn_task.h"

namespace teleintent::runtime {

struct GraspPredictor::Impl {
  train::MdnRun run;
  int S = 7;
  int64_t H = 0, W = 0, F = 0;
  double depth_scale = 2.0;
  torch::Tensor frame, feats, hand;  // (1,1,1,H,W), (S, F) ring, (S, 9) ring
  int64_t n = 0;
  double last_time = 0;
  data::Vec3 origin{};
  GraspPrediction pred;

  const GraspPrediction& hold(StaleReason r) {
    pred.stale = true;
    pred.reason = r;
    return pred;
  }
};

GraspPredictor::GraspPredictor(const std::string& dir) : impl_(std::make_unique<Impl>()) {
  auto& I = *impl_;
  I.run = train::load_mdn_run(dir);
  I.S = I.run.window;
  I.H = I.W = I.run.autoencoder.model->options.image();
  I.F = I.run.autoencoder.model->options.feature();
  I.depth_scale = I.run.autoencoder.cfg.data.depth_scale_m;
  I.frame = torch::zeros({1, 1, 1, I.H, I.W});
  I.feats = torch::zeros({I.S, I.F});
  I.hand = torch::zeros({I.S, 9});
}

GraspPredictor::~GraspPredictor() = default;
GraspPredictor::GraspPredictor(GraspPredictor&&) noexcept = default;

void GraspPredictor::reset() {
  auto& I = *impl_;
  I.n = 0;
  I.last_time = 0;
  I.pred = GraspPrediction{};
}

int GraspPredictor::window() const { return impl_->S; }
int64_t GraspPredictor::image() const { return impl_->H; }
const GraspPrediction& GraspPredictor::missing(double) { return impl_->hold(StaleReason::kMissing); }

const GraspPrediction& GraspPredictor::step(const HandSample& s, const uint16_t* depth, int64_t height, int64_t width) {
  auto& I = *impl_;
  auto finite3 = [](const data::Vec3& v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); };
  if (!depth || height != I.H || width != I.W) return I.hold(StaleReason::kMissing);
  if (!std::isfinite(s.time) || !finite3(s.velocity) || !finite3(s.position) || !finite3(s.palm_normal))
    return I.hold(StaleReason::kNan);
  if (!s.tracked) return I.hold(StaleReason::kUntracked);
  if (I.n > 0 && s.time <= I.last_time) return I.hold(StaleReason::kLate);
  torch::NoGradGuard ng;
  auto& ae = I.run.autoencoder.model;
  // the new frame's CNN features only; the window's earlier ones are in the ring
  float* fp = I.frame.data_ptr<float>();
  const float k = static_cast<float>(1.0 / (1000.0 * I.depth_scale));
  for (int64_t p = 0; p < I.H * I.W; ++p) fp[p] = depth[p] * k;
  const auto f = ae->frame_features(I.frame).reshape({I.F});
  if (I.n == 0) I.origin = s.position;
  const auto& v = s.velocity;
  const auto& q = s.position;
  const auto& nrm = s.palm_normal;
  const float raw[9] = {v[0], v[1], v[2], q[0] - I.origin[0], q[1] - I.origin[1], q[2] - I.origin[2], nrm[0], nrm[1], nrm[2]};
  const auto hrow = torch::empty({9});
  float* hp = hrow.data_ptr<float>();
  for (int j = 0; j < 9; ++j) hp[j] = (raw[j] - I.run.hand_mean[j]) / I.run.hand_std[j];
  if (I.n == 0) {
    I.feats.copy_(f.unsqueeze(0).expand({I.S, I.F}));
    I.hand.copy_(hrow.unsqueeze(0).expand({I.S, 9}));
  } else {
    I.feats = torch::cat({I.feats.narrow(0, 1, I.S - 1), f.unsqueeze(0)});
    I.hand = torch::cat({I.hand.narrow(0, 1, I.S - 1), hrow.unsqueeze(0)});
  }
  const auto lat = ae->latent(I.feats.unsqueeze(0));  // (1, latent)
  I.run.model->eval();
  const auto [mraw, palm] = I.run.model->forward(lat, I.hand.unsqueeze(0));
  const auto head = dist::mdn_head(mraw, I.run.cfg.model.components, I.run.cfg.model.scale_floor);
  auto m = dist::to_mixture(head, 0);
  for (int c = 0; c < m.components(); ++c) {
    m.mean[2 * c] *= double(I.W), m.mean[2 * c + 1] *= double(I.H);
    m.scale[2 * c] *= double(I.W), m.scale[2 * c + 1] *= double(I.H);
  }
  auto& P = I.pred;
  P.mixture = m;
  P.mean = m.mean_point();
  const int top = m.top_component();
  P.top = {m.mean[2 * top], m.mean[2 * top + 1]};
  const auto pc = palm.contiguous();
  for (int j = 0; j < 3; ++j) P.palm[j] = pc.data_ptr<float>()[j];
  P.time = s.time;
  P.stale = false;
  P.reason = StaleReason::kNone;
  I.last_time = s.time;
  P.steps = ++I.n;
  return P;
}

}  // namespace teleintent::runtime
