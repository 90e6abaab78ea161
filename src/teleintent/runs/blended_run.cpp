#include "teleintent/runs/blended_run.h"

#include <torch/torch.h>

#include <algorithm>

#include "teleintent/core/config.h"
#include "teleintent/dist/beta.h"

namespace teleintent::runs {

int64_t blend_input_dim(int K, int max_obstacles) { return K + 2 + K + K + 4 * max_obstacles + 2; }

BlendInputs blend_inputs(const PreparedEpisode& e, const BetaTrack& beta, double baseline_beta, int max_obstacles,
                         double k_max) {
  const auto& ep = *e.source;
  BlendInputs in;
  in.T = e.T;
  in.K = static_cast<int64_t>(e.u.size());
  in.dim = blend_input_dim(static_cast<int>(in.K), max_obstacles);
  in.x.reserve(in.T * in.dim);
  baselines::GoalPosterior gp(baselines::episode_goals(ep), baseline_beta);
  const auto path = baselines::episode_path(ep);
  gp.reset(path[0]);
  const double sx = ep.scene.start[0], sy = ep.scene.start[1];
  for (int64_t t = 0; t < in.T; ++t) {
    const auto lp = dist::cell_probabilities(beta.alpha[t], beta.beta[t], e.u);
    const auto& bp = t == 0 ? gp.posterior() : gp.update(path[t]);
    for (double p : lp) in.x.push_back(static_cast<float>(p)), in.lstm_p.push_back(p);
    in.x.push_back(static_cast<float>(beta.alpha[t] / k_max));
    in.x.push_back(static_cast<float>(beta.beta[t] / k_max));
    for (double p : bp) in.x.push_back(static_cast<float>(p)), in.base_p.push_back(p);
    for (double u : e.u) in.x.push_back(static_cast<float>(u));
    for (int m = 0; m < max_obstacles; ++m) {
      if (m < static_cast<int>(ep.scene.obstacles.size())) {
        const auto& o = ep.scene.obstacles[m];
        in.x.insert(in.x.end(), {static_cast<float>(o.x - sx), static_cast<float>(o.y - sy), o.radius, 1.f});
      } else {
        in.x.insert(in.x.end(), {0.f, 0.f, 0.f, 0.f});
      }
    }
    in.x.push_back(static_cast<float>(path[t].x - sx));
    in.x.push_back(static_cast<float>(path[t].y - sy));
  }
  return in;
}

void upgrade_blended_config(YAML::Node& stored) {
  auto m = stored["model"];
  if (!m || !m.IsMap() || m["combine"]) return;
  m["combine"] = m["residual"] && m["residual"].as<bool>(false) ? "residual" : "mlp";
  m.remove("residual");
}

models::BlendedMlp make_blended_model(const BlendedModelConfig& m, int64_t dim, int64_t K) {
  return models::BlendedMlp(models::BlendedMlpOptions(dim, K)
                                .dense1(m.dense1)
                                .dense2(m.dense2)
                                .dropout(m.dropout)
                                .residual(m.combine == "residual")
                                .pool(m.combine == "pool")
                                .baseline_offset(K + 2));
}

BlendedRun load_blended_run(const std::string& run_dir) {
  BlendedRun run;
  run.dir = run_dir;
  run.checkpoint = load_run_checkpoint(run_dir, ModelTask::kTargetBlend, run.info, [&](torch::serialize::InputArchive& ar) {
    YAML::Node stored = YAML::Load(run.info.config_yaml);
    upgrade_blended_config(stored);
    run.cfg = config::resolve<BlendedRunConfig>(stored);
    torch::serialize::InputArchive extra, model;
    ar.read("task", extra);
    c10::IValue v;
    extra.read("baseline_beta", v), run.baseline_beta = v.toDouble();
    extra.read("input_dim", v), run.dim = v.toInt();
    extra.read("lstm_run", v), run.lstm_run = v.toStringRef();
    if (extra.try_read("lstm_checksum", v) && v.isString()) run.lstm_checksum = v.toStringRef();
    const int64_t K = run.dim - 4 * run.cfg.blend.max_obstacles - 4;
    run.model = make_blended_model(run.cfg.model, run.dim, K / 3);
    ar.read("model", model);
    load_module_checked(*run.model, model);
  });
  run.model->eval();
  warn_unfinished(run_dir, run.info, run.cfg.train.epochs, run.cfg.train.patience);
  return run;
}

void check_blend_lstm(const BlendedRun& blend, const BetaSeqRun& lstm) {
  if (blend.lstm_checksum.empty() || lstm.info.checksum.empty() || blend.lstm_checksum == lstm.info.checksum) return;
  throw RunInputError(blend.dir + ": trained on the LSTM checkpoint with payload checksum " + blend.lstm_checksum + ", but " +
                  lstm.checkpoint + " holds " + lstm.info.checksum +
                  " (the LSTM run was replaced or retrained since; train the blended model again)");
}

std::vector<double> predict_blended(BlendedRun& run, const BlendInputs& in) {
  torch::NoGradGuard ng;
  const auto x = torch::from_blob(const_cast<float*>(in.x.data()), {in.T, in.dim});
  const auto p = torch::softmax(run.model->forward(x), 1).to(torch::kDouble).contiguous();
  return std::vector<double>(p.data_ptr<double>(), p.data_ptr<double>() + p.numel());
}

}  // namespace teleintent::runs
