// A single-layer, unidirectional, batch-first LSTM with its forward and
// backward pass written out (an autograd function), for training on the CPU.
// Same parameters, gate order and results as torch::nn::LSTM (tested to 1e-5),
// fewer passes: all input projections are one GEMM, each step is one GEMM plus
// one fused gate loop, backward accumulates the weight gradients in one GEMM
// each, and no input gradient is computed when the input needs none (data).
#pragma once
#include <torch/nn/modules/rnn.h>
#include <torch/types.h>

namespace teleintent::models {

// x (B, L, F) -> hidden states (B, L, H). Falls back to lstm->forward for
// anything but float32 on the CPU with one unidirectional layer.
torch::Tensor fused_lstm(torch::nn::LSTM& lstm, const torch::Tensor& x);

}  // namespace teleintent::models
