// Point-of-grasp models (thesis §3.3, Figs. 3.6 and 3.7).
//
// ConvBiLstmAutoencoder: per-frame CNN encoder -> BiLSTM over the 7 frames
// -> latent -> repeated 7 times -> BiLSTM -> per-frame CNN decoder -> 7 mask
// images, on the full 100x100 input. The thesis gives no layer sizes; the
// defaults are the lean net of BRIEF §6 (conv 16/32/64/64 with stride 2 ->
// fc 128 -> BiLSTM 64 per direction, mirrored decoder), chosen to keep the
// per-step cost of a CPU-only machine small (BRIEF §6 aimed at ~2 s per batch
// of 64 seven-frame windows; measured in the paper profile: ~6.3 s per step on
// 2 threads, 12-13 min per epoch at window stride 7, see docs/performance.md)
// while 4 stride-2 convolutions still bring 100x100 down to 7x7 with 64
// channels (3 136 features per frame).
//
// LstmMdn: the autoencoder's encoder (frozen) on the depth window, an LSTM
// over the 7-step hand features, concatenated, then an MDN head with K
// diagonal 2D Gaussians over the contact pixel and a palm-normal head.
#pragma once
#include <torch/nn.h>

#include <vector>

namespace teleintent::models {

struct ConvBiLstmAutoencoderOptions {
  TORCH_ARG(int64_t, image) = 100;
  TORCH_ARG(int64_t, c1) = 16;
  TORCH_ARG(int64_t, c2) = 32;
  TORCH_ARG(int64_t, c3) = 64;
  TORCH_ARG(int64_t, c4) = 64;
  TORCH_ARG(int64_t, feature) = 128;  // per-frame feature after the CNN
  TORCH_ARG(int64_t, hidden) = 64;    // BiLSTM units per direction; latent = 2 * hidden
  // The defaults below are the first (thesis-literal) net, which old runs were
  // trained with; configs/models/autoencoder.yaml turns them on (docs/grasp.md).
  // space_to_depth: the first layer is a 3x3 convolution on the 2x2
  // space-to-depth image (4 channels at half resolution) in place of a 5x5
  // stride-2 convolution on 1 channel, and the last is a 3x3 convolution to 4
  // channels followed by depth-to-space: few-channel full-resolution layers
  // were most of the step time (BRIEF §6). The image size must be even.
  TORCH_ARG(bool, space_to_depth) = false;
  TORCH_ARG(bool, batch_norm) = false;    // BatchNorm after every convolution (the plain net sat at the mean mask)
  TORCH_ARG(bool, coords) = false;        // 2 coordinate channels (x, y in [-1, 1]) into d1 and d3 (CoordConv)
  TORCH_ARG(bool, feature_relu) = true;   // ReLU on the per-frame feature (false: linear, no dead units)
  TORCH_ARG(bool, decode_last) = false;   // decode only the window's last mask (all 7 targets are one mask)
  TORCH_ARG(int64_t, frame_chunk) = 0;    // run the CNN over this many frames at a time (0 = all at once)
  // skips: U-Net skip connections. The window's mean of the encoder's maps
  // after e1, e2 and e3 (over its S frames; the mask is the scene's, the hand
  // moves) is concatenated into the inputs of d4, d3 and d2, so the decoder
  // draws outlines from full-resolution evidence instead of from the 128-number
  // latent alone (which blurred them). The latent still carries the scene for
  // the LSTM-MDN; the skip maps reach only the decoder.
  TORCH_ARG(bool, skips) = false;
};

class ConvBiLstmAutoencoderImpl : public torch::nn::Cloneable<ConvBiLstmAutoencoderImpl> {
 public:
  explicit ConvBiLstmAutoencoderImpl(const ConvBiLstmAutoencoderOptions& o = {});
  void reset() override;
  // frames (B, S, 1, H, W) -> per-frame features (B, S, feature). With skips
  // and `maps`, also the per-frame encoder maps after e1, e2, e3, each (B, S, c, h, w).
  torch::Tensor frame_features(const torch::Tensor& frames, std::vector<torch::Tensor>* maps = nullptr);
  // per-frame features (B, S, feature) -> latent (B, 2*hidden)
  torch::Tensor latent(const torch::Tensor& features);
  // per-frame maps (B, S, c, h, w) -> the window's skip inputs (B, c, h, w): the mean over S
  static std::vector<torch::Tensor> window_skips(const std::vector<torch::Tensor>& maps);
  // latent (B, 2*hidden), S -> mask logits (B, S, 1, H, W); (B, 1, 1, H, W), the last, with decode_last.
  // skips: window_skips() of the same windows, required with options.skips(), empty otherwise.
  torch::Tensor decode(const torch::Tensor& z, int64_t S, const std::vector<torch::Tensor>& skips = {});
  // frames (B, S, 1, H, W) -> mask logits, as decode()
  torch::Tensor forward(const torch::Tensor& frames);
  int64_t decoded_steps(int64_t S) const { return options.decode_last() ? 1 : S; }
  int64_t grid() const { return grid_; }

  ConvBiLstmAutoencoderOptions options;
  torch::nn::Conv2d e1{nullptr}, e2{nullptr}, e3{nullptr}, e4{nullptr};
  torch::nn::Linear efc{nullptr}, dfc{nullptr};
  torch::nn::LSTM enc_lstm{nullptr}, dec_lstm{nullptr};
  torch::nn::ConvTranspose2d d1{nullptr}, d2{nullptr}, d3{nullptr}, d4{nullptr};
  torch::nn::Conv2d d4s{nullptr};  // the last layer with space_to_depth (then depth-to-space)
  // BatchNorm after e1..e4 and d1..d3 (batch_norm only)
  torch::nn::BatchNorm2d be1{nullptr}, be2{nullptr}, be3{nullptr}, be4{nullptr}, bd1{nullptr}, bd2{nullptr}, bd3{nullptr};
  // the per-frame CNN, up to the feature (B*S frames, 1, H, W) -> (B*S, feature);
  // maps (non-null): the activations after e1, e2, e3 are appended
  torch::Tensor cnn(torch::Tensor x, std::vector<torch::Tensor>* maps = nullptr);

 private:
  int64_t grid_ = 7;
};
TORCH_MODULE(ConvBiLstmAutoencoder);

struct LstmMdnOptions {
  LstmMdnOptions(int64_t latent, int64_t hand_features) : latent_(latent), hand_features_(hand_features) {}
  TORCH_ARG(int64_t, latent);         // the frozen encoder's latent size
  TORCH_ARG(int64_t, hand_features);  // velocity 3 + relative position 3 + palm normal 3
  TORCH_ARG(int64_t, hand_hidden) = 64;
  TORCH_ARG(int64_t, dense) = 128;
  TORCH_ARG(int64_t, components) = 5;  // thesis: 5
  TORCH_ARG(double, dropout) = 0.1;
  // > 0: the scene input is the decoded object mask pooled to mask_grid x
  // mask_grid cells (occupancy in [0, 1], latent = mask_grid^2), read through
  // `heads` spatial attention heads instead of being concatenated (docs/grasp.md).
  TORCH_ARG(int64_t, mask_grid) = 0;
  TORCH_ARG(int64_t, heads) = 5;
};

class LstmMdnImpl : public torch::nn::Cloneable<LstmMdnImpl> {
 public:
  explicit LstmMdnImpl(const LstmMdnOptions& o);
  void reset() override;
  // latent (B, latent), hand (B, S, hand_features) -> raw MDN (B, 5K) and palm normal (B, 3, unit)
  std::pair<torch::Tensor, torch::Tensor> forward(const torch::Tensor& latent, const torch::Tensor& hand);
  // Mask attention (mask_grid > 0): hand state h (B, hand_hidden) and cell
  // occupancy (B, G*G) -> per head the attended location, its offset from the
  // head's query, spread and mean occupancy (B, 6 * heads), image-size units.
  torch::Tensor attend(const torch::Tensor& h, const torch::Tensor& occupancy);

  LstmMdnOptions options;
  torch::nn::LSTM hand_lstm{nullptr};
  torch::nn::Linear fc{nullptr}, mdn{nullptr}, palm{nullptr}, query{nullptr};
  torch::nn::Dropout drop{nullptr};
  torch::Tensor cells;  // (G*G, 2) cell centres (x, y) / image size, row-major
};
TORCH_MODULE(LstmMdn);

}  // namespace teleintent::models
