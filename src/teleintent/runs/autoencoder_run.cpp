#include "teleintent/runs/autoencoder_run.h"

#include <algorithm>

#include <torch/torch.h>

#include "teleintent/core/config.h"
#include "teleintent/core/error.h"
#include "teleintent/core/hash.h"
#include "teleintent/core/rng.h"

namespace teleintent::runs {

std::vector<FrameWindow> make_frame_windows(const std::vector<const data::Episode*>& eps, int window, int stride) {
  std::vector<FrameWindow> w;
  for (size_t i = 0; i < eps.size(); ++i)
    for (int64_t end = window - 1; end < eps[i]->num_samples(); end += stride)
      w.push_back({static_cast<int32_t>(i), static_cast<int32_t>(end)});
  return w;
}

FrameInput::FrameInput(const FrameDataConfig& c, const data::GraspCamera& cam)
    : table_(needs_camera(c)), px_(cam.width * cam.height) {
  if (!table_) {
    k_ = static_cast<float>(1.0 / (1000.0 * c.depth_scale_m));
    return;
  }
  k_ = static_cast<float>(1.0 / (1000.0 * c.height_scale_m));
  table_mm_ = data::table_plane_depth(cam);
  for (auto& t : table_mm_) t *= 1000.0f;
}

void FrameInput::operator()(const uint16_t* depth, float* out) const {
  if (!table_) {
    for (int64_t p = 0; p < px_; ++p) out[p] = depth[p] * k_;
    return;
  }
  for (int64_t p = 0; p < px_; ++p) {
    const float t = table_mm_[p];
    out[p] = depth[p] != 0 && t > 0 ? (t - depth[p]) * k_ : 0.0f;
  }
}

int64_t common_frame_size(const std::vector<const data::Episode*>& eps) {
  if (eps.empty()) throw DataError("no episodes to take the depth frame size from");
  const int64_t n = eps[0]->grasp.height;
  for (const auto* e : eps)
    if (e->grasp.height != n || e->grasp.width != n)
      throw DataError("episode '" + e->name + "': depth frames of " + std::to_string(e->grasp.height) + "x" +
                      std::to_string(e->grasp.width) + ", expected " + std::to_string(n) + "x" + std::to_string(n) +
                      " as episode '" + eps[0]->name + "' (the autoencoder takes square frames of one size)");
  return n;
}

FrameBatch make_frame_batch(const std::vector<const data::Episode*>& eps, const std::vector<FrameWindow>& w,
                            const int64_t* idx, int64_t n, int window, const FrameDataConfig& input, int targets) {
  const auto& g0 = eps[0]->grasp;
  const int64_t H = g0.height, W = g0.width, px = H * W;
  TORCH_CHECK(targets >= 0 && targets <= window, "make_frame_batch: targets ", targets, " outside 0..", window);
  const int T = targets == 0 ? window : targets;
  FrameBatch b;
  b.x = torch::empty({n, window, 1, H, W});
  b.y = torch::empty({n, T, 1, H, W});
  float* x = b.x.data_ptr<float>();
  float* y = b.y.data_ptr<float>();
  FrameInput in;
  int32_t in_episode = -1;  // the episode `in` was made for (the table depth is per camera)
  for (int64_t i = 0; i < n; ++i) {
    const FrameWindow& fw = w[idx[i]];
    const auto& g = eps[fw.episode]->grasp;
    // a backstop for common_frame_size: another size would overrun the batch's rows
    if (g.height != H || g.width != W)
      throw DataError("episode '" + eps[fw.episode]->name + "': depth frames of " + std::to_string(g.height) + "x" +
                      std::to_string(g.width) + " in a batch of " + std::to_string(H) + "x" + std::to_string(W));
    if (fw.episode != in_episode) in = FrameInput(input, data::grasp_camera(*eps[fw.episode])), in_episode = fw.episode;
    for (int s = 0; s < window; ++s) {
      const int64_t f = fw.end - (window - 1) + s;
      in(g.depth.data() + f * px, x + (i * window + s) * px);
      if (s < window - T) continue;
      const uint8_t* m = g.mask.data() + f * px;
      float* yo = y + (i * T + s - (window - T)) * px;
      for (int64_t p = 0; p < px; ++p) yo[p] = m[p];
    }
  }
  b.rows = n;
  return b;
}

torch::Tensor decoded_targets(const FrameBatch& b, int64_t So) {
  const int64_t S = b.y.size(1);
  TORCH_CHECK(So <= S, "decoded_targets: ", So, " decoded steps, but the batch has only ", S, " masks");
  return So == S ? b.y : b.y.narrow(1, S - So, So);
}

torch::Tensor mask_loss(const std::string& loss, const torch::Tensor& logits, const torch::Tensor& y) {
  if (loss == "mse") return torch::mse_loss(torch::sigmoid(logits), y);
  const auto bce = torch::nn::functional::binary_cross_entropy_with_logits(logits, y);
  if (loss == "bce") return bce;
  // soft Dice per mask, 1 - (2 |p y| + 1) / (|p| + |y| + 1), averaged
  const auto p = torch::sigmoid(logits).flatten(2), t = y.flatten(2);
  const auto dice = 1 - (2 * (p * t).sum(2) + 1) / (p.sum(2) + t.sum(2) + 1);
  return bce + dice.mean();
}

namespace {
// plane (H, W) -> mirrored and/or shifted by (dx, dy) in place, zeros shifted in:
// out(i, j) = in(i - dy, flip ? W - 1 - (j - dx) : j - dx). By rows, not by
// pixel with a bounds test: it runs on every frame of every training batch,
// on the loader thread beside the two compute threads.
void move_plane(float* p, float* tmp, int64_t H, int64_t W, bool flip, int dx, int dy) {
  const int64_t j0 = std::clamp<int64_t>(dx, 0, W), j1 = std::clamp<int64_t>(W + dx, 0, W);  // columns with a source
  for (int64_t i = 0; i < H; ++i) {
    float* out = tmp + i * W;
    const int64_t si = i - dy;
    if (si < 0 || si >= H || j0 >= j1) {
      std::fill_n(out, W, 0.0f);
      continue;
    }
    const float* in = p + si * W;
    std::fill(out, out + j0, 0.0f);
    std::fill(out + j1, out + W, 0.0f);
    if (flip)  // out[j] = in[W - 1 - j + dx]: a reversed run
      std::reverse_copy(in + (W - j1 + dx), in + (W - j0 + dx), out + j0);
    else
      std::copy(in + (j0 - dx), in + (j1 - dx), out + j0);
  }
  std::copy_n(tmp, H * W, p);
}
}  // namespace

void augment_frame_batch(FrameBatch& b, const FrameDataConfig& c, uint64_t seed, int64_t epoch, const int64_t* window) {
  if (!c.flip && c.shift_px == 0) return;
  const int64_t n = b.x.size(0), H = b.x.size(3), W = b.x.size(4);
  std::vector<float> tmp(static_cast<size_t>(H * W));
  for (int64_t i = 0; i < n; ++i) {
    Rng rng(seed ^ (0xA06A0000ull + static_cast<uint64_t>(epoch) * 0x9E3779B97F4A7C15ull), static_cast<uint64_t>(window[i]));
    const bool flip = c.flip && rng.uniform() < 0.5;
    const int dx = c.shift_px ? static_cast<int>(rng.uniform_int(-c.shift_px, c.shift_px)) : 0;
    const int dy = c.shift_px ? static_cast<int>(rng.uniform_int(-c.shift_px, c.shift_px)) : 0;
    if (!flip && dx == 0 && dy == 0) continue;
    for (auto* t : {&b.x, &b.y}) {
      const int64_t S = t->size(1);  // y may hold fewer steps than x
      for (int64_t s = 0; s < S; ++s) move_plane(t->data_ptr<float>() + (i * S + s) * H * W, tmp.data(), H, W, flip, dx, dy);
    }
  }
}

AutoencoderRun load_autoencoder_run(const std::string& run_dir) {
  AutoencoderRun run;
  run.dir = run_dir;
  run.checkpoint = load_run_checkpoint(run_dir, ModelTask::kGraspEncoder, run.info, [&](torch::serialize::InputArchive& ar) {
    YAML::Node stored = YAML::Load(run.info.config_yaml);
    // runs from before these keys existed were trained with the first net on raw depth
    if (stored["model"] && !stored["model"]["space_to_depth"])
      for (const char* k : {"space_to_depth", "batch_norm", "coords", "decode_last"}) stored["model"][k] = false;
    if (stored["model"] && !stored["model"]["feature_relu"]) stored["model"]["feature_relu"] = true;
    if (stored["model"] && !stored["model"]["frame_chunk"]) stored["model"]["frame_chunk"] = 0;
    if (stored["model"] && !stored["model"]["skips"]) stored["model"]["skips"] = false;
    if (stored["data"] && !stored["data"]["input"]) stored["data"]["input"] = "depth";
    run.cfg = config::resolve<AutoencoderRunConfig>(stored);
    torch::serialize::InputArchive extra, model;
    ar.read("task", extra);
    c10::IValue v;
    extra.read("image", v);
    run.model = models::ConvBiLstmAutoencoder(run.cfg.model.options(v.toInt()));
    ar.read("model", model);
    load_module_checked(*run.model, model);
  });
  run.model->eval();
  for (auto& p : run.model->parameters()) p.set_requires_grad(false);  // frozen
  // The hash keys the feature cache. It is taken right after loading, and
  // cached_mdn_episodes checks the file against it again before using or
  // writing the cache, so a best.pt replaced later (a run still training) is
  // refused instead of filing old latents under a new key.
  run.checkpoint_hash = file_hash(run.checkpoint);
  warn_unfinished(run_dir, run.info, run.cfg.train.epochs, run.cfg.train.patience);
  return run;
}

}  // namespace teleintent::runs
