// Run-time grasp-intent predictor (thesis §3.3 at run time): one step() per
// depth frame runs the frozen encoder's CNN on the new frame only (the
// window's earlier frame features are kept in a ring), the encoder's BiLSTM
// over the window's features, the hand LSTM over the last `window` hand
// samples, and the MDN and palm heads. Returns the grasp-point mixture in
// stored-pixel coordinates, its mean and top component, and the unit palm
// normal. Windows before the start repeat the first frame and sample, as in
// training. Bad samples (NaN, untracked, late, missing, a frame of the wrong
// size, no camera for a camera-feature run) are held and flagged stale like the
// target predictor's.
//
// Backend::kFused (default) runs the encoder CNN as im2col + sgemm and the
// LSTMs and dense layers as the fused kernels of runtime/fused.h, from
// buffers allocated at construction: a step allocates nothing. Backend::
// kLibtorch calls the modules (allocating tensors), for comparison. A run with
// model.scene: mask (the MDN reads the decoded object mask) needs kLibtorch
// (default_backend picks it; kFused throws ConfigError): the fused kernels
// cover the encoder, not the decoder.
#pragma once
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "teleintent/data/grasp_hand.h"
#include "teleintent/dist/mixture.h"
#include "teleintent/runtime/target_predictor.h"

namespace teleintent::runtime {

struct GraspPrediction {
  double time = 0;
  dist::Mixture2 mixture;           // stored-pixel coordinates
  std::array<double, 2> mean{}, top{};  // mixture mean and top component's mean (pixels)
  std::array<double, 3> palm{};     // unit palm normal (world)
  // With set_on_object(true): the most probable grasp pixel on an object, the
  // pixel maximising the mixture density x the autoencoder's decoded object
  // mask of the window (the grasp evaluation's "network x encoder mask"); NaN otherwise.
  std::array<double, 2> on_object{NAN, NAN};
  bool stale = true;
  StaleReason reason = StaleReason::kNoSample;
  int64_t steps = 0;
};

class GraspPredictor {
 public:
  // From an lstm_mdn run folder (its autoencoder run is found from it).
  explicit GraspPredictor(const std::string& mdn_run_dir, Backend backend = Backend::kFused);
  ~GraspPredictor();
  GraspPredictor(GraspPredictor&&) noexcept;

  void reset();
  // depth: H x W millimetres (0 = no return), row-major, as stored.
  const GraspPrediction& step(const HandSample& s, const uint16_t* depth, int64_t height, int64_t width);
  const GraspPrediction& missing(double time);
  // Runs trained on camera hand features (data.hand_features: camera, the
  // default) or on an autoencoder with the table input (data.input: table,
  // the default; the table depth of each pixel comes from the camera) need
  // the camera: until set_camera, step() holds with
  // StaleReason::kNoCamera. Throws DataError on a non-finite or singular K or a
  // size other than the model's frames.
  bool needs_camera() const;
  void set_camera(const data::GraspCamera& camera);
  // On: every step also decodes the window's object mask through the
  // autoencoder (libtorch modules, with either backend: the fused kernels
  // have no decoder) and sets GraspPrediction::on_object. The frames then
  // matter for a hand-only run too, and a table-input autoencoder needs the
  // camera. Off (default): no decoding, on_object stays NaN.
  void set_on_object(bool on);
  bool on_object() const;
  int window() const;
  int64_t image() const;
  const std::string& run_dir() const;
  double trained_rate_hz() const;  // of the training data; 0 when the run does not record it

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace teleintent::runtime
