#include "teleintent/models/lstm_kernels.h"

#include <vector>

#include "teleintent/core/fast_math.h"

namespace teleintent::models {

namespace {
// A zero cell state for the first step (grown on demand; the kernels only read it).
thread_local std::vector<float> zero_row;
const float* zeros(int64_t H) {
  if (static_cast<int64_t>(zero_row.size()) < H) zero_row.assign(H, 0.0f);
  return zero_row.data();
}

inline float sigm(float x) { return 1.0f / (1.0f + exp_body(-x)); }
inline float tanh_(float x) { return 1.0f - 2.0f / (1.0f + exp_body(2.0f * x)); }

// One row (batch entry); the restrict pointers let GCC vectorise over j.
inline void forward_row(float* __restrict ai, float* __restrict af, float* __restrict ag, float* __restrict ao,
                        const float* __restrict cp, float* __restrict cb, float* __restrict hb, int64_t H) {
  for (int64_t j = 0; j < H; ++j) {
    const float i = sigm(ai[j]), f = sigm(af[j]), g = tanh_(ag[j]), o = sigm(ao[j]);
    const float cv = f * cp[j] + i * g;
    ai[j] = i, af[j] = f, ag[j] = g, ao[j] = o;
    cb[j] = cv;
    hb[j] = o * tanh_(cv);
  }
}

// c_prev rows are cp_stride apart: 0 for the shared zero row of the first
// step, so that the loops have no branch.
TI_CLONES void forward_rows(float* a, const float* c_prev, int64_t cp_stride, float* c, float* h, int64_t B, int64_t H) {
  for (int64_t b = 0; b < B; ++b) {
    float* ai = a + b * 4 * H;
    forward_row(ai, ai + H, ai + 2 * H, ai + 3 * H, c_prev + b * cp_stride, c + b * H, h + b * H, H);
  }
}
inline void backward_row(const float* __restrict ai, const float* __restrict af, const float* __restrict ag,
                         const float* __restrict ao, const float* __restrict cp, const float* __restrict cb,
                         const float* __restrict dhb, float* __restrict dcb, float* __restrict di, float* __restrict df,
                         float* __restrict dg, float* __restrict dO, int64_t H) {
  for (int64_t j = 0; j < H; ++j) {
    const float i = ai[j], f = af[j], g = ag[j], o = ao[j];
    const float tc = tanh_(cb[j]);
    const float dcv = dcb[j] + dhb[j] * o * (1.0f - tc * tc);
    di[j] = dcv * g * i * (1.0f - i);
    df[j] = dcv * cp[j] * f * (1.0f - f);
    dg[j] = dcv * i * (1.0f - g * g);
    dO[j] = dhb[j] * tc * o * (1.0f - o);
    dcb[j] = dcv * f;
  }
}

TI_CLONES void backward_rows(const float* a, const float* c_prev, int64_t cp_stride, const float* c, const float* dh,
                             float* dc, float* da, int64_t B, int64_t H) {
  for (int64_t b = 0; b < B; ++b) {
    const float* ai = a + b * 4 * H;
    float* di = da + b * 4 * H;
    backward_row(ai, ai + H, ai + 2 * H, ai + 3 * H, c_prev + b * cp_stride, c + b * H, dh + b * H,
                 dc + b * H, di, di + H, di + 2 * H, di + 3 * H, H);
  }
}
}  // namespace

void lstm_gates_forward(float* a, const float* c_prev, float* c, float* h, int64_t B, int64_t H) {
  forward_rows(a, c_prev ? c_prev : zeros(H), c_prev ? H : 0, c, h, B, H);
}

void lstm_gates_backward(const float* a, const float* c_prev, const float* c, const float* dh, float* dc, float* da,
                         int64_t B, int64_t H) {
  backward_rows(a, c_prev ? c_prev : zeros(H), c_prev ? H : 0, c, dh, dc, da, B, H);
}

}  // namespace teleintent::models
