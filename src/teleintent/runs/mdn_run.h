// A trained LSTM-MDN run (thesis §3.3.2): its config, the per-episode inputs
// (the frozen encoder's latents, through the feature cache, and the hand
// features), batches of windows, loading RUN/best.pt with its autoencoder, and
// per-step predictions. Training: train/mdn_task.h.
#pragma once
#include <torch/types.h>

#include <string>
#include <utility>
#include <vector>

#include "teleintent/core/run_config.h"
#include "teleintent/data/episode.h"
#include "teleintent/data/grasp_hand.h"
#include "teleintent/models/grasp_models.h"
#include "teleintent/runs/autoencoder_run.h"
#include "teleintent/runs/checkpoint.h"
#include "teleintent/runs/model_kinds.h"
#include "teleintent/runs/trainer_config.h"

namespace teleintent::runs {

struct MdnDataConfig {
  std::string autoencoder_run = "latest";
  std::string file;  // empty: the autoencoder's data file
  int stride = 1;
  std::string hand_features = "camera_frame";
  template <class V>
  void visit(V& v) {
    v("autoencoder_run", autoencoder_run, "autoencoder run folder, or 'latest' (newest RUNS_DIR/autoencoder-*)");
    v("file", file, "grasp data file; empty = the autoencoder run's data.file");
    v("stride", stride, 1, 1000, "step between training windows");
    v.choice("hand_features", hand_features, {"camera_frame", "camera", "relative"},
             "hand inputs (data/grasp_hand.h): camera_frame = the hand, its velocity and palm normal in the camera frame "
             "and its image pixel; camera = the same with velocity and palm normal in the sensor frame; relative = "
             "the thesis's position minus the first sample");
  }
  data::GraspHandSet hand_set() const { return data::grasp_hand_set(hand_features); }
};

struct MdnModelConfig {
  std::string kind = "lstm_mdn";
  int64_t hand_hidden = 64, dense = 128, components = 5;
  double dropout = 0.1, scale_floor = 0.005, palm_weight = 1.0;
  bool encoder = true;
  std::string scene = "latent";
  int64_t mask_grid = 25, heads = 5;
  bool mask_prior = false;
  double mask_floor = 1e-3;
  template <class V>
  void visit(V& v) {
    v.choice("kind", kind, model_kind_names(ModelTask::kGraspMdn), "model kind (runs/model_kinds.h)");
    v("encoder", encoder, "false: the hand-only ablation (Table 4.6 rows): the MDN does not see the frozen autoencoder");
    v.choice("scene", scene, {"latent", "mask"},
             "with encoder: what the MDN takes of the frozen autoencoder: latent = the encoder's latent, concatenated "
             "(the thesis); mask = its decoded object mask, pooled and read by spatial attention heads (docs/grasp.md)");
    v("mask_grid", mask_grid, 1, 100, "scene: mask: cells per side of the pooled mask (must divide the image size)");
    v("heads", heads, 0, 64, "scene: mask: attention heads (0: the mask is not an input, only the prior of mask_prior)");
    v("mask_prior", mask_prior, "scene: mask: train the mixture times the pooled decoded mask, renormalised (the "
      "network x encoder mask point is then the model's prediction; docs/grasp.md)");
    v("mask_floor", mask_floor, 1e-9, 1.0, "mask_prior: the prior of an empty cell and outside the image");
    v("hand_hidden", hand_hidden, 1, 4096, "hand LSTM units");
    v("dense", dense, 1, 4096, "dense layer after the concatenation");
    v("components", components, 1, 64, "mixture components (thesis: 5)");
    v("dropout", dropout, 0.0, 0.9, "dropout after the dense layer");
    v("scale_floor", scale_floor, 1e-5, 1.0, "lower bound of the component sd, in image widths (0.005 = half a pixel)");
    v("palm_weight", palm_weight, 0.0, 1e6, "weight of the palm-normal MSE in the loss");
  }
};

struct MdnRunConfig {
  RunCommon common{"lstm_mdn"};
  MdnDataConfig data;
  MdnModelConfig model;
  TrainerConfig train;
  MdnRunConfig() {
    train.epochs = 60;
    train.batch_size = 32;  // thesis Table 4.5
    train.patience = 10;
  }
  template <class V>
  void visit(V& v) {
    common.visit(v);
    v.section("data", data);
    v.section("model", model);
    v.section("train", train);
  }
};

// Per episode: the frozen encoder's latent of every window end (T, latent) and
// the raw hand features (T, hand_dim) of data/grasp_hand.h.
struct MdnEpisode {
  int64_t T = 0;
  int hand_dim = 0;
  std::vector<float> latent, hand;
  float target[2];  // contact pixel / image size
  float palm[3];    // palm normal at contact (world)
};

// Latents with the encoder frozen (eval mode, no grad); windows before the
// start repeat the first frame. mask_grid > 0: instead of the latent, the
// window's decoded last mask (sigmoid) average-pooled to mask_grid x
// mask_grid cells, row-major (T, mask_grid^2).
std::vector<MdnEpisode> prepare_mdn_episodes(models::ConvBiLstmAutoencoder& ae, const std::vector<const data::Episode*>& eps,
                                             data::GraspHandSet hand, int window, const FrameDataConfig& input,
                                             int64_t mask_grid = 0);

// The same, through the on-disk encoder-feature cache (BRIEF §6): the latents
// are stored in AE_RUN/feature_cache/<checkpoint hash>-<frames hash>.bin, the
// key being the hash of the encoder checkpoint's bytes and of the episodes'
// names, depth frames, window and depth scale, so a retrained encoder or other
// data never reuse stale features. A missing, foreign or damaged cache file is
// recomputed (and rewritten atomically); an unwritable run folder only warns.
// `hit` (optional) tells whether the cache was used.
// mask_grid > 0: the pooled decoded masks (prepare_mdn_episodes), in their own
// cache file.
std::vector<MdnEpisode> cached_mdn_episodes(AutoencoderRun& ae, const std::vector<const data::Episode*>& eps,
                                            data::GraspHandSet hand, bool* hit = nullptr, int64_t mask_grid = 0);
// The cache file `cached_mdn_episodes` uses for these episodes.
std::string mdn_cache_path(const AutoencoderRun& ae, const std::vector<const data::Episode*>& eps, int64_t mask_grid = 0);

// DataError naming the episode when its depth frames are not the size the
// autoencoder of `ae` was trained on (the encoder would fail deep in libtorch).
void check_frame_size(const AutoencoderRun& ae, const std::vector<const data::Episode*>& eps);

// What an MDN with model config `m` reads of these episodes: the cached
// encoder features of its scene input (cached_mdn_episodes with
// mdn_mask_grid), or, for a hand-only model (model.encoder false), the hand
// features and labels alone, with an empty latent (T, 0) and no encoder pass.
std::vector<MdnEpisode> mdn_model_inputs(const MdnModelConfig& m, AutoencoderRun& ae,
                                         const std::vector<const data::Episode*>& eps, data::GraspHandSet hand);

// One batch of windows (episode, end step): frozen latents (n, latent), the
// last `window` hand-feature rows normalised with mean/sd (n, window, hand_dim),
// targets (n, 2) and palm normals (n, 3).
struct MdnBatch {
  torch::Tensor latent, hand, target, palm;
};
MdnBatch make_mdn_batch(const std::vector<MdnEpisode>& eps, const std::vector<std::pair<int32_t, int32_t>>& w,
                        const int64_t* idx, int64_t n, int window, const std::vector<float>& mean,
                        const std::vector<float>& sd);

// A trained LSTM-MDN run (RUN/best.pt) in eval mode, with the frozen
// autoencoder run it was trained on.
struct MdnRun {
  std::string dir, checkpoint;
  MdnRunConfig cfg;
  models::LstmMdn model{nullptr};
  CheckpointInfo info;
  int window = 7;
  std::vector<float> hand_mean, hand_std;
  AutoencoderRun autoencoder;
  std::string autoencoder_checksum;  // its checkpoint's payload checksum at training (empty: trained before it was kept)
  double rate_hz = 0;                // of its training data; 0 in runs from before it was kept
};
// Loads RUN/best.pt and the autoencoder run it names; refuses (DataError) an
// autoencoder whose checkpoint is not the one it was trained on (replaced or
// retrained since: the frozen encoder would not be its encoder).
MdnRun load_mdn_run(const std::string& run_dir);

// Per-feature mean and sd of the hand rows of `eps` (sd 1 where constant).
std::pair<std::vector<float>, std::vector<float>> hand_moments(const std::vector<MdnEpisode>& eps);

// Per-step outputs over a whole episode (dropout off): raw MDN (T, 5K), palm (T, 3).
struct MdnTrack {
  torch::Tensor raw, palm;
};
MdnTrack predict_mdn(MdnRun& run, const MdnEpisode& ep);

// The latent the model takes: the encoder's (n, latent), or (n, 0) for a
// hand-only model (model.encoder: false).
torch::Tensor mdn_latent(const MdnModelConfig& m, const torch::Tensor& latent);
// The scene input of a `scene: mask` model: the decoded last mask of each
// S-frame window (sigmoid), average-pooled to G x G cells, row-major:
// latents (n, 2 * hidden) -> (n, G*G), occupancy in [0, 1]. skips: the same
// windows' skip maps (ConvBiLstmAutoencoder::window_skips), each (n, c, h, w),
// for an autoencoder with model.skips; empty otherwise.
torch::Tensor mask_cells(models::ConvBiLstmAutoencoder& ae, const torch::Tensor& latent, int64_t S, int64_t G,
                         const std::vector<torch::Tensor>& skips = {});
// The skip maps of every S-frame window of an episode ending at frame t, the
// window's frames before the first repeated as the latents do: per-frame maps
// (1, T, c, h, w) -> (T, c, h, w) each, the mean over the window.
std::vector<torch::Tensor> sliding_window_skips(const std::vector<torch::Tensor>& maps, int64_t S);
// Latent size of the model: the encoder's 2 * hidden, mask_grid^2 (scene:
// mask), or 0 (hand-only).
int64_t mdn_latent_size(const MdnModelConfig& m, const AutoencoderRun& ae);
// The pooled mask's cells per side the model reads (scene: mask), else 0;
// throws ConfigError when model.mask_grid does not divide the autoencoder's image.
int64_t mdn_mask_grid(const MdnModelConfig& m, const AutoencoderRun& ae);
// Whether the run-time fused kernels cover this model: they cover the encoder,
// not the decoder, so a `scene: mask` model that reads the decoded mask through
// attention heads has none; a mask-prior one without heads reads only the hand
// (its prior is decoded through libtorch, as for --on-object) and has one.
bool mdn_has_fused_path(const MdnModelConfig& m);
// The model of a config (untrained): sizes from the config and the autoencoder.
models::LstmMdnOptions mdn_options(const MdnModelConfig& m, const AutoencoderRun& ae, int hand_dim);

}  // namespace teleintent::runs
