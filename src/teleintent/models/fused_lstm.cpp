#include "teleintent/models/fused_lstm.h"

#include <torch/torch.h>

#include "teleintent/models/lstm_kernels.h"

namespace teleintent::models {

namespace {

using torch::autograd::AutogradContext;
using torch::autograd::variable_list;

// Per-thread buffers reused across steps: a training step frees and
// reallocates the same multi-MB gate and state tensors, which glibc serves by
// mmap (page faults and zeroing every step). A cached tensor is reused only
// when nothing else holds it or its storage (the graph that saved it is gone).
torch::Tensor workspace(int slot, at::IntArrayRef sizes) {
  thread_local std::array<torch::Tensor, 8> cache;
  auto& t = cache.at(slot);
  if (t.defined() && t.use_count() == 1 && t.storage().use_count() == 1 && t.sizes() == sizes) return t;
  t = torch::empty(sizes);
  return t;
}

struct FusedLstmFunction : public torch::autograd::Function<FusedLstmFunction> {
  static torch::Tensor forward(AutogradContext* ctx, const torch::Tensor& x, const torch::Tensor& w_ih,
                               const torch::Tensor& w_hh, const torch::Tensor& b_ih, const torch::Tensor& b_hh) {
    const int64_t B = x.size(0), L = x.size(1), F = x.size(2), H = w_hh.size(1);
    // time-major copies: every step's rows are contiguous
    auto xt = workspace(0, {L, B, F});
    xt.copy_(x.transpose(0, 1));  // time-major
    auto G = workspace(1, {L, B, 4 * H});
    auto G2 = G.view({L * B, 4 * H});
    torch::addmm_out(G2, b_ih + b_hh, xt.view({L * B, F}), w_ih.t());  // input projections
    auto Hs = workspace(2, {L, B, H}), Cs = workspace(3, {L, B, H});
    const auto w_hh_t = w_hh.t();
    for (int64_t t = 0; t < L; ++t) {
      auto Gt = G[t];
      if (t > 0) Gt.addmm_(Hs[t - 1], w_hh_t);
      lstm_gates_forward(Gt.data_ptr<float>(), t > 0 ? Cs[t - 1].data_ptr<float>() : nullptr, Cs[t].data_ptr<float>(),
                         Hs[t].data_ptr<float>(), B, H);
    }
    ctx->save_for_backward({xt, w_ih, w_hh, G, Cs, Hs});
    return Hs.transpose(0, 1).contiguous();  // (B, L, H)
  }

  static variable_list backward(AutogradContext* ctx, variable_list grad_out) {
    const auto saved = ctx->get_saved_variables();
    const auto &xt = saved[0], &w_ih = saved[1], &w_hh = saved[2], &G = saved[3], &Cs = saved[4], &Hs = saved[5];
    const int64_t L = xt.size(0), B = xt.size(1), F = xt.size(2), H = w_hh.size(1);
    const auto dY = grad_out[0].transpose(0, 1).contiguous();  // (L, B, H)
    auto dG = workspace(4, {L, B, 4 * H});
    auto dh = workspace(5, {B, H}).zero_(), dc = workspace(6, {B, H}).zero_();
    for (int64_t t = L - 1; t >= 0; --t) {
      dh.add_(dY[t]);
      lstm_gates_backward(G[t].data_ptr<float>(), t > 0 ? Cs[t - 1].data_ptr<float>() : nullptr, Cs[t].data_ptr<float>(),
                          dh.data_ptr<float>(), dc.data_ptr<float>(), dG[t].data_ptr<float>(), B, H);
      if (t > 0) torch::mm_out(dh, dG[t], w_hh);  // gradient into h_{t-1}
    }
    const auto dG2 = dG.view({L * B, 4 * H});
    torch::Tensor dw_hh = L > 1 ? torch::mm(dG.narrow(0, 1, L - 1).reshape({(L - 1) * B, 4 * H}).t(),
                                            Hs.narrow(0, 0, L - 1).reshape({(L - 1) * B, H}))
                                : torch::zeros_like(w_hh);
    const auto dw_ih = torch::mm(dG2.t(), xt.view({L * B, F}));
    const auto db = dG2.sum(0);
    torch::Tensor dx;
    if (ctx->needs_input_grad(0)) dx = torch::mm(dG2, w_ih).view({L, B, F}).transpose(0, 1);
    return {dx, dw_ih, dw_hh, db, db.clone()};
  }
};

}  // namespace

torch::Tensor fused_lstm(torch::nn::LSTM& lstm, const torch::Tensor& x) {
  const auto& o = lstm->options;
  const auto w = lstm->all_weights();
  if (o.num_layers() != 1 || o.bidirectional() || !o.batch_first() || !o.bias() || w.size() != 4 || !x.is_cpu() ||
      x.scalar_type() != torch::kFloat32 || x.dim() != 3 || x.size(1) == 0 || o.proj_size() != 0)
    return std::get<0>(lstm->forward(x));
  return FusedLstmFunction::apply(x, w[0], w[1], w[2], w[3]);
}

}  // namespace teleintent::models
