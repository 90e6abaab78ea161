// The interface of the target task's sequence models (thesis §3.2.2): a
// recurrent network over per-sample features whose two outputs per step are
// mapped to Beta(alpha, beta) over the object line by dist::beta_head. The
// Beta-LSTM (models/beta_lstm.h) and the Beta-GRU (models/beta_gru.h) implement
// it; training (train/beta_seq_task.h), evaluation and the run-time predictor
// use only this interface, so a new recurrent cell is its own files plus one
// line in runs/model_kinds.cpp.
#pragma once
#include <torch/nn.h>

#include <memory>
#include <vector>

namespace teleintent::models {

class BetaSequenceImpl : public torch::nn::Module {
 public:
  // x (batch, seq, features) -> raw Beta outputs at every step (batch, seq, 2).
  virtual torch::Tensor forward(const torch::Tensor& x) = 0;
  // Only the last step's outputs (batch, 2): look-back windows, whose loss and
  // prediction use the window's last step.
  virtual torch::Tensor forward_last(const torch::Tensor& x) = 0;
  // One step with the recurrent state carried by the caller (look-back 0 at
  // run time): x (1, 1, features) -> (2); `state` empty = zero state, updated.
  virtual torch::Tensor forward_step(const torch::Tensor& x, std::vector<torch::Tensor>& state) = 0;
  virtual int64_t input_size() const = 0;
};
using BetaSequence = std::shared_ptr<BetaSequenceImpl>;

}  // namespace teleintent::models
