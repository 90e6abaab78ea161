#include "teleintent/models/beta_lstm.h"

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

BlendedMlpImpl::BlendedMlpImpl(const BlendedMlpOptions& o) : options(o) { reset(); }

void BlendedMlpImpl::reset() {
  fc1 = register_module("fc1", torch::nn::Linear(options.input_size(), options.dense1()));
  fc2 = register_module("fc2", torch::nn::Linear(options.dense1(), options.dense2()));
  out = register_module("out", torch::nn::Linear(options.dense2(), options.num_objects()));
  drop = register_module("drop", torch::nn::Dropout(options.dropout()));
  TORCH_CHECK(!options.residual() || options.baseline_offset() + options.num_objects() <= options.input_size(),
              "BlendedMlp: baseline columns ", options.baseline_offset(), "+", options.num_objects(), " outside the input of ",
              options.input_size());
  if (options.residual()) {
    torch::NoGradGuard ng;
    out->weight.zero_();
    out->bias.zero_();
  }
}

torch::Tensor BlendedMlpImpl::forward(const torch::Tensor& x) {
  TORCH_CHECK(x.dim() == 2 && x.size(1) == options.input_size(), "BlendedMlp expects (batch, ", options.input_size(),
              "), got ", x.sizes());
  auto h = drop(torch::relu(fc1(x)));  // (batch, dense1)
  h = torch::relu(fc2(h));             // (batch, dense2)
  if (!options.residual()) return out(h);  // (batch, objects)
  // log of the baseline posterior, floored so that a zero stays finite
  const auto base = x.narrow(1, options.baseline_offset(), options.num_objects()).clamp_min(kBaselineFloor).log();
  return base + out(h);
}

}  // namespace teleintent::models
