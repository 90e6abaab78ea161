#include "teleintent/models/grasp_models.h"

namespace teleintent::models {

namespace nn = torch::nn;

ConvBiLstmAutoencoderImpl::ConvBiLstmAutoencoderImpl(const ConvBiLstmAutoencoderOptions& o) : options(o) { reset(); }

void ConvBiLstmAutoencoderImpl::reset() {
  const auto& o = options;
  const bool s2d = o.space_to_depth();
  TORCH_CHECK(!s2d || o.image() % 2 == 0, "ConvBiLstmAutoencoder: space_to_depth needs an even image size, got ", o.image());
  if (s2d)
    e1 = register_module("e1", nn::Conv2d(nn::Conv2dOptions(4, o.c1(), 3).stride(1).padding(1)));
  else
    e1 = register_module("e1", nn::Conv2d(nn::Conv2dOptions(1, o.c1(), 5).stride(2).padding(2)));
  e2 = register_module("e2", nn::Conv2d(nn::Conv2dOptions(o.c1(), o.c2(), 3).stride(2).padding(1)));
  e3 = register_module("e3", nn::Conv2d(nn::Conv2dOptions(o.c2(), o.c3(), 3).stride(2).padding(1)));
  e4 = register_module("e4", nn::Conv2d(nn::Conv2dOptions(o.c3(), o.c4(), 3).stride(2).padding(1)));
  // spatial size after the first layer (half the image either way) and the three stride-2 convolutions
  int64_t s = s2d ? o.image() / 2 : (o.image() + 2 * 2 - 5) / 2 + 1;
  const int64_t s1 = s;
  s = (s + 2 - 3) / 2 + 1;
  const int64_t s2 = s;
  s = (s + 2 - 3) / 2 + 1;
  const int64_t s3 = s;
  s = (s + 2 - 3) / 2 + 1;
  grid_ = s;
  const int64_t flat = o.c4() * s * s;
  efc = register_module("efc", nn::Linear(flat, o.feature()));
  enc_lstm = register_module("enc_lstm", nn::LSTM(nn::LSTMOptions(o.feature(), o.hidden()).batch_first(true).bidirectional(true)));
  dec_lstm = register_module("dec_lstm", nn::LSTM(nn::LSTMOptions(2 * o.hidden(), o.hidden()).batch_first(true).bidirectional(true)));
  dfc = register_module("dfc", nn::Linear(2 * o.hidden(), flat));
  // mirrored decoder; output_padding restores the exact encoder sizes
  auto op = [](int64_t in, int64_t out, int64_t k, int64_t p) { return out - ((in - 1) * 2 - 2 * p + k); };
  const int64_t cc = o.coords() ? 2 : 0;
  const int64_t k = o.skips() ? 2 : 1;  // skips double the inputs of d2, d3, d4
  d1 = register_module("d1", nn::ConvTranspose2d(nn::ConvTranspose2dOptions(o.c4() + cc, o.c3(), 3).stride(2).padding(1).output_padding(op(s, s3, 3, 1))));
  d2 = register_module("d2", nn::ConvTranspose2d(nn::ConvTranspose2dOptions(k * o.c3(), o.c2(), 3).stride(2).padding(1).output_padding(op(s3, s2, 3, 1))));
  d3 = register_module("d3", nn::ConvTranspose2d(nn::ConvTranspose2dOptions(k * o.c2() + cc, o.c1(), 3).stride(2).padding(1).output_padding(op(s2, s1, 3, 1))));
  if (s2d)
    d4s = register_module("d4", nn::Conv2d(nn::Conv2dOptions(k * o.c1(), 4, 3).stride(1).padding(1)));
  else
    d4 = register_module("d4", nn::ConvTranspose2d(nn::ConvTranspose2dOptions(k * o.c1(), 1, 5).stride(2).padding(2).output_padding(op(s1, o.image(), 5, 2))));
  if (o.batch_norm()) {
    auto bn = [&](const char* name, int64_t c) { return register_module(name, nn::BatchNorm2d(c)); };
    be1 = bn("be1", o.c1()), be2 = bn("be2", o.c2()), be3 = bn("be3", o.c3()), be4 = bn("be4", o.c4());
    bd1 = bn("bd1", o.c3()), bd2 = bn("bd2", o.c2()), bd3 = bn("bd3", o.c1());
  }
}

namespace {
// conv -> BatchNorm (when there is one) -> ReLU
template <class Conv>
torch::Tensor layer(Conv& conv, nn::BatchNorm2d& bn, const torch::Tensor& x) {
  auto y = conv(x);
  if (bn) y = bn(y);
  return torch::relu(y);
}
// x (N, C, H, W) with 2 channels appended: x and y coordinates in [-1, 1]
torch::Tensor with_coords(const torch::Tensor& x) {
  const auto N = x.size(0), H = x.size(2), W = x.size(3);
  const auto yy = torch::linspace(-1, 1, H, x.options()).view({1, 1, H, 1}).expand({N, 1, H, W});
  const auto xx = torch::linspace(-1, 1, W, x.options()).view({1, 1, 1, W}).expand({N, 1, H, W});
  return torch::cat({x, yy, xx}, 1);
}
}  // namespace

torch::Tensor ConvBiLstmAutoencoderImpl::cnn(torch::Tensor x, std::vector<torch::Tensor>* maps) {
  if (options.space_to_depth()) x = torch::pixel_unshuffle(x, 2);  // (N, 4, H/2, W/2)
  x = layer(e1, be1, x);                                             // (N, c1, 50, 50)
  if (maps) maps->push_back(x);
  x = layer(e2, be2, x);                                             // (N, c2, 25, 25)
  if (maps) maps->push_back(x);
  x = layer(e3, be3, x);                                             // (N, c3, 13, 13)
  if (maps) maps->push_back(x);
  x = layer(e4, be4, x);                                             // (N, c4, 7, 7)
  x = efc(x.flatten(1));                                             // (N, feature)
  return options.feature_relu() ? torch::relu(x) : x;
}

torch::Tensor ConvBiLstmAutoencoderImpl::frame_features(const torch::Tensor& frames, std::vector<torch::Tensor>* maps) {
  TORCH_CHECK(frames.dim() == 5 && frames.size(2) == 1 && frames.size(3) == options.image() && frames.size(4) == options.image(),
              "ConvBiLstmAutoencoder expects frames (batch, seq, 1, ", options.image(), ", ", options.image(), "), got ",
              frames.sizes());
  const auto B = frames.size(0), S = frames.size(1);
  const auto x = frames.reshape({B * S, 1, options.image(), options.image()});  // (B*S, 1, H, W)
  if (!options.skips()) maps = nullptr;
  // Micro-batches: libtorch's CPU convolutions on a few channels at high
  // resolution run several times faster on 64 frames than on 448 at once.
  const int64_t chunk = options.frame_chunk();
  std::vector<torch::Tensor> parts;
  std::vector<std::vector<torch::Tensor>> part_maps;
  for (const auto& c : chunk <= 0 || B * S <= chunk ? std::vector<torch::Tensor>{x} : x.split(chunk)) {
    std::vector<torch::Tensor> m;
    parts.push_back(cnn(c, maps ? &m : nullptr));
    part_maps.push_back(std::move(m));
  }
  if (maps) {
    maps->clear();
    for (size_t l = 0; l < part_maps[0].size(); ++l) {
      std::vector<torch::Tensor> level;
      for (auto& pm : part_maps) level.push_back(pm[l]);
      auto m = level.size() == 1 ? level[0] : torch::cat(level);                        // (B*S, c, h, w)
      maps->push_back(m.reshape({B, S, m.size(1), m.size(2), m.size(3)}));
    }
  }
  return (parts.size() == 1 ? parts[0] : torch::cat(parts)).reshape({B, S, options.feature()});
}

std::vector<torch::Tensor> ConvBiLstmAutoencoderImpl::window_skips(const std::vector<torch::Tensor>& maps) {
  std::vector<torch::Tensor> out;
  for (const auto& m : maps) out.push_back(m.mean(1));
  return out;
}

torch::Tensor ConvBiLstmAutoencoderImpl::latent(const torch::Tensor& features) {
  auto out = std::get<0>(enc_lstm->forward(features));  // (B, S, 2*hidden)
  const auto H = options.hidden();
  // forward direction's last step and backward direction's first step
  return torch::cat({out.select(1, out.size(1) - 1).narrow(1, 0, H), out.select(1, 0).narrow(1, H, H)}, 1);  // (B, 2H)
}

torch::Tensor ConvBiLstmAutoencoderImpl::decode(const torch::Tensor& z, int64_t S, const std::vector<torch::Tensor>& skips) {
  const auto& o = options;
  TORCH_CHECK(skips.size() == (o.skips() ? 3u : 0u), "ConvBiLstmAutoencoder::decode: ", o.skips() ? 3 : 0,
              " skip maps expected, got ", skips.size());
  const auto B = z.size(0);
  auto h = std::get<0>(dec_lstm->forward(z.unsqueeze(1).expand({B, S, z.size(1)}).contiguous()));  // (B, S, 2H)
  const int64_t So = decoded_steps(S);
  if (So != S) h = h.narrow(1, S - 1, 1);                                                          // (B, 1, 2H)
  // skip level l (B, c, h, w) repeated for the So decoded steps: (B*So, c, h, w)
  auto skip = [&](const torch::Tensor& x, size_t l) {
    if (!o.skips()) return x;
    const auto& m = skips[l];
    return torch::cat({x, So == 1 ? m : m.unsqueeze(1).expand({B, So, m.size(1), m.size(2), m.size(3)}).reshape({B * So, m.size(1), m.size(2), m.size(3)})}, 1);
  };
  auto x = torch::relu(dfc(h)).reshape({B * So, o.c4(), grid_, grid_});                            // (B*So, c4, 7, 7)
  if (o.coords()) x = with_coords(x);
  x = layer(d1, bd1, x);                                                                            // (B*So, c3, 13, 13)
  x = layer(d2, bd2, skip(x, 2));                                                                   // (B*So, c2, 25, 25)
  x = skip(x, 1);
  if (o.coords()) x = with_coords(x);
  x = layer(d3, bd3, x);                                                                            // (B*So, c1, 50, 50)
  x = skip(x, 0);
  x = o.space_to_depth() ? torch::pixel_shuffle(d4s(x), 2) : d4(x);                                // (B*So, 1, 100, 100)
  return x.reshape({B, So, 1, o.image(), o.image()});
}

torch::Tensor ConvBiLstmAutoencoderImpl::forward(const torch::Tensor& frames) {
  std::vector<torch::Tensor> maps;
  const auto f = frame_features(frames, &maps);
  return decode(latent(f), frames.size(1), window_skips(maps));
}

LstmMdnImpl::LstmMdnImpl(const LstmMdnOptions& o) : options(o) { reset(); }

void LstmMdnImpl::reset() {
  const auto& o = options;
  const int64_t G = o.mask_grid();
  TORCH_CHECK(G == 0 || (o.latent() == G * G && o.heads() >= 0), "LstmMdn: a mask grid of ", G, " needs latent ", G * G,
              " and heads >= 0, got latent ", o.latent(), ", heads ", o.heads());
  const int64_t scene = G > 0 ? 6 * o.heads() : o.latent();  // what the dense layer sees of the scene
  hand_lstm = register_module("hand_lstm", nn::LSTM(nn::LSTMOptions(o.hand_features(), o.hand_hidden()).batch_first(true)));
  fc = register_module("fc", nn::Linear(scene + o.hand_hidden(), o.dense()));
  // the attended locations also reach the mixture head directly, so a component can sit on an object
  mdn = register_module("mdn", nn::Linear(o.dense() + (G > 0 ? scene : 0), 5 * o.components()));
  palm = register_module("palm", nn::Linear(o.dense(), 3));
  drop = register_module("drop", nn::Dropout(o.dropout()));
  if (G > 0 && o.heads() > 0) {
    query = register_module("query", nn::Linear(o.hand_hidden(), 3 * o.heads()));
    const auto c = (torch::arange(G, torch::kFloat32) + 0.5) / double(G);
    cells = register_buffer("cells", torch::stack({c.repeat({G}), c.repeat_interleave(G)}, 1));  // (G*G, 2): x, y
  }
}

torch::Tensor LstmMdnImpl::attend(const torch::Tensor& h, const torch::Tensor& occupancy) {
  const int64_t B = h.size(0), heads = options.heads();
  const auto q = query(h).view({B, heads, 3});
  const auto mu = torch::sigmoid(q.narrow(2, 0, 2));                                    // (B, heads, 2) query location
  const auto inv2s2 = 0.5 * torch::exp(-2.0 * q.select(2, 2).clamp(-5.0, 0.0));         // 1 / (2 sd^2), sd in [0.007, 1]
  const auto near = -(cells.view({1, 1, -1, 2}) - mu.unsqueeze(2)).pow(2).sum(3) * inv2s2.unsqueeze(2);  // (B, heads, G*G)
  const auto logits = torch::log(occupancy.clamp_min(1e-4)).unsqueeze(1) + near;       // occupied cells near the query
  const auto w = torch::softmax(logits, 2);
  const auto at = torch::matmul(w, cells);                                               // (B, heads, 2)
  const auto spread = (w * (cells.view({1, 1, -1, 2}) - at.unsqueeze(2)).pow(2).sum(3)).sum(2).add(1e-8).sqrt();
  // mean occupancy under the query's Gaussian: is there an object near it at all?
  const auto occ = (torch::softmax(near, 2) * occupancy.unsqueeze(1)).sum(2);
  return torch::cat({at, at - mu, spread.unsqueeze(2), occ.unsqueeze(2)}, 2).view({B, 6 * heads});
}

std::pair<torch::Tensor, torch::Tensor> LstmMdnImpl::forward(const torch::Tensor& latent, const torch::Tensor& hand) {
  TORCH_CHECK(latent.dim() == 2 && latent.size(1) == options.latent(), "LstmMdn expects latent (batch, ", options.latent(),
              "), got ", latent.sizes());
  TORCH_CHECK(hand.dim() == 3 && hand.size(2) == options.hand_features(), "LstmMdn expects hand (batch, seq, ",
              options.hand_features(), "), got ", hand.sizes());
  auto h = std::get<0>(hand_lstm->forward(hand));                       // (B, S, hand_hidden)
  h = h.select(1, h.size(1) - 1);                                        // (B, hand_hidden)
  if (options.mask_grid() > 0) {
    // heads 0: the mask is only the training prior (mask_prior), not an input
    const auto a = options.heads() > 0 ? attend(h, latent) : h.new_zeros({h.size(0), 0});  // (B, 6 heads)
    auto x = drop(torch::relu(fc(torch::cat({a, h}, 1))));               // (B, dense)
    auto n = palm(x);
    n = n / n.norm(2, 1, true).clamp_min(1e-6);
    return {mdn(torch::cat({x, a}, 1)), n};
  }
  auto x = drop(torch::relu(fc(torch::cat({latent, h}, 1))));            // (B, dense)
  auto n = palm(x);                                                      // (B, 3)
  n = n / n.norm(2, 1, true).clamp_min(1e-6);                            // unit palm normal
  return {mdn(x), n};                                                    // (B, 5K), (B, 3)
}

}  // namespace teleintent::models
