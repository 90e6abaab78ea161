#include "teleintent/models/beta_gru.h"

namespace teleintent::models {

BetaGruImpl::BetaGruImpl(const BetaGruOptions& o) : options(o) {
  TORCH_CHECK(o.input_size() > 0, "BetaGru: input_size must be positive, got ", o.input_size());
  gru = register_module("gru", torch::nn::GRU(torch::nn::GRUOptions(o.input_size(), o.hidden()).batch_first(true)));
  fc1 = register_module("fc1", torch::nn::Linear(o.hidden(), o.dense1()));
  fc2 = register_module("fc2", torch::nn::Linear(o.dense1(), o.dense2()));
  out = register_module("out", torch::nn::Linear(o.dense2(), 2));
  drop = register_module("drop", torch::nn::Dropout(o.dropout()));
}

torch::Tensor BetaGruImpl::head(torch::Tensor h) {
  h = drop(torch::relu(fc1(drop(h))));
  return out(torch::relu(fc2(h)));
}

torch::Tensor BetaGruImpl::forward(const torch::Tensor& x) {
  TORCH_CHECK(x.dim() == 3 && x.size(2) == options.input_size(), "BetaGru expects (batch, seq, ", options.input_size(),
              "), got ", x.sizes());
  return head(std::get<0>(gru->forward(x)));  // (batch, seq, 2)
}

torch::Tensor BetaGruImpl::forward_last(const torch::Tensor& x) {
  TORCH_CHECK(x.dim() == 3 && x.size(2) == options.input_size() && x.size(1) > 0, "BetaGru expects (batch, seq, ",
              options.input_size(), "), got ", x.sizes());
  const auto h = std::get<0>(gru->forward(x));
  return head(h.select(1, h.size(1) - 1));  // (batch, 2)
}

torch::Tensor BetaGruImpl::forward_step(const torch::Tensor& x, std::vector<torch::Tensor>& state) {
  TORCH_CHECK(x.dim() == 3 && x.size(0) == 1 && x.size(1) == 1 && x.size(2) == options.input_size(),
              "BetaGru::forward_step expects (1, 1, ", options.input_size(), "), got ", x.sizes());
  if (state.empty()) state.push_back(torch::zeros({1, 1, options.hidden()}));
  auto [o, h] = gru->forward(x, state[0]);
  state[0] = h;
  return head(o).reshape({2});
}

}  // namespace teleintent::models
