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
#include "teleintent/data/grasp_hand.h"
#include "teleintent/models/grasp_models.h"
#include "teleintent/runs/checkpoint.h"
#include "teleintent/runs/model_kinds.h"
#include "teleintent/runs/trainer_config.h"

namespace teleintent::runs {

struct FrameDataConfig {
  std::string file = "data/grasp.h5";
  int window = 7;
  int stride = 7;
  std::string input = "table";
  double depth_scale_m = 2.0;
  double height_scale_m = 0.1;
  bool flip = true;
  int shift_px = 12;
  template <class V>
  void visit(V& v) {
    v("file", file, "schema-v1 grasp file (splits from the file)");
    v("window", window, 1, 64, "frames per window (thesis: 7)");
    v("stride", stride, 1, 1000, "step between window ends (1 = every frame; 7 = non-overlapping, BRIEF §6)");
    v.choice("input", input, {"table", "depth"},
             "table: height above the empty table along each pixel's ray, (table depth - depth) / height_scale_m, "
             "from the episode's camera and the table plane z = 0; depth: depth (m) / depth_scale_m (the first net)");
    v("depth_scale_m", depth_scale_m, 0.1, 100.0, "input depth: depth (m) / this; 0 stays 0 (no return)");
    v("height_scale_m", height_scale_m, 0.001, 10.0, "input table: height (m) / this; 0 where there is no return");
    v("flip", flip, "training only: mirror half of the windows left-right (frames and mask together)");
    v("shift_px", shift_px, 0, 64, "training only: shift each window by up to this many pixels in x and y (0 = off)");
  }
};

struct AutoencoderModelConfig {
  std::string kind = "conv_bilstm_ae";
  int64_t c1 = 8, c2 = 16, c3 = 32, c4 = 32, feature = 128, hidden = 64;
  bool space_to_depth = true, batch_norm = true, coords = true, feature_relu = false, decode_last = true, skips = true;
  int64_t frame_chunk = 64;
  std::string loss = "bce";
  template <class V>
  void visit(V& v) {
    v.choice("kind", kind, model_kind_names(ModelTask::kGraspEncoder), "model kind (runs/model_kinds.h)");
    v("c1", c1, 1, 1024, "channels of the 1st convolution (8: half BRIEF §6's lean net, which was 2.9x slower per epoch for about the same loss)");
    v("c2", c2, 1, 1024, "2nd convolution (16; lean net 32)");
    v("c3", c3, 1, 1024, "3rd convolution (32; lean net 64)");
    v("c4", c4, 1, 1024, "4th convolution (32; lean net 64)");
    v("feature", feature, 1, 8192, "per-frame feature after the CNN (128)");
    v("hidden", hidden, 1, 4096, "BiLSTM units per direction (64; latent = 2x)");
    v("space_to_depth", space_to_depth, "first/last layer on the 2x2 space-to-depth image (false: 5x5 stride 2 at full size)");
    v("batch_norm", batch_norm, "BatchNorm after every convolution");
    v("coords", coords, "coordinate channels into the decoder (CoordConv)");
    v("feature_relu", feature_relu, "ReLU on the per-frame feature (the first net; dead units)");
    v("decode_last", decode_last, "decode only the window's last mask (false: all, the thesis's 7 identical targets)");
    v("skips", skips, "U-Net skips: the window's mean encoder maps into the decoder (sharp outlines; docs/grasp.md)");
    v("frame_chunk", frame_chunk, 0, 100000, "frames per CNN micro-batch (0 = all at once)");
    v.choice("loss", loss, {"mse", "bce", "bce_dice"},
             "mse on sigmoid outputs (thesis), binary cross-entropy, or BCE + soft Dice (per mask)");
  }
  models::ConvBiLstmAutoencoderOptions options(int64_t image) const {
    return models::ConvBiLstmAutoencoderOptions()
        .image(image).c1(c1).c2(c2).c3(c3).c4(c4).feature(feature).hidden(hidden)
        .space_to_depth(space_to_depth).batch_norm(batch_norm).coords(coords).feature_relu(feature_relu)
        .decode_last(decode_last).frame_chunk(frame_chunk).skips(skips);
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

// The autoencoder's input image of one stored depth frame (mm, 0 = no
// return), data.input: `depth` = depth (m) / depth_scale_m; `table` = the
// height above the empty table, (table depth - depth) / height_scale_m, with
// the table depth of each pixel's ray from the camera (K, T_world_cam) and the
// table plane z = 0 of the world frame (BRIEF §3), 0 where there is no return
// or the ray misses the table. Objects stand out from a zero background
// whatever the pixel's distance.
class FrameInput {
 public:
  FrameInput() = default;
  FrameInput(const FrameDataConfig& c, const data::GraspCamera& cam);
  static bool needs_camera(const FrameDataConfig& c) { return c.input == "table"; }
  void operator()(const uint16_t* depth, float* out) const;

 private:
  bool table_ = false;
  float k_ = 0;
  int64_t px_ = 0;
  std::vector<float> table_mm_;
};

// The side of the square depth frames that every episode of `eps` shares:
// the autoencoder is built for one size, and a batch holds frames of one size.
// DataError naming the first episode whose frames differ from the first's or
// are not square.
int64_t common_frame_size(const std::vector<const data::Episode*>& eps);

struct FrameBatch {
  torch::Tensor x;  // (B, S, 1, H, W): the window's frames
  torch::Tensor y;  // (B, T, 1, H, W): the masks of the window's last T frames (T = S unless asked for fewer)
  int64_t rows = 0;
};
// `targets` (1..window; 0 = window): how many of the window's last masks go
// into y. A decode_last autoencoder's loss needs only the last one, and the
// other six cost as much to build and augment as the frames.
FrameBatch make_frame_batch(const std::vector<const data::Episode*>& eps, const std::vector<FrameWindow>& w,
                            const int64_t* idx, int64_t n, int window, const FrameDataConfig& input, int targets = 0);
// The targets that match decoded logits of So steps: the last So of the batch's masks (So <= T).
torch::Tensor decoded_targets(const FrameBatch& b, int64_t So);
// The mask loss of model.loss (mse, bce, bce_dice): a scalar over the batch.
torch::Tensor mask_loss(const std::string& loss, const torch::Tensor& logits, const torch::Tensor& y);

// Training augmentation (data.flip, data.shift_px), in place: frames and mask
// are mirrored and shifted together; pixels shifted in are 0 (the table of the
// table input). Row i's draw depends on (seed, epoch, window[i]) only, so a
// window gets the same transform whatever batch or rank it lands in.
void augment_frame_batch(FrameBatch& b, const FrameDataConfig& c, uint64_t seed, int64_t epoch, const int64_t* window);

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
