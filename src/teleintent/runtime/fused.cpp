#include "teleintent/runtime/fused.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <cblas.h>

#include "teleintent/core/fast_math.h"

namespace teleintent::runtime {

namespace {

using teleintent::exp_body;

TI_CLONES void sigmoid_loop(float* x, int64_t n) {
  for (int64_t i = 0; i < n; ++i) x[i] = 1.0f / (1.0f + exp_body(-x[i]));
}

TI_CLONES void tanh_loop(float* x, int64_t n) {
  for (int64_t i = 0; i < n; ++i) x[i] = 1.0f - 2.0f / (1.0f + exp_body(2.0f * x[i]));
}

// y[0:m] += a * w[0:m]
TI_CLONES void axpy(float* y, const float* w, float a, int64_t m) {
  for (int64_t i = 0; i < m; ++i) y[i] += a * w[i];
}

// gates[s][0:m] += sum_j h[s][j] * w[j][0:m] for s < n: W read once for all slots.
TI_CLONES void multi_gemv(float* gates, const float* h, const float* w, int64_t H, int64_t m, int n) {
  for (int64_t j = 0; j < H; ++j) {
    const float* wj = w + j * m;
    for (int s = 0; s < n; ++s) {
      const float a = h[s * H + j];
      float* g = gates + s * m;
      for (int64_t i = 0; i < m; ++i) g[i] += a * wj[i];
    }
  }
}

TI_CLONES void lstm_cell(float* g, float* c, float* h, int64_t H) {
  // g = [i | f | g | o] pre-activations
  for (int64_t k = 0; k < H; ++k) {
    const float i = 1.0f / (1.0f + exp_body(-g[k]));
    const float f = 1.0f / (1.0f + exp_body(-g[H + k]));
    const float gg = 1.0f - 2.0f / (1.0f + exp_body(2.0f * g[2 * H + k]));
    const float o = 1.0f / (1.0f + exp_body(-g[3 * H + k]));
    const float cn = f * c[k] + i * gg;
    c[k] = cn;
    h[k] = o * (1.0f - 2.0f / (1.0f + exp_body(2.0f * cn)));
  }
}

std::vector<float> transpose(const float* w, int64_t rows, int64_t cols) {
  std::vector<float> t(static_cast<size_t>(rows * cols));
  for (int64_t r = 0; r < rows; ++r)
    for (int64_t c = 0; c < cols; ++c) t[c * rows + r] = w[r * cols + c];
  return t;
}

}  // namespace

float fast_exp(float x) { return exp_body(x); }
void sigmoid_inplace(float* x, int64_t n) { sigmoid_loop(x, n); }
void tanh_inplace(float* x, int64_t n) { tanh_loop(x, n); }

FusedLstm::FusedLstm(int64_t F, int64_t H, const float* w_ih, const float* w_hh, const float* b_ih, const float* b_hh,
                     int slots)
    : F_(F), H_(H), slots_(slots), wih_t_(transpose(w_ih, 4 * H, F)), whh_t_(transpose(w_hh, 4 * H, H)),
      bias_(static_cast<size_t>(4 * H)), xp_(static_cast<size_t>(4 * H)), gates_(static_cast<size_t>(4 * H * slots)),
      h_(static_cast<size_t>(H * slots)), c_(static_cast<size_t>(H * slots)) {
  for (int64_t i = 0; i < 4 * H; ++i) bias_[i] = b_ih[i] + b_hh[i];
}

void FusedLstm::reset_all() {
  std::fill(h_.begin(), h_.end(), 0.0f);
  std::fill(c_.begin(), c_.end(), 0.0f);
}

void FusedLstm::reset_slot(int s) {
  std::fill_n(h_.data() + s * H_, H_, 0.0f);
  std::fill_n(c_.data() + s * H_, H_, 0.0f);
}

void FusedLstm::project(const float* x) {
  std::copy(bias_.begin(), bias_.end(), xp_.begin());
  for (int64_t j = 0; j < F_; ++j) axpy(xp_.data(), wih_t_.data() + j * 4 * H_, x[j], 4 * H_);
}

void FusedLstm::step(const float* x, int n) {
  project(x);
  const int64_t m = 4 * H_;
  for (int s = 0; s < n; ++s) std::copy(xp_.begin(), xp_.end(), gates_.begin() + s * m);
  multi_gemv(gates_.data(), h_.data(), whh_t_.data(), H_, m, n);
  for (int s = 0; s < n; ++s) lstm_cell(gates_.data() + s * m, c_.data() + s * H_, h_.data() + s * H_, H_);
}

void FusedLstm::step_slot(const float* x, int s) {
  project(x);
  const int64_t m = 4 * H_;
  float* g = gates_.data() + s * m;
  std::copy(xp_.begin(), xp_.end(), g);
  multi_gemv(g, h_.data() + s * H_, whh_t_.data(), H_, m, 1);
  lstm_cell(g, c_.data() + s * H_, h_.data() + s * H_, H_);
}

FusedDense::FusedDense(int64_t in, int64_t out, const float* w, const float* b, bool relu)
    : in_(in), out_(out), relu_(relu), w_t_(transpose(w, out, in)), b_(b, b + out) {}

void FusedDense::forward(const float* x, float* y) const {
  std::copy(b_.begin(), b_.end(), y);
  for (int64_t j = 0; j < in_; ++j) axpy(y, w_t_.data() + j * out_, x[j], out_);
  if (relu_)
    for (int64_t i = 0; i < out_; ++i) y[i] = y[i] < 0.0f ? 0.0f : y[i];  // NaN stays NaN
}

FusedConv2d::FusedConv2d(int64_t in_c, int64_t out_c, int64_t k, int64_t stride, int64_t pad, int64_t h, int64_t w,
                         const float* weight, const float* bias, bool relu)
    : in_c_(in_c), out_c_(out_c), k_(k), stride_(stride), pad_(pad), h_(h), w_(w), relu_(relu) {
  oh_ = (h + 2 * pad - k) / stride + 1;
  ow_ = (w + 2 * pad - k) / stride + 1;
  weight_.assign(weight, weight + out_c * in_c * k * k);
  bias_.assign(bias, bias + out_c);
  col_.assign(static_cast<size_t>(in_c * k * k * oh_ * ow_), 0.0f);
}

void FusedConv2d::forward(const float* x, float* y) {
  const int64_t P = oh_ * ow_, K = in_c_ * k_ * k_;
  // im2col: row (c, ki, kj), column (oy, ox); zero outside the image
  for (int64_t c = 0; c < in_c_; ++c)
    for (int64_t ki = 0; ki < k_; ++ki)
      for (int64_t kj = 0; kj < k_; ++kj) {
        float* row = col_.data() + ((c * k_ + ki) * k_ + kj) * P;
        for (int64_t oy = 0; oy < oh_; ++oy) {
          const int64_t iy = oy * stride_ - pad_ + ki;
          float* out = row + oy * ow_;
          if (iy < 0 || iy >= h_) {
            std::fill(out, out + ow_, 0.0f);
            continue;
          }
          const float* in = x + (c * h_ + iy) * w_;
          for (int64_t ox = 0; ox < ow_; ++ox) {
            const int64_t ix = ox * stride_ - pad_ + kj;
            out[ox] = ix >= 0 && ix < w_ ? in[ix] : 0.0f;
          }
        }
      }
  cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, static_cast<int>(out_c_), static_cast<int>(P), static_cast<int>(K),
              1.0f, weight_.data(), static_cast<int>(K), col_.data(), static_cast<int>(P), 0.0f, y, static_cast<int>(P));
  for (int64_t o = 0; o < out_c_; ++o) {
    float* yo = y + o * P;
    const float b = bias_[o];
    for (int64_t p = 0; p < P; ++p) {
      const float v = yo[p] + b;
      yo[p] = relu_ ? (v > 0.0f ? v : (v != v ? v : 0.0f)) : v;
    }
  }
}

}  // namespace teleintent::runtime
