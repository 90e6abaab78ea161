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
#include "teleintent/eval/figures.h"
#include "teleintent/eval/meters.h"
#include "teleintent/runs/blended_run.h"

namespace fs = std::filesystem;

namespace teleintent::eval {

using namespace teleintent::tables;

namespace {

struct EpisodeEval {
  const runs::PreparedEpisode* e;
  std::vector<std::vector<double>> p;  // per method (kMethods order): (T, K) object probabilities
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

struct TargetScoring;

// A method scored: its keys and labels, and its per-step object
// probabilities (T, K) on one episode from the blended model's inputs.
struct Method {
  const char* key;    // results.json, curve columns, per-style keys
  const char* name;   // table rows
  const char* title;  // figure legends
  double thesis_rate;  // thesis Table 4.3 (%)
  std::vector<double> (*predict)(TargetScoring& s, const runs::BlendInputs& in);
};
std::vector<double> lstm_p(TargetScoring&, const runs::BlendInputs& in) { return in.lstm_p; }
std::vector<double> baseline_p(TargetScoring&, const runs::BlendInputs& in) { return in.base_p; }
std::vector<double> blended_p(TargetScoring& s, const runs::BlendInputs& in);

// The methods scored, in table order; a method is one more line here.
const std::vector<Method> kMethods = {{"lstm", "LSTM model", "LSTM", 81.1, lstm_p},
                                      {"baseline", "Baseline method", "baseline", 72.7, baseline_p},
                                      {"blended", "Blended model", "blended", 86.6, blended_p}};
// The paired comparisons a - b of the report, by method key.
const std::vector<std::pair<std::string, std::string>> kPaired = {
    {"blended", "baseline"}, {"lstm", "baseline"}, {"blended", "lstm"}};

size_t method_index(const std::string& key) {
  for (size_t m = 0; m < kMethods.size(); ++m)
    if (key == kMethods[m].key) return m;
  throw Error("target evaluation: no method '" + key + "'");
}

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

std::vector<double> blended_p(TargetScoring& s, const runs::BlendInputs& in) { return runs::predict_blended(s.blend, in); }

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
  else
    runs::check_blend_lstm(s.blend, s.lstm);  // the same folder, but since replaced or retrained?
  s.file = ec.file.empty() ? s.lstm.cfg.data.file : ec.file;
  spdlog::info("scoring {} on {} ({} split) with LSTM {} and blended {}", s.file, ec.split, ec.split, s.lstm_dir,
               s.blend_dir);
  s.ds = data::read_dataset(s.file, false);
  if (s.ds.info.scenario != data::Scenario::kPickPlace)
    throw DataError(s.file + ": scenario is '" + data::scenario_name(s.ds.info.scenario) +
                    "', the target evaluation needs pick_place");
  runs::warn_other_rate(s.lstm_dir, s.lstm.rate_hz, s.file, s.ds.info.rate_hz);
  const auto names = style_names(s.ds, split_names(s.ds, ec.split, s.file), ec.styles, s.file);
  const auto& lc = s.lstm.cfg.data;
  s.prepared = with_file(s.file, [&] {
    return runs::prepare_episodes(runs::pick(s.ds, names), lc.features, s.lstm.norm, lc.C, lc.k_max);
  });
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
    for (const auto& m : kMethods) x.p.push_back(m.predict(s, in));
    x.R = std::max<int64_t>(1, e.reach_end);
    const auto& time = e.source->time;
    x.tau = normalised_time(time, e.T, std::min<int64_t>(x.R, e.T - 1));
    const int64_t lstm_end = lc.phase == "reach" ? x.R : e.T;
    for (int64_t t = 0; t < lstm_end; ++t, ++lstm_rows)
      lstm_loss += lstm_step_loss(loss_kind, e, s.tracks[i].alpha[t], s.tracks[i].beta[t], t, lc.k_max);
    const int64_t blend_end = s.blend.cfg.blend.phase == "reach" ? x.R : e.T;
    const auto& bp = x.p[method_index("blended")];
    for (int64_t t = 0; t < blend_end; ++t, ++blend_rows) blend_loss += -std::log(std::max(1e-300, bp[t * s.K + e.target]));
  }
  s.lstm_loss = lstm_loss / std::max<int64_t>(1, lstm_rows);
  s.blend_loss = blend_loss / std::max<int64_t>(1, blend_rows);
}

// One method's meters over the reach phase (eval/meters.h).
struct MethodMeters {
  EpisodeRateMeter correct;
  NllMeter nll;
  BrierMeter brier;
  ReliabilityMeter reliability;
  EarlinessMeter earliness;
  BinCurveMeter curve, curve_p;  // per tau bin: correct, P(intended)
  MethodMeters(int bins, int calibration_bins) : reliability(calibration_bins), curve(bins), curve_p(bins) {}
  void add(const double* p, int K, int64_t target, double tau, int bins) {
    const int64_t pred = std::max_element(p, p + K) - p;
    const bool ok = pred == target;
    const int b = tau_bin(tau, bins);
    correct.add(ok);
    curve.add(b, ok);
    curve_p.add(b, p[target]);
    nll.add(p, target);
    brier.add(p, K, target);
    reliability.add(p[pred], ok);
    earliness.add(ok, tau);
  }
  void end_episode() {
    correct.end_episode();
    curve.end_episode();
    curve_p.end_episode();
    earliness.end_episode();
  }
};

// Method m's scores over the reach phase: correct rate (bootstrap CI), NLL,
// Brier, ECE, earliness and the per-tau-bin curves.
MethodScore score_method(const std::vector<EpisodeEval>& ev, size_t m, int K, const TargetEvalRunConfig& cfg,
                         MethodMeters& mm) {
  const int nb = cfg.eval.bins;
  for (const auto& x : ev) {
    for (int64_t t = 0; t < x.R; ++t) mm.add(x.p[m].data() + t * K, K, x.e->target, x.tau[t], nb);
    mm.end_episode();
  }
  MethodScore s;
  s.key = kMethods[m].key;
  s.method = kMethods[m].name;
  s.thesis_rate = kMethods[m].thesis_rate;
  s.correct = mm.correct.interval(static_cast<uint64_t>(cfg.common.seed), cfg.eval.bootstrap);
  s.episode_rates = mm.correct.rates();
  s.nll = mm.nll.value();
  s.brier = mm.brier.value();
  s.ece = mm.reliability.ece();
  s.earliness_mean = mm.earliness.mean();
  s.earliness_median = mm.earliness.median();
  s.final_correct = mm.earliness.final_correct();
  s.curve = mm.curve.curve();
  s.curve_p = mm.curve_p.curve();
  return s;
}

// The paired differences of kPaired over the same episodes.
std::vector<PairedDifference> paired_differences(const std::vector<MethodScore>& m, const TargetEvalRunConfig& cfg) {
  std::vector<PairedDifference> out;
  for (const auto& [a, b] : kPaired) {
    const auto& ra = m[method_index(a)];
    const auto& rb = m[method_index(b)];
    out.push_back({ra.method, rb.method, a + "_minus_" + b,
                   paired_difference(ra.episode_rates, rb.episode_rates, static_cast<uint64_t>(cfg.common.seed),
                                     cfg.eval.bootstrap)});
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
  const auto& blended = m[method_index("blended")].episode_rates;
  const auto& baseline = m[method_index("baseline")].episode_rates;
  for (const auto& [style, idx] : by_style) {
    StyleScore sc;
    sc.style = style;
    sc.episodes = static_cast<int64_t>(idx.size());
    sc.rate.assign(m.size(), 0.0);
    std::vector<double> a, b;
    for (size_t i : idx) {
      for (size_t k = 0; k < m.size(); ++k) sc.rate[k] += m[k].episode_rates[i] / idx.size();
      a.push_back(blended[i]), b.push_back(baseline[i]);
    }
    sc.blended_minus_baseline = paired_difference(a, b, static_cast<uint64_t>(cfg.common.seed), cfg.eval.bootstrap);
    out.push_back(sc);
  }
  return out;
}

Table style_table(const TargetEvalResult& res, const TargetEvalConfig& ec) {
  Table t{"Correct rate per operator style (beyond the thesis)", {"Style", "Episodes"}, {},
          "Reach-phase correct rate as in Table 4.3, over the episodes (split '" + ec.split +
              "') of each simulated operator style (episode attribute operator_style, docs/simulator.md); "
              "paired bootstrap over the style's episodes."};
  for (const auto& m : res.methods) t.header.push_back(m.method + " (%)");
  for (const char* h : {"Blended - baseline (points)", "95% CI low", "95% CI high"}) t.header.push_back(h);
  for (const auto& sc : res.styles) {
    std::vector<std::string> row{sc.style, std::to_string(sc.episodes)};
    for (double r : sc.rate) row.push_back(pct(r));
    for (double v : {sc.blended_minus_baseline.estimate, sc.blended_minus_baseline.lo, sc.blended_minus_baseline.hi})
      row.push_back(pct(v));
    t.rows.push_back(row);
  }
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
            "Per step: NLL = -log max(p(true object), 1e-12) (so at most 27.6 per step), Brier = sum_k (p_k - y_k)^2, ECE over " +
                std::to_string(ec.calibration_bins) + " confidence bins of the top probability."};
  Table ear{"Earliness (beyond the thesis)",
            {"Method", "Mean earliness (tau)", "Median earliness (tau)", "Correct at grab (%)"},
            {},
            "Earliness: the normalised time tau = t / t_grab after which the prediction stays correct until the grab "
            "(1 = not correct at the end, 0 = correct throughout)."};
  for (const auto& r : res.methods) {
    t43.rows.push_back({r.method, pct(r.correct.estimate), pct(r.correct.lo), pct(r.correct.hi), fmt(r.thesis_rate)});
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
  for (const auto& m : res.methods) curve.header.push_back(m.key + "_correct");
  for (const auto& m : res.methods) curve.header.push_back(m.key + "_p");
  for (int b = 0; b < ec.bins; ++b) {
    std::vector<std::string> row{fmt((b + 0.5) / ec.bins, 3)};
    for (const auto& r : res.methods) row.push_back(fmt(r.curve[b], 4));
    for (const auto& r : res.methods) row.push_back(fmt(r.curve_p[b], 4));
    curve.rows.push_back(row);
  }
  return {t42, t43, cal, ear, paired, curve};
}

// Fig. 4.1a/b: correct rate and P(intended object) per tau bin, one line per method.
std::vector<std::string> plot_curves(const std::string& out, const TargetEvalResult& res, int nb) {
  std::vector<std::vector<double>> cols;
  std::vector<std::string> titles;
  for (const auto& r : res.methods) cols.push_back(r.curve);
  for (const auto& r : res.methods) cols.push_back(r.curve_p);
  for (size_t m = 0; m < res.methods.size(); ++m) titles.push_back(kMethods[m].title);
  write_columns(out, "fig_4_1.dat", bin_centres(nb), cols);
  LineFigure a{"fig_4_1a_correct_rate", "fig_4_1.dat", "Average correct rate of the predicted target",
               "normalised time t / t_grab", "correct rate"};
  LineFigure b{"fig_4_1b_target_probability", "fig_4_1.dat", "Probability of the intended object",
               "normalised time t / t_grab", "P(intended object)"};
  add_method_series(a, 2, titles);
  add_method_series(b, 2 + static_cast<int>(titles.size()), titles);
  return {render_lines(out, a), render_lines(out, b)};
}

// The reliability diagram: accuracy against confidence per method.
std::string plot_reliability(const std::string& out, const std::vector<MethodMeters>& mm) {
  const size_t cb = mm[0].reliability.bins();
  std::vector<double> mid;
  std::vector<std::vector<double>> cols(2 * mm.size());
  for (size_t c = 0; c < cb; ++c) {
    mid.push_back((c + 0.5) / cb);
    for (size_t m = 0; m < mm.size(); ++m) {
      cols[2 * m].push_back(mm[m].reliability.confidence(c));
      cols[2 * m + 1].push_back(mm[m].reliability.accuracy(c));
    }
  }
  write_columns(out, "reliability.dat", mid, cols);
  LineFigure f{"reliability", "reliability.dat", "Reliability diagram (reach phase)", "confidence (top probability)",
               "accuracy", "[0:1]", "[0:1]"};
  f.extra_setup = "set size square\n";
  f.extra_before = "x w l dt 2 lc rgb 'gray' title 'perfect'";
  for (size_t m = 0; m < mm.size(); ++m)
    f.series.push_back({static_cast<int>(3 + 2 * m), kMethods[m].title, static_cast<int>(2 + 2 * m)});
  return render_lines(out, f);
}

// The Fig. 4.2 example: the named episode, else the one where LSTM and baseline disagree most.
size_t example_index(const std::vector<EpisodeEval>& ev, const std::string& name, int K) {
  const size_t lstm = method_index("lstm"), base = method_index("baseline");
  size_t ex = 0;
  int64_t most = -1;
  for (size_t i = 0; i < ev.size(); ++i) {
    if (!name.empty()) {
      if (ev[i].e->name == name) return i;
      continue;
    }
    int64_t d = 0;
    for (int64_t t = 0; t < ev[i].R; ++t) d += argmax_row(ev[i].p[lstm], t, K) != argmax_row(ev[i].p[base], t, K);
    if (d > most) most = d, ex = i;
  }
  if (!name.empty()) throw ConfigError("config key 'eval.example_episode': '" + name + "' is not among the scored episodes");
  return ex;
}

// Fig. 4.2: the example's trajectory coloured by the blended prediction, and each method's prediction over tau.
void plot_example(const std::string& out, const EpisodeEval& x, int K) {
  const auto& src = *x.e->source;
  const size_t blended = method_index("blended");
  std::ostringstream traj, pred, objs, obst;
  for (int64_t t = 0; t < x.R; ++t) {
    traj << src.effector_position[t][0] << ' ' << src.effector_position[t][1] << ' ' << argmax_row(x.p[blended], t, K) << '\n';
    pred << x.tau[t];
    for (size_t m = 0; m < x.p.size(); ++m) pred << ' ' << argmax_row(x.p[m], t, K) + (double(m) - 1) * 0.06;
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
  std::string methods;
  for (size_t m = 0; m < x.p.size(); ++m)
    methods += ", '' u 1:" + std::to_string(2 + m) + " w p pt 7 ps 0.5 title '" + kMethods[m].title + "'";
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
                   "plot 'fig_4_2_pred.dat' u 1:" + std::to_string(2 + x.p.size()) +
                   " w l lw 6 lc rgb '#c0c0c0' title 'true target'" + methods + "\nunset multiplot\n");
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
  for (size_t m = 0; m < res.methods.size(); ++m) {
    const auto& r = res.methods[m];
    methods[r.key] = {{"correct_rate", json::number(r.correct.estimate)}, {"ci_low", json::number(r.correct.lo)},
                                {"ci_high", json::number(r.correct.hi)},        {"nll", json::number(r.nll)},
                                {"brier", json::number(r.brier)},               {"ece", json::number(r.ece)},
                                {"earliness_mean", json::number(r.earliness_mean)}};
  }
  for (const auto& p : res.paired) {
    const auto& d = p.diff;
    paired[p.key] = {{"estimate", json::number(d.estimate)}, {"ci_low", json::number(d.lo)}, {"ci_high", json::number(d.hi)}};
  }
  Json js = {{"episodes", res.episodes},
             {"steps", res.steps},
             {"baseline_beta", json::number(res.baseline_beta)},
             {"sequence_kind", s.lstm.kind->name},
             {"methods", methods},
             {"paired", paired}};
  if (!res.styles.empty()) {
    Json per = Json::object();
    for (const auto& sc : res.styles) {
      Json row = {{"episodes", sc.episodes}};
      for (size_t m = 0; m < res.methods.size(); ++m) row[res.methods[m].key] = json::number(sc.rate[m]);
      row["blended_minus_baseline"] = json::number(sc.blended_minus_baseline.estimate);
      row["ci_low"] = json::number(sc.blended_minus_baseline.lo);
      row["ci_high"] = json::number(sc.blended_minus_baseline.hi);
      per[sc.style] = row;
    }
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
  for (const auto& x : s.ev) res.steps += x.R;
  std::vector<MethodMeters> meters(kMethods.size(), MethodMeters(ec.bins, ec.calibration_bins));
  for (size_t m = 0; m < kMethods.size(); ++m) res.methods.push_back(score_method(s.ev, m, s.K, cfg, meters[m]));
  res.methods[method_index("lstm")].method = s.lstm.kind->label;  // the sequence model's kind (runs/model_kinds.h)
  res.paired = paired_differences(res.methods, cfg);
  res.styles = style_scores(s, res.methods, cfg);
  if (!ec.example_episode.empty()) example_index(s.ev, ec.example_episode, s.K);  // named, so checked, plots or not
  auto tables = target_tables(s, res, ec);
  std::vector<std::string> names{"table_4_2_training", "table_4_3_correct_rate", "table_calibration",
                                 "table_earliness", "table_paired_differences", "fig_4_1_curves"};
  if (!res.styles.empty()) {  // before the curve data, which the report leaves out
    tables.insert(tables.end() - 1, style_table(res, ec));
    names.insert(names.end() - 1, "table_per_style");
  }
  res.files = write_tables(out, tables, names);
  if (ec.plots) {
    for (const auto& f : plot_curves(out, res, ec.bins)) res.files.push_back(f);
    res.files.push_back(plot_reliability(out, meters));
    const size_t ex = example_index(s.ev, ec.example_episode, s.K);
    plot_example(out, s.ev[ex], s.K);
    plot_beta_density(out, s.ev[ex], s.tracks[ex], s.K);
    for (const char* p : {"fig_4_2_episode.png", "fig_3_3_beta_density.png"}) res.files.push_back(out + "/" + p);
  }
  write_target_report(out, s, ec, tables, res);
  return res;
}

}  // namespace teleintent::eval
