#include "teleintent/runs/mdn_run.h"

#include <torch/torch.h>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "teleintent/core/config.h"
#include "teleintent/core/error.h"
#include "teleintent/core/hash.h"
#include "teleintent/core/run_dir.h"
#include "teleintent/dist/mixture.h"

namespace teleintent::runs {

namespace {
// Hand features (data/grasp_hand.h) and labels of one episode, without the
// encoder latents.
MdnEpisode mdn_inputs(const data::Episode& e, data::GraspHandSet set) {
  MdnEpisode m;
  m.T = e.num_samples();
  m.hand_dim = data::grasp_hand_dim(set);
  m.hand.resize(size_t(m.T * m.hand_dim));
  const auto cam = data::grasp_camera(e);
  for (int64_t t = 0; t < m.T; ++t) {
    const auto& q = e.effector_position[t];
    const data::GraspHandSample s{e.hand_velocity[t], e.hand_position[t], e.hand_palm_normal[t], {q[0], q[1], q[2]}};
    data::grasp_hand_row(set, s, e.hand_position[0], cam, m.hand.data() + t * m.hand_dim);
  }
  m.target[0] = static_cast<float>(e.grasp.contact_pixel[0] / e.grasp.width);
  m.target[1] = static_cast<float>(e.grasp.contact_pixel[1] / e.grasp.height);
  const auto palm = data::grasp_palm_label(set, cam, e.grasp.contact_palm_normal);  // in the palm head's frame
  for (int k = 0; k < 3; ++k) m.palm[k] = palm[k];
  return m;
}

std::vector<MdnEpisode> hand_only_inputs(const std::vector<const data::Episode*>& eps, data::GraspHandSet hand) {
  std::vector<MdnEpisode> out;
  out.reserve(eps.size());
  for (const auto* e : eps) out.push_back(mdn_inputs(*e, hand));
  return out;
}

}  // namespace

std::vector<MdnEpisode> prepare_mdn_episodes(models::ConvBiLstmAutoencoder& ae, const std::vector<const data::Episode*>& eps,
                                             data::GraspHandSet hand, int window, const FrameDataConfig& input,
                                             int64_t mask_grid) {
  torch::NoGradGuard ng;
  const bool was_training = ae->is_training();
  ae->eval();
  std::vector<MdnEpisode> out;
  for (size_t i = 0; i < eps.size(); ++i) {
    const auto& ep = *eps[i];
    const auto& g = ep.grasp;
    MdnEpisode m = mdn_inputs(ep, hand);
    // per-frame CNN features once, then the frozen BiLSTM over each window
    std::vector<const data::Episode*> one{&ep};
    std::vector<FrameWindow> fw;
    std::vector<int64_t> idx;
    for (int64_t f = 0; f < m.T; ++f) fw.push_back({0, static_cast<int32_t>(f)}), idx.push_back(f);
    const auto frames = make_frame_batch(one, fw, idx.data(), m.T, 1, input).x;  // (T, 1, 1, H, W)
    std::vector<torch::Tensor> maps;  // with skips and a mask to decode: per-frame encoder maps
    const auto feat = ae->frame_features(frames.view({1, m.T, 1, g.height, g.width}), mask_grid > 0 ? &maps : nullptr).squeeze(0);  // (T, F)
    std::vector<torch::Tensor> wins;
    for (int64_t t = 0; t < m.T; ++t) {
      std::vector<int64_t> rows;
      for (int s = 0; s < window; ++s) rows.push_back(std::max<int64_t>(0, t - (window - 1) + s));
      wins.push_back(feat.index_select(0, torch::tensor(rows)));
    }
    auto lat = ae->latent(torch::stack(wins));  // (T, latent)
    if (mask_grid > 0) lat = mask_cells(ae, lat, window, mask_grid, sliding_window_skips(maps, window));
    lat = lat.contiguous();
    m.latent.assign(lat.data_ptr<float>(), lat.data_ptr<float>() + lat.numel());
    out.push_back(std::move(m));
  }
  if (was_training) ae->train();
  return out;
}

namespace {

constexpr char kCacheMagic[8] = {'T', 'I', 'F', 'C', 'A', 'C', 'H', '1'};

uint64_t frames_key(const AutoencoderRun& ae, const std::vector<const data::Episode*>& eps) {
  Hasher h;
  h.add_value(static_cast<int64_t>(ae.cfg.data.window)).add_value(ae.cfg.data.depth_scale_m);
  h.add(ae.cfg.data.input).add_value(ae.cfg.data.height_scale_m);
  for (const auto* e : eps) {
    h.add(e->name).add_value(e->num_samples()).add_value(e->grasp.height).add_value(e->grasp.width);
    h.add(e->grasp.depth.data(), e->grasp.depth.size() * sizeof(uint16_t));
  }
  return h.value();
}

// Reads the latents into `out` (whose T are known); false when the file is
// absent, foreign, truncated or its checksum does not match.
bool read_cache(const std::string& path, std::vector<MdnEpisode>& out, int64_t L) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  char magic[8];
  uint64_t n = 0, l = 0;
  in.read(magic, 8).read(reinterpret_cast<char*>(&n), 8).read(reinterpret_cast<char*>(&l), 8);
  if (!in || std::memcmp(magic, kCacheMagic, 8) != 0 || n != out.size() || int64_t(l) != L) return false;
  Hasher h;
  for (auto& m : out) {
    uint64_t T = 0;
    in.read(reinterpret_cast<char*>(&T), 8);
    if (!in || int64_t(T) != m.T) return false;
    m.latent.resize(size_t(T * L));
    in.read(reinterpret_cast<char*>(m.latent.data()), std::streamsize(m.latent.size() * sizeof(float)));
    if (!in) return false;
    h.add(m.latent.data(), m.latent.size() * sizeof(float));
  }
  uint64_t sum = 0;
  in.read(reinterpret_cast<char*>(&sum), 8);
  return in && sum == h.value() && in.peek() == std::char_traits<char>::eof();
}

void write_cache(const std::string& path, const std::vector<MdnEpisode>& eps, int64_t L) {
  std::string buf(kCacheMagic, 8);
  auto put = [&](uint64_t v) { buf.append(reinterpret_cast<const char*>(&v), 8); };
  put(eps.size());
  put(static_cast<uint64_t>(L));
  Hasher h;
  for (const auto& m : eps) {
    put(static_cast<uint64_t>(m.T));
    buf.append(reinterpret_cast<const char*>(m.latent.data()), m.latent.size() * sizeof(float));
    h.add(m.latent.data(), m.latent.size() * sizeof(float));
  }
  put(h.value());
  write_file_atomic(path, buf);
}

}  // namespace

std::string mdn_cache_path(const AutoencoderRun& ae, const std::vector<const data::Episode*>& eps, int64_t mask_grid) {
  const uint64_t ck = ae.checkpoint_hash ? ae.checkpoint_hash : file_hash(ae.checkpoint);
  const std::string kind = mask_grid > 0 ? "-mask" + std::to_string(mask_grid) : "";
  return (std::filesystem::path(ae.dir) / "feature_cache" / (hex64(ck) + "-" + hex64(frames_key(ae, eps)) + kind + ".bin"))
      .string();
}

std::vector<MdnEpisode> cached_mdn_episodes(AutoencoderRun& ae, const std::vector<const data::Episode*>& eps,
                                            data::GraspHandSet hand, bool* hit, int64_t mask_grid) {
  if (ae.checkpoint_hash && file_hash(ae.checkpoint) != ae.checkpoint_hash)
    throw DataError(ae.checkpoint + ": changed since the encoder was loaded (a run still training?); rerun when it is done");
  const std::string path = mdn_cache_path(ae, eps, mask_grid);
  const int64_t L = mask_grid > 0 ? mask_grid * mask_grid : 2 * ae.cfg.model.hidden;
  // hand features and labels are cheap and computed every time; only the
  // encoder output comes from the cache
  auto out = hand_only_inputs(eps, hand);
  if (read_cache(path, out, L)) {
    spdlog::info("encoder features of {} episodes from the cache {}", eps.size(), path);
    if (hit) *hit = true;
    return out;
  }
  if (hit) *hit = false;
  if (std::filesystem::exists(path)) spdlog::warn("{}: damaged or foreign feature cache, recomputing", path);
  spdlog::info("computing encoder features of {} episodes (frozen encoder {})", eps.size(), ae.checkpoint);
  auto fresh = prepare_mdn_episodes(ae.model, eps, hand, ae.cfg.data.window, ae.cfg.data, mask_grid);
  try {
    std::filesystem::create_directories(std::filesystem::path(path).parent_path());
    write_cache(path, fresh, L);
  } catch (const std::exception& ex) {
    spdlog::warn("feature cache not written ({}); training goes on without it", ex.what());
  }
  return fresh;
}

void check_frame_size(const AutoencoderRun& ae, const std::vector<const data::Episode*>& eps) {
  const int64_t n = ae.model->options.image();
  for (const auto* e : eps)
    if (e->grasp.height != n || e->grasp.width != n)
      throw DataError("episode '" + e->name + "': depth frames of " + std::to_string(e->grasp.height) + "x" +
                      std::to_string(e->grasp.width) + ", the autoencoder " + ae.dir + " was trained on " +
                      std::to_string(n) + "x" + std::to_string(n));
}

std::vector<MdnEpisode> mdn_model_inputs(const MdnModelConfig& m, AutoencoderRun& ae,
                                         const std::vector<const data::Episode*>& eps, data::GraspHandSet hand) {
  if (m.encoder) check_frame_size(ae, eps);
  if (m.encoder) return cached_mdn_episodes(ae, eps, hand, nullptr, mdn_mask_grid(m, ae));
  return hand_only_inputs(eps, hand);  // a hand-only model reads no encoder output: no frames, no cache
}

MdnBatch make_mdn_batch(const std::vector<MdnEpisode>& eps, const std::vector<std::pair<int32_t, int32_t>>& w,
                        const int64_t* idx, int64_t n, int window, const std::vector<float>& mean,
                        const std::vector<float>& sd) {
  const int64_t L = static_cast<int64_t>(eps[0].latent.size() / eps[0].T);
  const int D = eps[0].hand_dim;
  MdnBatch b{torch::empty({n, L}), torch::empty({n, window, D}), torch::empty({n, 2}), torch::empty({n, 3})};
  float *pl = b.latent.data_ptr<float>(), *ph = b.hand.data_ptr<float>(), *pt = b.target.data_ptr<float>(),
        *pp = b.palm.data_ptr<float>();
  for (int64_t i = 0; i < n; ++i) {
    const auto& [e, t] = w[idx[i]];
    const auto& m = eps[e];
    std::copy_n(m.latent.data() + int64_t(t) * L, L, pl + i * L);
    for (int s = 0; s < window; ++s) {
      const int64_t k = std::max<int64_t>(0, t - (window - 1) + s);
      for (int j = 0; j < D; ++j) ph[(i * window + s) * D + j] = (m.hand[k * D + j] - mean[j]) / sd[j];
    }
    pt[2 * i] = m.target[0], pt[2 * i + 1] = m.target[1];
    for (int j = 0; j < 3; ++j) pp[3 * i + j] = m.palm[j];
  }
  return b;
}

MdnRun load_mdn_run(const std::string& run_dir) {
  MdnRun run;
  run.dir = run_dir;
  run.checkpoint = load_run_checkpoint(run_dir, ModelTask::kGraspMdn, run.info, [&](torch::serialize::InputArchive& ar) {
    YAML::Node stored = YAML::Load(run.info.config_yaml);
    // runs from before data.hand_features existed were trained on the thesis's inputs
    if (stored["data"] && !stored["data"]["hand_features"]) stored["data"]["hand_features"] = "relative";
    run.cfg = config::resolve<MdnRunConfig>(stored);
    torch::serialize::InputArchive extra, model;
    ar.read("task", extra);
    torch::Tensor mean, sd;
    c10::IValue window, ae_run;
    extra.read("hand_mean", mean);
    extra.read("hand_std", sd);
    extra.read("window", window);
    extra.read("autoencoder_run", ae_run);
    if (c10::IValue v; extra.try_read("autoencoder_checksum", v) && v.isString()) run.autoencoder_checksum = v.toStringRef();
    if (c10::IValue v; extra.try_read("rate_hz", v) && v.isDouble()) run.rate_hz = v.toDouble();
    run.hand_mean.assign(mean.data_ptr<float>(), mean.data_ptr<float>() + mean.numel());
    run.hand_std.assign(sd.data_ptr<float>(), sd.data_ptr<float>() + sd.numel());
    run.window = static_cast<int>(window.toInt());
    const std::string ae_dir = ae_run.toStringRef();
    if (!std::filesystem::is_directory(ae_dir))
      throw RunInputError(run_dir + ": its autoencoder run " + ae_dir + " is gone (the LSTM-MDN needs its frozen encoder)");
    run.autoencoder = load_autoencoder_run(ae_dir);
    const std::string& now = run.autoencoder.info.checksum;
    if (!run.autoencoder_checksum.empty() && !now.empty() && run.autoencoder_checksum != now)
      throw RunInputError(run_dir + ": trained on the autoencoder checkpoint with payload checksum " + run.autoencoder_checksum +
                      ", but " + run.autoencoder.checkpoint + " holds " + now +
                      " (the autoencoder run was replaced or retrained since; train the LSTM-MDN again)");
    const auto& m = run.cfg.model;
    const int D = data::grasp_hand_dim(run.cfg.data.hand_set());
    if (static_cast<int>(run.hand_mean.size()) != D || static_cast<int>(run.hand_std.size()) != D)
      throw DataError(run_dir + ": hand_mean/hand_std of " + std::to_string(run.hand_mean.size()) + " features, data.hand_features '" +
                      run.cfg.data.hand_features + "' has " + std::to_string(D));
    run.model = models::LstmMdn(mdn_options(m, run.autoencoder, D));
    ar.read("model", model);
    load_module_checked(*run.model, model);
  });
  run.model->eval();
  warn_unfinished(run_dir, run.info, run.cfg.train.epochs, run.cfg.train.patience);
  return run;
}

std::pair<std::vector<float>, std::vector<float>> hand_moments(const std::vector<MdnEpisode>& eps) {
  const int D = eps.empty() ? 0 : eps[0].hand_dim;
  std::vector<double> s(D, 0), s2(D, 0);
  double n = 0;
  for (const auto& e : eps)
    for (int64_t t = 0; t < e.T; ++t, n += 1)
      for (int j = 0; j < D; ++j) {
        const double x = e.hand[t * D + j];
        s[j] += x, s2[j] += x * x;
      }
  std::vector<float> mean(D), sd(D);
  for (int j = 0; j < D; ++j) {
    const double mu = n > 0 ? s[j] / n : 0.0, var = n > 0 ? s2[j] / n - mu * mu : 0.0;
    mean[j] = float(mu);
    sd[j] = float(var > 1e-12 ? std::sqrt(var) : 1.0);
  }
  return {mean, sd};
}

// In chunks of 256 windows, to bound the decoder's memory.
torch::Tensor mask_cells(models::ConvBiLstmAutoencoder& ae, const torch::Tensor& lat, int64_t S, int64_t G,
                         const std::vector<torch::Tensor>& skips) {
  const int64_t k = ae->options.image() / G;
  if (lat.size(0) == 0) return torch::empty({0, G * G});
  std::vector<torch::Tensor> parts;
  for (int64_t i = 0; i < lat.size(0); i += 256) {
    const int64_t n = std::min<int64_t>(256, lat.size(0) - i);
    std::vector<torch::Tensor> sk;
    for (const auto& m : skips) sk.push_back(m.narrow(0, i, n));
    const auto m = torch::sigmoid(ae->decode(lat.narrow(0, i, n), S, sk).select(1, -1));  // (n, 1, H, W)
    parts.push_back(torch::avg_pool2d(m, k).flatten(1));                                   // (n, G*G)
  }
  return torch::cat(parts);
}

std::vector<torch::Tensor> sliding_window_skips(const std::vector<torch::Tensor>& maps, int64_t S) {
  std::vector<torch::Tensor> out;
  for (const auto& m : maps) {
    const int64_t T = m.size(1);
    const auto flat = m.reshape({T, -1}).t();                                   // (P, T)
    const auto padded = torch::cat({flat.narrow(1, 0, 1).expand({flat.size(0), S - 1}), flat}, 1);  // (P, T + S - 1)
    const auto mean = torch::avg_pool1d(padded.unsqueeze(1), S, 1).squeeze(1);  // (P, T)
    out.push_back(mean.t().reshape({T, m.size(2), m.size(3), m.size(4)}).contiguous());
  }
  return out;
}

torch::Tensor mdn_latent(const MdnModelConfig& m, const torch::Tensor& latent) {
  return m.encoder ? latent : latent.narrow(1, 0, 0);
}

int64_t mdn_latent_size(const MdnModelConfig& m, const AutoencoderRun& ae) {
  const int64_t G = mdn_mask_grid(m, ae);
  return !m.encoder ? 0 : G > 0 ? G * G : 2 * ae.cfg.model.hidden;
}

bool mdn_has_fused_path(const MdnModelConfig& m) {
  return !(m.encoder && m.scene == "mask") || (m.mask_prior && m.heads == 0);
}

int64_t mdn_mask_grid(const MdnModelConfig& m, const AutoencoderRun& ae) {
  if (m.mask_prior && (!m.encoder || m.scene != "mask"))
    throw ConfigError("model.mask_prior: needs model.encoder: true and model.scene: mask (the prior is the decoded mask)");
  if (!m.encoder || m.scene != "mask") return 0;
  if (m.heads == 0 && !m.mask_prior)
    throw ConfigError("model.heads: 0 leaves the mask unused; expected heads >= 1 or model.mask_prior: true");
  const int64_t image = ae.model->options.image();
  if (image % m.mask_grid != 0)
    throw ConfigError("model.mask_grid: " + std::to_string(m.mask_grid) + " does not divide the autoencoder's image size " +
                      std::to_string(image) + " (" + ae.dir + ")");
  return m.mask_grid;
}

models::LstmMdnOptions mdn_options(const MdnModelConfig& m, const AutoencoderRun& ae, int hand_dim) {
  return models::LstmMdnOptions(mdn_latent_size(m, ae), hand_dim)
      .hand_hidden(m.hand_hidden)
      .dense(m.dense)
      .components(m.components)
      .dropout(m.dropout)
      .mask_grid(mdn_mask_grid(m, ae))
      .heads(m.heads);
}

MdnTrack predict_mdn(MdnRun& run, const MdnEpisode& ep) {
  torch::NoGradGuard ng;
  run.model->eval();
  const std::vector<MdnEpisode> one{ep};  // copy: make_mdn_batch indexes a vector
  std::vector<std::pair<int32_t, int32_t>> w;
  std::vector<int64_t> idx;
  for (int64_t t = 0; t < ep.T; ++t) w.push_back({0, int32_t(t)}), idx.push_back(t);
  std::vector<torch::Tensor> raw, palm;
  for (int64_t s = 0; s < ep.T; s += 512) {
    const int64_t n = std::min<int64_t>(512, ep.T - s);
    const auto b = make_mdn_batch(one, w, idx.data() + s, n, run.window, run.hand_mean, run.hand_std);
    auto [r, p] = run.model->forward(mdn_latent(run.cfg.model, b.latent), b.hand);
    raw.push_back(r), palm.push_back(p);
  }
  return {torch::cat(raw).contiguous(), torch::cat(palm).contiguous()};
}

}  // namespace teleintent::runs
