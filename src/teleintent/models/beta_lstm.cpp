#include "teleintent/models/beta_lstm.h"

#include <algorithm>
#include <cmath>

#include "teleintent/models/fused_lstm.h"

namespace teleintent::models {

BetaLstmImpl::BetaLstmImpl(const BetaLstmOptions& o) : options(o) {
  TORCH_CHECK(options.input_size() > 0, "BetaLstm: input_size must be positive, got ", options.input_size());
  lstm = register_module("lstm", torch::nn::LSTM(torch::nn::LSTMOptions(options.input_size(), options.hidden())
                                                     .batch_first(true)));
  fc1 = register_module("fc1", torch::nn::Linear(options.hidden(), options.dense1()));
  fc2 = register_module("fc2", torch::nn::Linear(options.dense1(), options.dense2()));
  out = register_module("out", torch::nn::Linear(options.dense2(), 2));
  drop = register_module("drop", torch::nn::Dropout(options.dropout()));
}

torch::Tensor BetaLstmImpl::forward(const torch::Tensor& x) {
  TORCH_CHECK(x.dim() == 3 && x.size(2) == options.input_size(), "BetaLstm expects (batch, seq, ",
              options.input_size(), "), got ", x.sizes());
  auto h = options.fused() ? fused_lstm(lstm, x) : std::get<0>(lstm->forward(x));  // (batch, seq, hidden)
  h = drop(h);
  h = drop(torch::relu(fc1(h)));               // (batch, seq, dense1)
  h = torch::relu(fc2(h));                     // (batch, seq, dense2)
  return out(h);                               // (batch, seq, 2)
}

torch::Tensor BetaLstmImpl::forward_last(const torch::Tensor& x) {
  TORCH_CHECK(x.dim() == 3 && x.size(2) == options.input_size() && x.size(1) > 0, "BetaLstm expects (batch, seq, ",
              options.input_size(), "), got ", x.sizes());
  auto h = options.fused() ? fused_lstm(lstm, x) : std::get<0>(lstm->forward(x));
  h = drop(h.select(1, h.size(1) - 1));        // (batch, hidden)
  h = drop(torch::relu(fc1(h)));
  h = torch::relu(fc2(h));
  return out(h);                               // (batch, 2)
}

torch::Tensor BetaLstmImpl::forward_step(const torch::Tensor& x, std::vector<torch::Tensor>& state) {
  TORCH_CHECK(x.dim() == 3 && x.size(0) == 1 && x.size(1) == 1 && x.size(2) == options.input_size(),
              "BetaLstm::forward_step expects (1, 1, ", options.input_size(), "), got ", x.sizes());
  if (state.empty()) state = {torch::zeros({1, 1, options.hidden()}), torch::zeros({1, 1, options.hidden()})};
  auto [o, st] = lstm->forward(x, std::make_tuple(state[0], state[1]));
  state[0] = std::get<0>(st), state[1] = std::get<1>(st);
  return out(torch::relu(fc2(drop(torch::relu(fc1(drop(o))))))).reshape({2});
}

void blend_pool_gate(const float* x, int64_t K, int64_t base_offset, float* g) {
  const float* lp = x;
  const float* bp = x + base_offset;
  const double floor = BlendedMlpImpl::kBaselineFloor;
  double hl = 0, hb = 0, ml = 0, mb = 0, agree = 0;
  for (int64_t k = 0; k < K; ++k) {
    const double l = std::max(double(lp[k]), floor), b = std::max(double(bp[k]), floor);
    hl -= l * std::log(l), hb -= b * std::log(b);
    ml = std::max(ml, double(lp[k])), mb = std::max(mb, double(bp[k]));
    agree += double(lp[k]) * bp[k];
  }
  const double norm = K > 1 ? std::log(double(K)) : 1.0;
  g[0] = float(hl / norm), g[1] = float(hb / norm), g[2] = float(ml), g[3] = float(mb), g[4] = float(agree);
  g[5] = x[K] + x[K + 1];  // (alpha + beta) / k_max
}

BlendedMlpImpl::BlendedMlpImpl(const BlendedMlpOptions& o) : options(o) { reset(); }

void BlendedMlpImpl::reset() {
  const bool pool = options.pool();
  TORCH_CHECK(!(pool && options.residual()), "BlendedMlp: pool and residual exclude each other");
  fc1 = register_module("fc1", torch::nn::Linear(pool ? kBlendPoolGate : options.input_size(), options.dense1()));
  fc2 = register_module("fc2", torch::nn::Linear(options.dense1(), options.dense2()));
  out = register_module("out", torch::nn::Linear(options.dense2(), pool ? 2 : options.num_objects()));
  drop = register_module("drop", torch::nn::Dropout(options.dropout()));
  TORCH_CHECK(!(options.residual() || pool) || options.baseline_offset() + options.num_objects() <= options.input_size(),
              "BlendedMlp: baseline columns ", options.baseline_offset(), "+", options.num_objects(), " outside the input of ",
              options.input_size());
  TORCH_CHECK(!pool || options.baseline_offset() >= options.num_objects() + 2,
              "BlendedMlp: the pool reads alpha, beta after the K LSTM columns, before the baseline's");
  if (options.residual() || pool) {
    torch::NoGradGuard ng;
    out->weight.zero_();
    out->bias.fill_(pool ? kPoolBias : 0.f);
  }
}

torch::Tensor BlendedMlpImpl::pool_weights(const torch::Tensor& x) {
  TORCH_CHECK(options.pool(), "BlendedMlp: pool_weights without pool");
  // the gate's inputs are data, not parameters: computed row by row by the
  // same function as the run-time predictor's
  const auto xc = x.detach().to(torch::kFloat).contiguous();
  const int64_t B = xc.size(0), D = xc.size(1);
  auto g = torch::empty({B, kBlendPoolGate});
  const float* px = xc.data_ptr<float>();
  float* pg = g.data_ptr<float>();
  for (int64_t i = 0; i < B; ++i)
    blend_pool_gate(px + i * D, options.num_objects(), options.baseline_offset(), pg + i * kBlendPoolGate);
  auto h = drop(torch::relu(fc1(g.to(x.scalar_type()))));
  h = torch::relu(fc2(h));
  return torch::softplus(out(h));  // (batch, 2): w_lstm, w_base
}

torch::Tensor BlendedMlpImpl::forward(const torch::Tensor& x) {
  TORCH_CHECK(x.dim() == 2 && x.size(1) == options.input_size(), "BlendedMlp expects (batch, ", options.input_size(),
              "), got ", x.sizes());
  const int64_t K = options.num_objects();
  if (options.pool()) {
    const auto w = pool_weights(x);
    const auto lp = x.narrow(1, 0, K).clamp_min(kBaselineFloor).log();
    const auto bp = x.narrow(1, options.baseline_offset(), K).clamp_min(kBaselineFloor).log();
    return w.narrow(1, 0, 1) * lp + w.narrow(1, 1, 1) * bp;
  }
  auto h = drop(torch::relu(fc1(x)));  // (batch, dense1)
  h = torch::relu(fc2(h));             // (batch, dense2)
  if (!options.residual()) return out(h);  // (batch, objects)
  // log of the baseline posterior, floored so that a zero stays finite
  const auto base = x.narrow(1, options.baseline_offset(), K).clamp_min(kBaselineFloor).log();
  return base + out(h);
}

}  // namespace teleintent::models
