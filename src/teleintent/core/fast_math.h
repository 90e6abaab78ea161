// A vectorisable, NaN-safe float exp and the target-clone attribute for the
// hand-written hot loops (run-time kernels, fused LSTM training). Torch-free.
// Hand-written because glibc's expf only vectorises under -ffast-math, which
// would break NaN detection; with -fno-trapping-math on the including file GCC
// if-converts the clamps and vectorises loops that call it.
#pragma once
#include <cstdint>
#include <cstring>

// Multiversioned hot loops: x86-64-v3 (AVX2+FMA) where the CPU has it, the x86-64
// baseline otherwise (the binary stays portable; no -march=native).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define TI_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define TI_CLONES
#endif

namespace teleintent {

// e^x with relative error < 3e-7 on [-87, 88] (clamped outside); NaN stays NaN.
inline float exp_body(float xin) {
  // NaN-safe clamp (a NaN would make the exponent cast undefined); NaN is put back at the end
  const float x = xin >= -87.0f ? (xin <= 88.0f ? xin : 88.0f) : -87.0f;
  const float t = x * 1.44269504088896341f;
  const float n = (t + 12582912.0f) - 12582912.0f;  // round to nearest (1.5 * 2^23 trick; exact for |t| < 2^22)
  float r = x - n * 0.693145751953125f;              // ln2 split hi/lo for an exact reduction
  r = r - n * 1.42860682030941723212e-6f;
  // e^r on |r| <= 0.35: degree-6 Taylor (error < 1.3e-7)
  float p = 1.0f / 720.0f;
  p = p * r + 1.0f / 120.0f;
  p = p * r + 1.0f / 24.0f;
  p = p * r + 1.0f / 6.0f;
  p = p * r + 0.5f;
  p = p * r + 1.0f;
  p = p * r + 1.0f;
  const int32_t bits = (static_cast<int32_t>(n) + 127) << 23;
  float scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return xin != xin ? xin : p * scale;
}

}  // namespace teleintent
