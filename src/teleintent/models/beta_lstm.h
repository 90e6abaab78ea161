// The Beta-LSTM of the target-object task (thesis Fig. 3.4):
// LSTM(100) -> Dense 50 -> Dense 20 -> Dense 2, the two outputs mapped to
// Beta(alpha, beta) over the object line by dist::beta_head.
#pragma once
#include <torch/nn.h>

#include "teleintent/models/beta_sequence.h"

namespace teleintent::models {

struct BetaLstmOptions {
  explicit BetaLstmOptions(int64_t input_size) : input_size_(input_size) {}
  TORCH_ARG(int64_t, input_size);
  TORCH_ARG(int64_t, hidden) = 100;
  TORCH_ARG(int64_t, dense1) = 50;
  TORCH_ARG(int64_t, dense2) = 20;
  TORCH_ARG(double, dropout) = 0.1;
  // the written-out LSTM forward/backward (models/fused_lstm.h) instead of torch::nn::LSTM's
  TORCH_ARG(bool, fused) = true;
};

class BetaLstmImpl : public BetaSequenceImpl {
 public:
  explicit BetaLstmImpl(const BetaLstmOptions& options);
  // x (batch, seq, features) -> raw Beta outputs at every step (batch, seq, 2).
  torch::Tensor forward(const torch::Tensor& x) override;
  // Only the last step's outputs (batch, 2): look-back windows, whose loss
  // and prediction use the window's last step; the dense head runs once.
  torch::Tensor forward_last(const torch::Tensor& x) override;
  // One step with carried (h, c), torch::nn::LSTM's own forward.
  torch::Tensor forward_step(const torch::Tensor& x, std::vector<torch::Tensor>& state) override;
  int64_t input_size() const override { return options.input_size(); }

  BetaLstmOptions options;
  torch::nn::LSTM lstm{nullptr};
  torch::nn::Linear fc1{nullptr}, fc2{nullptr}, out{nullptr};
  torch::nn::Dropout drop{nullptr};
};
TORCH_MODULE(BetaLstm);

// The blended model (thesis Fig. 3.5): an MLP over [LSTM object
// probabilities, alpha, beta, baseline posterior, objects' line coordinates,
// obstacles (x, y, r, present) padded, effector xy relative to the start]
// -> logits over the objects (with `residual`, a correction added to the
// baseline's log-posterior). With `pool`, the MLP reads only the two
// predictions' confidence (blend_pool_gate) and gives two weights >= 0:
// logits = w_lstm log p_lstm + w_base log p_base, a log-linear pool that can
// trust either prediction more or less but never reorder one's objects
// against both.
struct BlendedMlpOptions {
  BlendedMlpOptions(int64_t input_size, int64_t num_objects) : input_size_(input_size), num_objects_(num_objects) {}
  TORCH_ARG(int64_t, input_size);
  TORCH_ARG(int64_t, num_objects);
  TORCH_ARG(int64_t, dense1) = 50;
  TORCH_ARG(int64_t, dense2) = 20;
  TORCH_ARG(double, dropout) = 0.1;
  // Residual blender: logits = log(baseline posterior) + MLP(x), the MLP's last
  // layer initialised at zero, so that an untrained blender is the baseline
  // (the baseline posterior is x[:, baseline_offset : baseline_offset + K]).
  TORCH_ARG(bool, residual) = false;
  TORCH_ARG(int64_t, baseline_offset) = 0;
  // Log-linear pool of the LSTM's probabilities (columns 0..K-1) and the
  // baseline's (baseline_offset..); excludes `residual`.
  TORCH_ARG(bool, pool) = false;
};

// The pool's gate inputs for one input row x of a blended model over K
// objects, baseline posterior at x[base_offset]: the normalised entropy and
// the top probability of each prediction, their agreement sum_k p_lstm p_base
// and the Beta's concentration (alpha + beta) / k_max. None says where the
// objects or obstacles are, so the gate cannot learn a scene layout.
constexpr int kBlendPoolGate = 6;
void blend_pool_gate(const float* x, int64_t K, int64_t base_offset, float* g);

class BlendedMlpImpl : public torch::nn::Cloneable<BlendedMlpImpl> {
 public:
  static constexpr float kBaselineFloor = 1e-8f;
  // softplus^-1(1): the pool's untrained weights are 1 and 1, the product of the two predictions
  static constexpr float kPoolBias = 0.54132485f;
  explicit BlendedMlpImpl(const BlendedMlpOptions& options);
  void reset() override;
  // x (batch, input_size) -> logits (batch, num_objects).
  torch::Tensor forward(const torch::Tensor& x);
  // With `pool`: the two weights (batch, 2) the gate gives for x.
  torch::Tensor pool_weights(const torch::Tensor& x);

  BlendedMlpOptions options;
  torch::nn::Linear fc1{nullptr}, fc2{nullptr}, out{nullptr};
  torch::nn::Dropout drop{nullptr};
};
TORCH_MODULE(BlendedMlp);

}  // namespace teleintent::models
