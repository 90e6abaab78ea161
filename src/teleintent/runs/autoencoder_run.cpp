#include "teleintent/runs/autoencoder_run.h"

#include <torch/torch.h>

#include "teleintent/core/config.h"
#include "teleintent/core/hash.h"

namespace teleintent::runs {

std::vector<FrameWindow> make_frame_windows(const std::vector<const data::Episode*>& eps, int window, int stride) {
  std::vector<FrameWindow> w;
  for (size_t i = 0; i < eps.size(); ++i)
    for (int64_t end = window - 1; end < eps[i]->num_samples(); end += stride)
      w.push_back({static_cast<int32_t>(i), static_cast<int32_t>(end)});
  return w;
}

FrameBatch make_frame_batch(const std::vector<const data::Episode*>& eps, const std::vector<FrameWindow>& w,
                            const int64_t* idx, int64_t n, int window, double depth_scale_m) {
  const auto& g0 = eps[0]->grasp;
  const int64_t H = g0.height, W = g0.width, px = H * W;
  FrameBatch b;
  b.x = torch::empty({n, window, 1, H, W});
  b.y = torch::empty({n, window, 1, H, W});
  float* x = b.x.data_ptr<float>();
  float* y = b.y.data_ptr<float>();
  const float k = static_cast<float>(1.0 / (1000.0 * depth_scale_m));
  for (int64_t i = 0; i < n; ++i) {
    const FrameWindow& fw = w[idx[i]];
    const auto& g = eps[fw.episode]->grasp;
    for (int s = 0; s < window; ++s) {
      const int64_t f = fw.end - (window - 1) + s;
      const uint16_t* d = g.depth.data() + f * px;
      const uint8_t* m = g.mask.data() + f * px;
      float* xo = x + (i * window + s) * px;
      float* yo = y + (i * window + s) * px;
      for (int64_t p = 0; p < px; ++p) xo[p] = d[p] * k, yo[p] = m[p];
    }
  }
  b.rows = n;
  return b;
}

AutoencoderRun load_autoencoder_run(const std::string& run_dir) {
  AutoencoderRun run;
  run.dir = run_dir;
  run.checkpoint = load_run_checkpoint(run_dir, "conv_bilstm_ae", run.info, [&](torch::serialize::InputArchive& ar) {
    run.cfg = config::resolve<AutoencoderRunConfig>(YAML::Load(run.info.config_yaml));
    torch::serialize::InputArchive extra, model;
    ar.read("task", extra);
    c10::IValue v;
    extra.read("image", v);
    run.model = models::ConvBiLstmAutoencoder(run.cfg.model.options(v.toInt()));
    ar.read("model", model);
    run.model->load(model);
  });
  run.model->eval();
  for (auto& p : run.model->parameters()) p.set_requires_grad(false);  // frozen
  // The hash keys the feature cache. It is taken right after loading, and
  // cached_mdn_episodes checks the file against it again before using or
  // writing the cache, so a best.pt replaced later (a run still training) is
  // refused instead of filing old latents under a new key.
  run.checkpoint_hash = file_hash(run.checkpoint);
  return run;
}

}  // namespace teleintent::runs
