#include "teleintent/runs/beta_seq_run.h"

#include <torch/torch.h>

#include <filesystem>
#include <sstream>

#include "teleintent/core/config.h"
#include "teleintent/dist/beta_loss.h"
#include "teleintent/runs/target_batches.h"

namespace teleintent::runs {

void write_string_list(torch::serialize::OutputArchive& ar, const std::string& key, const std::vector<std::string>& v) {
  std::string joined;
  for (const auto& s : v) joined += s + '\n';
  ar.write(key, c10::IValue(joined));
}

std::vector<std::string> read_string_list(torch::serialize::InputArchive& ar, const std::string& key) {
  c10::IValue v;
  ar.read(key, v);
  std::vector<std::string> out;
  std::istringstream in(v.toStringRef());
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

void save_oof_tracks(const std::string& path, const std::vector<std::string>& names, const std::vector<BetaTrack>& tracks) {
  save_checkpoint(path, [&](torch::serialize::OutputArchive& ar) {
    write_string_list(ar, "names", names);
    for (size_t i = 0; i < tracks.size(); ++i) {
      ar.write("alpha_" + std::to_string(i), torch::tensor(tracks[i].alpha));
      ar.write("beta_" + std::to_string(i), torch::tensor(tracks[i].beta));
    }
  });
}

bool load_oof_tracks(const std::string& path, std::vector<std::string>& names, std::vector<BetaTrack>& tracks) {
  if (!std::filesystem::exists(path)) return false;
  load_checkpoint(path, [&](torch::serialize::InputArchive& ar) {
    names = read_string_list(ar, "names");
    tracks.assign(names.size(), {});
    for (size_t i = 0; i < names.size(); ++i) {
      torch::Tensor a, b;
      ar.read("alpha_" + std::to_string(i), a);
      ar.read("beta_" + std::to_string(i), b);
      tracks[i].alpha.assign(a.data_ptr<float>(), a.data_ptr<float>() + a.numel());
      tracks[i].beta.assign(b.data_ptr<float>(), b.data_ptr<float>() + b.numel());
    }
  });
  return true;
}

BetaSeqRun load_beta_seq_run(const std::string& run_dir) {
  BetaSeqRun run;
  run.dir = run_dir;
  run.checkpoint = load_run_checkpoint(run_dir, ModelTask::kTargetSequence, run.info, [&](torch::serialize::InputArchive& ar) {
    run.kind = &find_model_kind(run.info.kind, run_dir + "/best.pt");
    run.cfg = config::resolve<BetaSeqRunConfig>(YAML::Load(run.info.config_yaml));
    torch::serialize::InputArchive extra, model;
    ar.read("task", extra);
    torch::Tensor mean, stdev;
    extra.read("norm_mean", mean);
    extra.read("norm_std", stdev);
    run.norm.mean.assign(mean.data_ptr<float>(), mean.data_ptr<float>() + mean.numel());
    run.norm.stdev.assign(stdev.data_ptr<float>(), stdev.data_ptr<float>() + stdev.numel());
    c10::IValue k;
    extra.read("num_objects", k);
    run.num_objects = static_cast<int>(k.toInt());
    run.splits.lstm_train = read_string_list(extra, "split_lstm_train");
    run.splits.blend = read_string_list(extra, "split_blend");
    run.splits.val = read_string_list(extra, "split_val");
    run.splits.test = read_string_list(extra, "split_test");
    if (c10::IValue hz; extra.try_read("rate_hz", hz) && hz.isDouble()) run.rate_hz = hz.toDouble();
    run.model = run.kind->build_sequence(run.cfg.model, run.norm.dim());
    ar.read("model", model);
    load_module_checked(*run.model, model);
  });
  run.model->eval();
  warn_unfinished(run_dir, run.info, run.cfg.train.epochs, run.cfg.train.patience);
  return run;
}

std::vector<BetaTrack> predict_beta(BetaSeqRun& run, const std::vector<PreparedEpisode>& eps) {
  torch::NoGradGuard ng;
  run.model->eval();
  std::vector<BetaTrack> out;
  const int L = run.cfg.data.lookback;
  for (const auto& e : eps) {
    torch::Tensor raw;
    if (L > 0) {
      std::vector<Window> w;
      for (int64_t t = 0; t < e.T; ++t) w.push_back({0, static_cast<int32_t>(t)});
      std::vector<int64_t> idx(e.T);
      for (int64_t t = 0; t < e.T; ++t) idx[t] = t;
      std::vector<PreparedEpisode> one{e};
      const TargetBatch b = make_window_batch(one, w, idx.data(), e.T, L);
      raw = run.model->forward_last(b.x);  // (T, 2)
    } else {
      const auto x = torch::from_blob(const_cast<float*>(e.x.data()), {1, e.T, static_cast<int64_t>(e.x.size() / e.T)});
      raw = run.model->forward(x).squeeze(0);  // (T, 2)
    }
    const auto h = dist::beta_head(raw, run.cfg.data.k_max);
    BetaTrack tr;
    const auto a = h.alpha.contiguous(), b = h.beta.contiguous();
    tr.alpha.assign(a.data_ptr<float>(), a.data_ptr<float>() + e.T);
    tr.beta.assign(b.data_ptr<float>(), b.data_ptr<float>() + e.T);
    out.push_back(std::move(tr));
  }
  return out;
}

}  // namespace teleintent::runs
