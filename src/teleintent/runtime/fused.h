// Fused CPU inference for the small recurrent and dense layers of the
// run-time predictors. libtorch dispatches every op of a 100-unit LSTM step
// (~20 µs of overhead per step, BRIEF §6, issue: run time); these kernels take
// the trained weights once and run a step as a few contiguous loops that the
// compiler vectorises (weights stored transposed so every inner loop is an
// axpy over contiguous outputs - no reductions, so no -ffast-math is needed
// and NaN checks keep working), with a polynomial exp accurate to ~2e-7.
// Nothing here allocates after construction.
#pragma once
#include <cstdint>
#include <vector>

namespace teleintent::runtime {

// e^x, |relative error| < 3e-7 for x in [-87, 88] (clamped outside).
float fast_exp(float x);
// In-place over n values.
void sigmoid_inplace(float* x, int64_t n);
void tanh_inplace(float* x, int64_t n);

// One LSTM layer (PyTorch gate order i, f, g, o) advancing `slots`
// independent states with the same input: the look-back-L model's L
// staggered windows move together, sharing the input projection.
class FusedLstm {
 public:
  FusedLstm() = default;
  // w_ih (4H, F), w_hh (4H, H), b_ih, b_hh (4H), row-major as in torch.
  FusedLstm(int64_t F, int64_t H, const float* w_ih, const float* w_hh, const float* b_ih, const float* b_hh, int slots);
  int64_t input_size() const { return F_; }
  int64_t hidden() const { return H_; }
  int slots() const { return slots_; }
  void reset_all();           // every slot to h = c = 0
  void reset_slot(int s);
  // Advance every slot in [0, n_slots) by one step with input x (F).
  void step(const float* x, int n_slots);
  // Advance one slot only.
  void step_slot(const float* x, int s);
  const float* h(int s) const { return h_.data() + s * H_; }

 private:
  void project(const float* x);  // xp_ = W_ih x + b
  void advance(int s);           // slot s from xp_
  int64_t F_ = 0, H_ = 0;
  int slots_ = 0;
  std::vector<float> wih_t_;  // (F, 4H): transposed
  std::vector<float> whh_t_;  // (H, 4H)
  std::vector<float> bias_;   // (4H) b_ih + b_hh
  std::vector<float> xp_, gates_, h_, c_;
};

// y = W x + b, W (out, in) row-major as in torch, optional ReLU.
class FusedDense {
 public:
  FusedDense() = default;
  FusedDense(int64_t in, int64_t out, const float* w, const float* b, bool relu);
  void forward(const float* x, float* y) const;
  int64_t in() const { return in_; }
  int64_t out() const { return out_; }

 private:
  int64_t in_ = 0, out_ = 0;
  bool relu_ = false;
  std::vector<float> w_t_;  // (in, out)
  std::vector<float> b_;
};

// Conv2d on one image (PyTorch layout: weight (out, in, k, k), bias (out);
// input (in, h, w) -> output (out, oh, ow)) as im2col plus one sgemm
// (OpenBLAS through cblas), optional ReLU. The column buffer is allocated at
// construction; forward allocates nothing. Hand-written because libtorch's CPU
// convolution on one 100x100 frame costs several times its FLOPs in
// dispatch, allocation and layout work (docs/performance.md).
class FusedConv2d {
 public:
  FusedConv2d() = default;
  FusedConv2d(int64_t in_c, int64_t out_c, int64_t k, int64_t stride, int64_t pad, int64_t h, int64_t w,
              const float* weight, const float* bias, bool relu);
  int64_t out_h() const { return oh_; }
  int64_t out_w() const { return ow_; }
  int64_t out_size() const { return out_c_ * oh_ * ow_; }
  void forward(const float* x, float* y);

 private:
  int64_t in_c_ = 0, out_c_ = 0, k_ = 0, stride_ = 1, pad_ = 0, h_ = 0, w_ = 0, oh_ = 0, ow_ = 0;
  bool relu_ = false;
  std::vector<float> weight_, bias_, col_;
};

}  // namespace teleintent::runtime
