// Gate arithmetic of one LSTM time step over a batch, forward and backward,
// fused into one pass each (torch-free; models/fused_lstm.cpp does the GEMMs).
// Gate order i, f, g, o as torch::nn::LSTM. Rows are batch entries.
#pragma once
#include <cstdint>

namespace teleintent::models {

// a: (B, 4H) pre-activations in, activations out (sigmoid i, f, o; tanh g).
// c_prev: (B, H) or null (zero state). Writes c = f c_prev + i g and h = o tanh(c).
void lstm_gates_forward(float* a, const float* c_prev, float* c, float* h, int64_t B, int64_t H);

// One step back. a: activations of the step; c_prev (or null), c: cell states.
// dh: (B, H) gradient into h_t (from the output and from step t+1); dc: (B, H)
// gradient into c_t from step t+1 in, gradient into c_{t-1} out. Writes
// da: (B, 4H) gradient of the pre-activations.
void lstm_gates_backward(const float* a, const float* c_prev, const float* c, const float* dh, float* dc, float* da,
                         int64_t B, int64_t H);

}  // namespace teleintent::models
