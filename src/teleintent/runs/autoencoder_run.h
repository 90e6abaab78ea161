// A trained CNN-BiLSTM autoencoder run (thesis §3.3.1): its config, the
// frame windows shared by training and evaluation (they index into the stored
// frames, never copied per window; input = depth in metres / scale, 0 = no
// return; target = the object masks), and loading RUN/best.pt frozen.
// Training: train/autoencoder_task.h.
#pragma once
#include <torch/types.h>

#include <string>
#include <vector>

#include "teleintent/core/run_config.h"
#include "teleintent/data/episode.h"
#include "teleintent/models/grasp_models.h"
#include "teleintent/runs/checkpoint.h"
#include "teleintent/runs/trainer_config.h"

namespace teleintent::runs {

struct FrameDataConfig {
  std::string file = "data/grasp.h5";
  int window = 7;
  int stride = 7;
  double depth_scale_m = 2.0;
  template <class V>
  void visit(V& v) {
    v("file", file, "schema-v1 grasp file (splits from the file)");
    v("window", window, 1, 64, "frames per window (thesis: 7)");
    v("stride", stride, 1, 1000, "step between window ends (1 = every frame; 7 = non-overlapping, BRIEF §6)");
    v("depth_scale_m", depth_scale_m, 0.1, 100.0, "input = depth (m) / this; 0 stays 0 (no return)");
  }
};

struct AutoencoderModelConfig {
  std::string kind = "conv_bilstm_ae";
  int64_t c1 = 16, c2 = 32, c3 = 64, c4 = 64, feature = 128, hidden = 64;
  std::string loss = "mse";
  template <class V>
  void visit(V& v) {
    v.choice("kind", kind, {"conv_bilstm_ae"}, "model kind");
    v("c1", c1, 1, 1024, "channels of the 1st convolution (lean net of BRIEF §6: 16)");
    v("c2", c2, 1, 1024, "2nd convolution (32)");
    v("c3", c3, 1, 1024, "3rd convolution (64)");
    v("c4", c4, 1, 1024, "4th convolution (64)");
    v("feature", feature, 1, 8192, "per-frame feature after the CNN (128)");
    v("hidden", hidden, 1, 4096, "BiLSTM units per direction (64; latent = 2x)");
    v.choice("loss", loss, {"mse", "bce"}, "mse on sigmoid outputs (thesis) or binary cross-entropy");
  }
  models::ConvBiLstmAutoencoderOptions options(int64_t image) const {
    return models::ConvBiLstmAutoencoderOptions().image(image).c1(c1).c2(c2).c3(c3).c4(c4).feature(feature).hidden(hidden);
  }
};

struct AutoencoderRunConfig {
  RunCommon common{"autoencoder"};
  FrameDataConfig data;
  AutoencoderModelConfig model;
  TrainerConfig train;
  AutoencoderRunConfig() {
    train.epochs = 20;
    train.batch_size = 64;
    train.patience = 5;
  }
  template <class V>
  void visit(V& v) {
    common.visit(v);
    v.section("data", data);
    v.section("model", model);
    v.section("train", train);
  }
};

struct FrameWindow {
  int32_t episode, end;  // frames [end - window + 1, end]
};
std::vector<FrameWindow> make_frame_windows(const std::vector<const data::Episode*>& eps, int window, int stride);

struct FrameBatch {
  torch::Tensor x, y;  // (B, S, 1, H, W) each
  int64_t rows = 0;
};
FrameBatch make_frame_batch(const std::vector<const data::Episode*>& eps, const std::vector<FrameWindow>& w,
                            const int64_t* idx, int64_t n, int window, double depth_scale_m);

// A trained autoencoder run (RUN/best.pt), in eval mode.
struct AutoencoderRun {
  std::string dir, checkpoint;
  uint64_t checkpoint_hash = 0;  // of the checkpoint file's bytes, taken around loading it (feature-cache key)
  AutoencoderRunConfig cfg;
  models::ConvBiLstmAutoencoder model{nullptr};
  CheckpointInfo info;
};
AutoencoderRun load_autoencoder_run(const std::string& run_dir);

}  // namespace teleintent::runs
