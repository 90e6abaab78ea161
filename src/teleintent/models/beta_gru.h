// The Beta-GRU: the Beta-LSTM's head (Dense, Dense, 2 Beta outputs) over a
// GRU (Cho et al. 2014) instead of the LSTM; a smaller recurrent cell (three
// gates, no cell state) for the target task. model.kind: beta_gru.
#pragma once
#include "teleintent/models/beta_sequence.h"

namespace teleintent::models {

struct BetaGruOptions {
  explicit BetaGruOptions(int64_t input_size) : input_size_(input_size) {}
  TORCH_ARG(int64_t, input_size);
  TORCH_ARG(int64_t, hidden) = 64;
  TORCH_ARG(int64_t, dense1) = 50;
  TORCH_ARG(int64_t, dense2) = 20;
  TORCH_ARG(double, dropout) = 0.1;
};

class BetaGruImpl : public BetaSequenceImpl {
 public:
  explicit BetaGruImpl(const BetaGruOptions& options);
  torch::Tensor forward(const torch::Tensor& x) override;
  torch::Tensor forward_last(const torch::Tensor& x) override;
  torch::Tensor forward_step(const torch::Tensor& x, std::vector<torch::Tensor>& state) override;
  int64_t input_size() const override { return options.input_size(); }

  BetaGruOptions options;
  torch::nn::GRU gru{nullptr};
  torch::nn::Linear fc1{nullptr}, fc2{nullptr}, out{nullptr};
  torch::nn::Dropout drop{nullptr};

 private:
  torch::Tensor head(torch::Tensor h);  // (..., hidden) -> (..., 2)
};

}  // namespace teleintent::models
