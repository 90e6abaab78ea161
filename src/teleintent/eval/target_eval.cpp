#include "teleintent/eval/target_eval.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <sstream>

#include "teleintent/dist/beta_loss.h"
#include "teleintent/core/error.h"
#include "teleintent/core/json.h"
#include "teleintent/core/plot.h"
#include "teleintent/core/run_config.h"
#include "teleintent/core/run_dir.h"
#include "teleintent/data/h5_store.h"
#include "teleintent/dist/beta.h"
#include "teleintent/core/table.h"
#include "teleintent/runs/blended_run.h"

namespace fs = std::filesystem;

namespace teleintent::eval {

using namespace teleintent::tables;

namespace {

struct EpisodeEval {
  const runs::PreparedEpisode* e;
  std::vector<double> p[3];  // (T, K) per method: lstm, baseline, blended
  int64_t R = 0;             // reach end (exclusive)
  std::vector<double> tau;   // per step, t / t_grab
};

int64_t argmax_row(const std::vector<double>& p, int64_t t, int64_t K) {
  const double* r = p.data() + t * K;
  return std::max_element(r, r + K) - r;
}

}  // namespace

std::string resolve_run(const std::string& v, const std::string& runs_dir, const std::string& prefix,
                        const std::string& key) {
  return resolve_run_folder(v, runs_dir, prefix, "eval." + key);
}

std::vector<std::string> split_names(const data::Dataset& ds, const std::string& split, const std::string& file) {
  std::vector<std::string> names;
  if (split == "all") {
    for (const auto& e : ds.episodes) names.push_back(e.name);
    return names;
  }
  names = split == "test" ? ds.splits.test : ds.splits.val;
  if (names.empty()) throw DataError(file + ": has no '" + split + "' split (set eval.split: all to score every episode)");
  return names;
}

std::vector<std::string> style_names(const data::Dataset& ds, const std::vector<std::string>& names,
                                     const std::vector<std::string>& styles, const std::string& file) {
  if (styles.empty()) return names;
  std::map<std::string, const data::Episode*> by_name;
  for (const auto& e : ds.episodes) by_name[e.name] = &e;
  std::vector<std::string> out;
  for (const auto& n : names) {
    const auto it = by_name.find(n);
    if (it != by_name.end() && std::find(styles.begin(), styles.end(), it->second->operator_style) != styles.end())
      out.push_back(n);
  }
  if (out.empty())
    throw DataError(file + ": no scored episode has an operator_style in eval.styles (simulate with sim.operator.style, "
                           "or leave eval.styles empty)");
  return out;
}

namespace {

// The methods scored, in table order.
struct Method {
  const char* key;
  const char* name;
  double thesis_rate;  // thesis Table 4.3 (%)
};
const std::vector<Method> kMethods = {
    {"lstm", "LSTM model", 81.1}, {"baseline", "Baseline method", 72.7}, {"blended", "Blended model", 86.6}};

// The runs and data scored, and each episode's per-method probabilities.
struct TargetScoring {
  std::string lstm_dir, blend_dir, file;
  runs::BetaSeqRun lstm;
  runs::BlendedRun blend;
  data::Dataset ds;
  std::vector<runs::PreparedEpisode> prepared;
  std::vector<runs::BetaTrack> tracks;
  std::vector<EpisodeEval> ev;
  int K = 0;
  double lstm_loss = 0, blend_loss = 0;  // test-set means, same definitions as in training
};

// One step's LSTM loss, as the run's training loss defines it.
double lstm_step_loss(dist::BetaLoss kind, const runs::PreparedEpisode& e, double a, double b, int64_t t, double k_max) {
  if (kind == dist::BetaLoss::kParam) return std::pow((a - e.alpha[t]) / k_max, 2) + std::pow((b - e.beta[t]) / k_max, 2);
  if (kind == dist::BetaLoss::kNll) return -dist::beta_log_pdf(std::clamp<double>(e.m, 1e-6, 1 - 1e-6), a, b);
  return -std::log(std::max(1e-300, dist::betainc(a, b, e.cell_hi) - dist::betainc(a, b, e.cell_lo)));
}

// Loads both runs and the data, and predicts every scored episode.
void load_and_predict(const TargetEvalRunConfig& cfg, TargetScoring& s) {
  const auto& ec = cfg.eval;
  s.lstm_dir = resolve_run(ec.lstm_run, cfg.common.runs_dir, "beta_lstm", "lstm_run");
  s.blend_dir = resolve_run(ec.blended_run, cfg.common.runs_dir, "blended_mlp", "blended_run");
  s.lstm = runs::load_beta_seq_run(s.lstm_dir);
  s.blend = runs::load_blended_run(s.blend_dir);
  std::error_code fec;
  if (!fs::equivalent(s.blend.lstm_run, s.lstm_dir, fec))
    spdlog::warn("the blended run {} was trained on LSTM {}, not on the evaluated {}", s.blend_dir, s.blend.lstm_run,
                 s.lstm_dir);
  s.file = ec.file.empty() ? s.lstm.cfg.data.file : ec.file;
  spdlog::info("scoring {} on {} ({} split) with LSTM {} and blended {}", s.file, ec.split, ec.split, s.lstm_dir,
               s.blend_dir);
  s.ds = data::read_dataset(s.file, false);
  const auto names = style_names(s.ds, split_names(s.ds, ec.split, s.file), ec.styles, s.file);
  const auto& lc = s.lstm.cfg.data;
  s.prepared = runs::prepare_episodes(runs::pick(s.ds, names), lc.features, s.lstm.norm, lc.C, lc.k_max);
  s.tracks = runs::predict_beta(s.lstm, s.prepared);
  s.K = static_cast<int>(s.prepared[0].u.size());
  s.ev.resize(s.prepared.size());
  double lstm_loss = 0, blend_loss = 0;
  int64_t lstm_rows = 0, blend_rows = 0;
  const auto loss_kind = dist::parse_beta_loss(s.lstm.cfg.model.loss);
  for (size_t i = 0; i < s.prepared.size(); ++i) {
    const auto& e = s.prepared[i];
    auto& x = s.ev[i];
    x.e = &e;
    const auto in = runs::blend_inputs(e, s.tracks[i], s.blend.baseline_beta, s.blend.cfg.blend.max_obstacles, lc.k_max);
    if (in.dim != s.blend.dim)
      throw DataError(s.file + ": the blended model expects " + std::to_string(s.blend.dim) +
                      " inputs, this data gives " + std::to_string(in.dim));
    x.p[0] = in.lstm_p;
    x.p[1] = in.base_p;
    x.p[2] = runs::predict_blended(s.blend, in);
    x.R = std::max<int64_t>(1, e.reach_end);
    const auto& time = e.source->time;
    const double t_end = time[std::min<int64_t>(x.R, e.T - 1)] - time[0];
    for (int64_t t = 0; t < e.T; ++t) x.tau.push_back(t_end > 0 ? (time[t] - time[0]) / t_end : 0.0);
    const int64_t lstm_end = lc.phase == "reach" ? x.R : e.T;
    for (int64_t t = 0; t < lstm_end; ++t, ++lstm_rows)
      lstm_loss += lstm_step_loss(loss_kind, e, s.tracks[i].alpha[t], s.tracks[i].beta[t], t, lc.k_max);
    const int64_t blend_end = s.blend.cfg.blend.phase == "reach" ? x.R : e.T;
    for (int64_t t = 0; t < blend_end; ++t, ++blend_rows) blend_loss += -std::log(std::max(1e-300, x.p[2][t * s.K + e.target]));
  }
  s.lstm_loss = lstm_loss / std::max<int64_t>(1, lstm_rows);
  s.blend_loss = blend_loss / std::max<int64_t>(1, blend_rows);
}

// Reliability bins of the top probability (the ECE and the diagram).
struct ReliabilityMeter {
  std::vector<double> conf, acc, n;
  explicit ReliabilityMeter(int bins) : conf(bins), acc(bins), n(bins) {}
  void add(double c, bool ok) {
    const int b = std::min(int(n.size()) - 1, static_cast<int>(c * n.size()));
    conf[b] += c, acc[b] += ok, n[b] += 1;
  }
  double ece(double total) const {
    double e = 0;
    for (size_t c = 0; c < n.size(); ++c)
      if (n[c] > 0) e += n[c] / total * std::abs(acc[c] / n[c] - conf[c] / n[c]);
    return e;
  }
};

// Method m's scores over the reach phase: correct rate (bootstrap CI), NLL,
// Brier, ECE, earliness and the per-tau-bin curves; `steps` = steps scored.
MethodScore score_method(const std::vector<EpisodeEval>& ev, int m, int K, const TargetEvalRunConfig& cfg,
                         ReliabilityMeter& rel, int64_t& steps) {
  const int nb = cfg.eval.bins;
  MethodScore s;
  s.method = kMethods[m].name;
  std::vector<double> rates, early;
  std::vector<double> bin_sum(nb, 0), bin_p(nb, 0), bin_eps(nb, 0);
  double nll = 0, brier = 0, n = 0, final_ok = 0;
  for (const auto& x : ev) {
    const auto& e = *x.e;
    int64_t correct = 0, last_wrong = -1;
    std::vector<double> bc(nb, 0), bp(nb, 0), bn(nb, 0);
    for (int64_t t = 0; t < x.R; ++t) {
      const int64_t pred = argmax_row(x.p[m], t, K);
      const bool ok = pred == e.target;
      correct += ok;
      if (!ok) last_wrong = t;
      const int b = std::min(nb - 1, static_cast<int>(std::floor(x.tau[t] * nb)));
      const double pt = x.p[m][t * K + e.target];
      bc[b] += ok, bp[b] += pt, bn[b] += 1;
      nll += -std::log(std::max(pt, 1e-12));
      for (int k = 0; k < K; ++k) brier += std::pow(x.p[m][t * K + k] - (k == e.target), 2);
      rel.add(x.p[m][t * K + pred], ok);
      n += 1;
    }
    rates.push_back(double(correct) / x.R);
    early.push_back(last_wrong < 0 ? 0.0 : last_wrong + 1 >= x.R ? 1.0 : x.tau[last_wrong + 1]);
    final_ok += last_wrong != x.R - 1;
    for (int b = 0; b < nb; ++b)
      if (bn[b] > 0) bin_sum[b] += bc[b] / bn[b], bin_p[b] += bp[b] / bn[b], bin_eps[b] += 1;
  }
  s.correct = stats::bootstrap_mean(rates, static_cast<uint64_t>(cfg.common.seed), cfg.eval.bootstrap);
  s.episode_rates = rates;
  s.nll = nll / n;
  s.brier = brier / n;
  s.ece = rel.ece(n);
  s.earliness_mean = stats::mean(early);
  s.earliness_median = stats::median(early);
  s.final_correct = final_ok / ev.size();
  for (int b = 0; b < nb; ++b) {
    s.curve.push_back(bin_eps[b] > 0 ? bin_sum[b] / bin_eps[b] : NAN);
    s.curve_p.push_back(bin_eps[b] > 0 ? bin_p[b] / bin_eps[b] : NAN);
  }
  steps = static_cast<int64_t>(n);
  return s;
}

// Blended - baseline, LSTM - baseline and blended - LSTM over the same episodes.
std::vector<PairedDifference> paired_differences(const std::vector<MethodScore>& m, const TargetEvalRunConfig& cfg) {
  std::vector<PairedDifference> out;
  for (const auto& [a, b] : {std::pair<int, int>{2, 1}, {0, 1}, {2, 0}}) {
    std::vector<double> d(m[a].episode_rates.size());
    for (size_t i = 0; i < d.size(); ++i) d[i] = m[a].episode_rates[i] - m[b].episode_rates[i];
    out.push_back({m[a].method, m[b].method, stats::bootstrap_mean(d, static_cast<uint64_t>(cfg.common.seed), cfg.eval.bootstrap)});
  }
  return out;
}

// Per operator style (episodes that record one): each method's mean
// correct rate and the paired blended - baseline difference with its bootstrap
// interval. Empty unless the episodes record two styles or more.
std::vector<StyleScore> style_scores(const TargetScoring& s, const std::vector<MethodScore>& m, const TargetEvalRunConfig& cfg) {
  std::map<std::string, std::vector<size_t>> by_style;
  for (size_t i = 0; i < s.ev.size(); ++i)
    if (!s.ev[i].e->source->operator_style.empty()) by_style[s.ev[i].e->source->operator_style].push_back(i);
  std::vector<StyleScore> out;
  if (by_style.size() < 2) return out;
  for (const auto& [style, idx] : by_style) {
    StyleScore sc;
    sc.style = style;
    sc.episodes = static_cast<int64_t>(idx.size());
    std::vector<double> d;
    for (size_t i : idx) {
      for (int k = 0; k < 3; ++k) sc.rate[k] += m[k].episode_rates[i] / idx.size();
      d.push_back(m[2].episode_rates[i] - m[1].episode_rates[i]);
    }
    sc.blended_minus_baseline = stats::bootstrap_mean(d, static_cast<uint64_t>(cfg.common.seed), cfg.eval.bootstrap);
    out.push_back(sc);
  }
  return out;
}

Table style_table(const TargetEvalResult& res, const TargetEvalConfig& ec) {
  Table t{"Correct rate per operator style (beyond the thesis)",
          {"Style", "Episodes", res.methods[0].method + " (%)", "Baseline method (%)", "Blended model (%)",
           "Blended - baseline (points)",
           "95% CI low", "95% CI high"},
          {},
          "Reach-phase correct rate as in Table 4.3, over the episodes (split '" + ec.split +
              "') of each simulated operator style (episode attribute operator_style, docs/simulator.md); "
              "paired bootstrap over the style's episodes."};
  for (const auto& sc : res.styles)
    t.rows.push_back({sc.style, std::to_string(sc.episodes), pct(sc.rate[0]), pct(sc.rate[1]), pct(sc.rate[2]),
                      pct(sc.blended_minus_baseline.estimate), pct(sc.blended_minus_baseline.lo),
                      pct(sc.blended_minus_baseline.hi)});
  return t;
}

// Tables 4.2 and 4.3, calibration, earliness and the Fig. 4.1 data, written
// as Markdown, CSV and JSON; returned in report order.
std::vector<Table> target_tables(const TargetScoring& s, const TargetEvalResult& res, const TargetEvalConfig& ec) {
  const auto& lstm = s.lstm;
  const auto& blend = s.blend;
  Table t42{"Table 4.2 - training results (target object prediction)",
            {"Model", "Epochs", "Best epoch", "Batch size", "Train set loss", "Test set loss", "Thesis epochs",
             "Thesis train loss", "Thesis test loss"},
            {},
            "Train set loss: mean training loss (dropout on) of the best epoch; test set loss: the same loss on the " +
                std::to_string(res.episodes) + " " + ec.split + " episodes with dropout off. LSTM loss: '" +
                lstm.cfg.model.loss + "'; blended: cross-entropy. Loss scales differ from the thesis's Keras losses."};
  t42.rows.push_back({res.methods[0].method, std::to_string(lstm.info.epochs_run), std::to_string(lstm.info.state.best_epoch),
                      std::to_string(lstm.cfg.train.batch_size), fmt(lstm.info.state.best_train_loss, 4),
                      fmt(s.lstm_loss, 4), "279", "0.0997", "0.0805"});
  t42.rows.push_back({"Blended model", std::to_string(blend.info.epochs_run), std::to_string(blend.info.state.best_epoch),
                      std::to_string(blend.cfg.train.batch_size), fmt(blend.info.state.best_train_loss, 4),
                      fmt(s.blend_loss, 4), "278", "0.0163", "0.0141"});
  Table t43{"Table 4.3 - average correct rate over the reach phase",
            {"Method", "Correct rate (%)", "95% CI low", "95% CI high", "Thesis (%)"},
            {},
            "Mean over " + std::to_string(res.episodes) + " " + ec.split +
                " episodes of each episode's per-step correct fraction from start until grab >= 0.5 (argmax of the "
                "object probabilities); percentile bootstrap over episodes (" + std::to_string(ec.bootstrap) +
                " resamples). Baseline beta = " + fmt(blend.baseline_beta, 3) + " /m, fitted on the LSTM's training episodes."};
  Table cal{"Calibration over the reach phase (beyond the thesis)",
            {"Method", "NLL", "Brier", "ECE"},
            {},
            "Per step: NLL = -log p(true object), Brier = sum_k (p_k - y_k)^2, ECE over " +
                std::to_string(ec.calibration_bins) + " confidence bins of the top probability."};
  Table ear{"Earliness (beyond the thesis)",
            {"Method", "Mean earliness (tau)", "Median earliness (tau)", "Correct at grab (%)"},
            {},
            "Earliness: the normalised time tau = t / t_grab after which the prediction stays correct until the grab "
            "(1 = not correct at the end, 0 = correct throughout)."};
  for (size_t m = 0; m < kMethods.size(); ++m) {
    const auto& r = res.methods[m];
    t43.rows.push_back({r.method, pct(r.correct.estimate), pct(r.correct.lo), pct(r.correct.hi),
                        fmt(kMethods[m].thesis_rate)});
    cal.rows.push_back({r.method, fmt(r.nll, 4), fmt(r.brier, 4), fmt(r.ece, 4)});
    ear.rows.push_back({r.method, fmt(r.earliness_mean, 3), fmt(r.earliness_median, 3), pct(r.final_correct)});
  }
  Table paired{"Paired differences of the correct rate (beyond the thesis)",
               {"Comparison", "Difference (points)", "95% CI low", "95% CI high"},
               {},
               "Mean over the same " + std::to_string(res.episodes) + " " + ec.split +
                   " episodes of the per-episode difference of the reach-phase correct rate; percentile bootstrap "
                   "over episodes (" + std::to_string(ec.bootstrap) + " resamples). A lower bound above 0 means the "
                   "first method is better on these episodes."};
  for (const auto& d : res.paired)
    paired.rows.push_back({d.a + " - " + d.b, pct(d.diff.estimate), pct(d.diff.lo), pct(d.diff.hi)});
  Table curve{"Figure 4.1 data - correct rate and P(intended object) per normalised-time bin", {"tau"}, {}, ""};
  for (const auto& m : kMethods) curve.header.push_back(std::string(m.key) + "_correct");
  for (const auto& m : kMethods) curve.header.push_back(std::string(m.key) + "_p");
  for (int b = 0; b < ec.bins; ++b) {
    std::vector<std::string> row{fmt((b + 0.5) / ec.bins, 3)};
    for (const auto& r : res.methods) row.push_back(fmt(r.curve[b], 4));
    for (const auto& r : res.methods) row.push_back(fmt(r.curve_p[b], 4));
    curve.rows.push_back(row);
  }
  return {t42, t43, cal, ear, paired, curve};
}

const char* kPlotHead = "set terminal pngcairo size 900,600 font ',11' noenhanced\nset grid\nset key bottom right\n";

// Fig. 4.1a/b: correct rate and P(intended object) per tau bin.
void plot_curves(const std::string& out, const TargetEvalResult& res, int nb) {
  std::ostringstream dat;
  for (int b = 0; b < nb; ++b) {
    dat << (b + 0.5) / nb;
    for (const auto& r : res.methods) dat << ' ' << r.curve[b];
    for (const auto& r : res.methods) dat << ' ' << r.curve_p[b];
    dat << '\n';
  }
  write_file_atomic(out + "/fig_4_1.dat", dat.str());
  const std::string head = kPlotHead;
  plot::render(out, "fig_4_1a_correct_rate",
               head + "set output 'fig_4_1a_correct_rate.png'\nset title 'Average correct rate of the predicted target'\n"
                      "set xlabel 'normalised time t / t_grab'\nset ylabel 'correct rate'\nset yrange [0:1.05]\n"
                      "plot 'fig_4_1.dat' u 1:2 w lp lw 2 title 'LSTM', '' u 1:3 w lp lw 2 title 'baseline', "
                      "'' u 1:4 w lp lw 2 title 'blended'\n");
  plot::render(out, "fig_4_1b_target_probability",
               head + "set output 'fig_4_1b_target_probability.png'\nset title 'Probability of the intended object'\n"
                      "set xlabel 'normalised time t / t_grab'\nset ylabel 'P(intended object)'\nset yrange [0:1.05]\n"
                      "plot 'fig_4_1.dat' u 1:5 w lp lw 2 title 'LSTM', '' u 1:6 w lp lw 2 title 'baseline', "
                      "'' u 1:7 w lp lw 2 title 'blended'\n");
}

void plot_reliability(const std::string& out, const std::vector<ReliabilityMeter>& rel) {
  std::ostringstream dat;
  const size_t cb = rel[0].n.size();
  for (size_t c = 0; c < cb; ++c) {
    dat << (c + 0.5) / cb;
    for (const auto& r : rel)
      dat << ' ' << (r.n[c] > 0 ? r.conf[c] / r.n[c] : NAN) << ' ' << (r.n[c] > 0 ? r.acc[c] / r.n[c] : NAN);
    dat << '\n';
  }
  write_file_atomic(out + "/reliability.dat", dat.str());
  plot::render(out, "reliability",
               std::string(kPlotHead) +
                   "set output 'reliability.png'\nset title 'Reliability diagram (reach phase)'\nset size square\n"
                   "set xlabel 'confidence (top probability)'\nset ylabel 'accuracy'\nset xrange [0:1]\nset yrange [0:1]\n"
                   "plot x w l dt 2 lc rgb 'gray' title 'perfect', 'reliability.dat' u 2:3 w lp lw 2 title 'LSTM', "
                   "'' u 4:5 w lp lw 2 title 'baseline', '' u 6:7 w lp lw 2 title 'blended'\n");
}

// The Fig. 4.2 example: the named episode, else the one where LSTM and baseline disagree most.
size_t example_index(const std::vector<EpisodeEval>& ev, const std::string& name, int K) {
  size_t ex = 0;
  int64_t most = -1;
  for (size_t i = 0; i < ev.size(); ++i) {
    if (!name.empty()) {
      if (ev[i].e->name == name) ex = i;
      continue;
    }
    int64_t d = 0;
    for (int64_t t = 0; t < ev[i].R; ++t) d += argmax_row(ev[i].p[0], t, K) != argmax_row(ev[i].p[1], t, K);
    if (d > most) most = d, ex = i;
  }
  return ex;
}

// Fig. 4.2: the example's trajectory coloured by the blended prediction, and each method's prediction over tau.
void plot_example(const std::string& out, const EpisodeEval& x, int K) {
  const auto& src = *x.e->source;
  std::ostringstream traj, pred, objs, obst;
  for (int64_t t = 0; t < x.R; ++t) {
    traj << src.effector_position[t][0] << ' ' << src.effector_position[t][1] << ' ' << argmax_row(x.p[2], t, K) << '\n';
    pred << x.tau[t];
    for (int m = 0; m < 3; ++m) pred << ' ' << argmax_row(x.p[m], t, K) + (m - 1) * 0.06;
    pred << ' ' << x.e->target << '\n';
  }
  for (int k = 0; k < K; ++k)
    objs << src.scene.objects[k].x << ' ' << src.scene.objects[k].y << ' ' << src.scene.objects[k].radius << ' ' << k << '\n';
  for (const auto& o : src.scene.obstacles) obst << o.x << ' ' << o.y << ' ' << o.radius << '\n';
  if (src.scene.obstacles.empty()) obst << "NaN NaN NaN\n";
  write_file_atomic(out + "/fig_4_2_traj.dat", traj.str());
  write_file_atomic(out + "/fig_4_2_pred.dat", pred.str());
  write_file_atomic(out + "/fig_4_2_objects.dat", objs.str());
  write_file_atomic(out + "/fig_4_2_obstacles.dat", obst.str());
  plot::render(out, "fig_4_2_episode",
               "set terminal pngcairo size 1400,600 font ',11' noenhanced\nset output 'fig_4_2_episode.png'\n"
               "set multiplot layout 1,2 title 'Prediction over time, episode " + plot::text(x.e->name) + " (" + plot::text(x.e->group) +
                   ", target " + std::to_string(x.e->target) + ")'\n"
                   "set size ratio -1\nset grid\nset xlabel 'x (m)'\nset ylabel 'y (m)'\nset cbrange [-0.5:" +
                   std::to_string(K - 0.5) + "]\nset cblabel 'blended prediction'\nset palette maxcolors " +
                   std::to_string(K) + "\n"
                   "plot 'fig_4_2_obstacles.dat' u 1:2:3 w circles fs solid 0.5 lc rgb '#3060d0' title 'obstacles', "
                   "'fig_4_2_objects.dat' u 1:2:3:4 w circles fs solid 0.4 lc palette title 'objects', "
                   "'fig_4_2_traj.dat' u 1:2:3 w p pt 7 ps 0.6 lc palette title 'gripper (coloured by prediction)'\n"
                   "set size noratio\nunset colorbox\nset xlabel 'normalised time t / t_grab'\nset ylabel 'predicted object'\n"
                   "set ytics 1\nset yrange [-0.5:" + std::to_string(K - 0.5) + "]\nset key bottom right\n"
                   "plot 'fig_4_2_pred.dat' u 1:5 w l lw 6 lc rgb '#c0c0c0' title 'true target', "
                   "'' u 1:2 w p pt 7 ps 0.5 title 'LSTM', '' u 1:3 w p pt 7 ps 0.5 title 'baseline', "
                   "'' u 1:4 w p pt 7 ps 0.5 title 'blended'\nunset multiplot\n");
}

// Fig. 3.3: the example's Beta density over the line early and late in the reach.
void plot_beta_density(const std::string& out, const EpisodeEval& x, const runs::BetaTrack& tr, int K) {
  const int64_t t_early = std::min<int64_t>(x.R - 1, std::max<int64_t>(0, x.R / 10));
  const int64_t t_late = std::max<int64_t>(0, x.R - 1 - x.R / 20);
  std::ostringstream dens, arrows;
  for (int i = 0; i <= 400; ++i) {
    const double u = (i + 0.5) / 401.0;
    dens << u << ' ' << std::exp(dist::beta_log_pdf(u, tr.alpha[t_early], tr.beta[t_early])) << ' '
         << std::exp(dist::beta_log_pdf(u, tr.alpha[t_late], tr.beta[t_late])) << '\n';
  }
  write_file_atomic(out + "/fig_3_3_density.dat", dens.str());
  for (int k = 0; k < K; ++k)
    arrows << "set arrow from " << x.e->u[k] << ", graph 0 to " << x.e->u[k] << ", graph 1 nohead lw "
           << (k == x.e->target ? 3 : 1) << " lc rgb '" << (k == x.e->target ? "#e0a000" : "#d03030") << "'\n";
  plot::render(out, "fig_3_3_beta_density",
               "set terminal pngcairo size 1200,500 font ',11' noenhanced\nset output 'fig_3_3_beta_density.png'\n"
               "set multiplot layout 1,2 title 'Beta density over the object line, episode " + plot::text(x.e->name) +
                   " (objects: vertical lines, target thick)'\nset grid\nset xlabel 'line coordinate u'\n"
                   "set ylabel 'density'\nset xrange [0:1]\n" + arrows.str() +
                   "set title sprintf('early: tau = %.2f, alpha %.1f, beta %.1f', " + fmt(x.tau[t_early], 3) + ", " +
                   fmt(tr.alpha[t_early], 2) + ", " + fmt(tr.beta[t_early], 2) + ")\n"
                   "plot 'fig_3_3_density.dat' u 1:2 w l lw 2 notitle\n"
                   "set title sprintf('late: tau = %.2f, alpha %.1f, beta %.1f', " + fmt(x.tau[t_late], 3) + ", " +
                   fmt(tr.alpha[t_late], 2) + ", " + fmt(tr.beta[t_late], 2) + ")\n"
                   "plot 'fig_3_3_density.dat' u 1:3 w l lw 2 notitle\nunset multiplot\n");
}

// results.json: the scores of every method, the paired differences and the per-style rows.
json::Json results_json(const TargetScoring& s, const TargetEvalResult& res) {
  using json::Json;
  Json methods = Json::object(), paired = Json::object();
  for (size_t m = 0; m < kMethods.size(); ++m) {
    const auto& r = res.methods[m];
    methods[kMethods[m].key] = {{"correct_rate", json::number(r.correct.estimate)}, {"ci_low", json::number(r.correct.lo)},
                                {"ci_high", json::number(r.correct.hi)},        {"nll", json::number(r.nll)},
                                {"brier", json::number(r.brier)},               {"ece", json::number(r.ece)},
                                {"earliness_mean", json::number(r.earliness_mean)}};
  }
  static const char* keys[] = {"blended_minus_baseline", "lstm_minus_baseline", "blended_minus_lstm"};
  for (size_t i = 0; i < res.paired.size(); ++i) {
    const auto& d = res.paired[i].diff;
    paired[keys[i]] = {{"estimate", json::number(d.estimate)}, {"ci_low", json::number(d.lo)}, {"ci_high", json::number(d.hi)}};
  }
  Json js = {{"episodes", res.episodes},
             {"steps", res.steps},
             {"baseline_beta", json::number(res.baseline_beta)},
             {"sequence_kind", s.lstm.kind->name},
             {"methods", methods},
             {"paired", paired}};
  if (!res.styles.empty()) {
    Json per = Json::object();
    for (const auto& sc : res.styles)
      per[sc.style] = {{"episodes", sc.episodes},
                       {"lstm", json::number(sc.rate[0])},
                       {"baseline", json::number(sc.rate[1])},
                       {"blended", json::number(sc.rate[2])},
                       {"blended_minus_baseline", json::number(sc.blended_minus_baseline.estimate)},
                       {"ci_low", json::number(sc.blended_minus_baseline.lo)},
                       {"ci_high", json::number(sc.blended_minus_baseline.hi)}};
    js["per_style"] = per;
  }
  return js;
}

// REPORT.md (the tables and figures) and results.json.
void write_target_report(const std::string& out, const TargetScoring& s, const TargetEvalConfig& ec,
                         const std::vector<Table>& tables, TargetEvalResult& res) {
  std::string md = "# Target-object prediction: evaluation\n\nData: `" + s.file + "` (" + ec.split + " split, " +
                   std::to_string(res.episodes) + " episodes, " + std::to_string(res.steps) +
                   " reach-phase steps).\nLSTM run: `" + s.lstm_dir + "`; blended run: `" + s.blend_dir +
                   "`; commit " + git_commit() + ".\n\n";
  for (size_t i = 0; i + 1 < tables.size(); ++i) md += tables[i].markdown() + "\n";  // all but the curve data
  if (ec.plots)
    md += "### Figures\n\n![Fig. 4.1a](fig_4_1a_correct_rate.png)\n![Fig. 4.1b](fig_4_1b_target_probability.png)\n"
          "![Fig. 4.2](fig_4_2_episode.png)\n![Fig. 3.3](fig_3_3_beta_density.png)\n![Reliability](reliability.png)\n";
  write_file_atomic(out + "/REPORT.md", md);
  res.files.push_back(out + "/REPORT.md");
  const json::Json js = results_json(s, res);
  write_file_atomic(out + "/results.json", json::text(js));
  res.files.push_back(out + "/results.json");
}

}  // namespace

// Load and predict, score each method, write the tables, the figures and the report.
TargetEvalResult evaluate_target(const TargetEvalRunConfig& cfg, const std::string& out) {
  const auto& ec = cfg.eval;
  TargetScoring s;
  load_and_predict(cfg, s);
  TargetEvalResult res;
  res.episodes = static_cast<int64_t>(s.ev.size());
  res.baseline_beta = s.blend.baseline_beta;
  std::vector<ReliabilityMeter> rel(kMethods.size(), ReliabilityMeter(ec.calibration_bins));
  for (size_t m = 0; m < kMethods.size(); ++m)
    res.methods.push_back(score_method(s.ev, static_cast<int>(m), s.K, cfg, rel[m], res.steps));
  res.methods[0].method = s.lstm.kind->label;  // the sequence model's kind (runs/model_kinds.h)
  res.paired = paired_differences(res.methods, cfg);
  res.styles = style_scores(s, res.methods, cfg);
  auto tables = target_tables(s, res, ec);
  std::vector<std::string> names{"table_4_2_training", "table_4_3_correct_rate", "table_calibration",
                                 "table_earliness", "table_paired_differences", "fig_4_1_curves"};
  if (!res.styles.empty()) {  // before the curve data, which the report leaves out
    tables.insert(tables.end() - 1, style_table(res, ec));
    names.insert(names.end() - 1, "table_per_style");
  }
  res.files = write_tables(out, tables, names);
  if (ec.plots) {
    plot_curves(out, res, ec.bins);
    plot_reliability(out, rel);
    const size_t ex = example_index(s.ev, ec.example_episode, s.K);
    plot_example(out, s.ev[ex], s.K);
    plot_beta_density(out, s.ev[ex], s.tracks[ex], s.K);
    for (const char* p : {"fig_4_1a_correct_rate.png", "fig_4_1b_target_probability.png", "reliability.png",
                          "fig_4_2_episode.png", "fig_3_3_beta_density.png"})
      res.files.push_back(out + "/" + p);
  }
  write_target_report(out, s, ec, tables, res);
  return res;
}

}  // namespace teleintent::eval
