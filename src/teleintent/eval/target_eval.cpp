#include "teleintent/eval/target_eval.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "teleintent/dist/beta_loss.h"
#include "teleintent/core/error.h"
#include "teleintent/core/plot.h"
#include "teleintent/core/run_dir.h"
#include "teleintent/data/h5_store.h"
#include "teleintent/dist/beta.h"
#include "teleintent/eval/table.h"
#include "teleintent/runs/blended_run.h"

namespace fs = std::filesystem;

namespace teleintent::eval {

namespace {

struct EpisodeEval {
  const runs::PreparedEpisode* e;
  std::vector<double> p[3];  // (T, K) per method: lstm, baseline, blended
  int64_t R = 0;             // reach end (exclusive)
  std::vector<double> tau;   // per step, t / t_grab
};

const char* kMethods[3] = {"LSTM model", "Baseline method", "Blended model"};
const char* kKeys[3] = {"lstm", "baseline", "blended"};
const double kThesisRate[3] = {81.1, 72.7, 86.6};

int64_t argmax_row(const std::vector<double>& p, int64_t t, int64_t K) {
  const double* r = p.data() + t * K;
  return std::max_element(r, r + K) - r;
}

void write_data(const std::string& path, const std::string& s) { write_file_atomic(path, s); }

}  // namespace

std::string resolve_run(const std::string& v, const std::string& runs_dir, const std::string& prefix,
                        const std::string& key) {
  if (v != "latest") {
    if (!fs::is_directory(v)) throw ConfigError("config key 'eval." + key + "': no such run folder '" + v + "'");
    return v;
  }
  return latest_run(runs_dir, prefix, "best.pt");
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

TargetEvalResult evaluate_target(const TargetEvalRunConfig& cfg, const std::string& out) {
  const auto& ec = cfg.eval;
  const std::string lstm_dir = resolve_run(ec.lstm_run, cfg.common.runs_dir, "beta_lstm", "lstm_run");
  const std::string blend_dir = resolve_run(ec.blended_run, cfg.common.runs_dir, "blended_mlp", "blended_run");
  auto lstm = runs::load_beta_lstm_run(lstm_dir);
  auto blend = runs::load_blended_run(blend_dir);
  std::error_code fec;
  if (!fs::equivalent(blend.lstm_run, lstm_dir, fec))
    spdlog::warn("the blended run {} was trained on LSTM {}, not on the evaluated {}", blend_dir, blend.lstm_run, lstm_dir);
  const std::string file = ec.file.empty() ? lstm.cfg.data.file : ec.file;
  spdlog::info("scoring {} on {} ({} split) with LSTM {} and blended {}", file, ec.split, ec.split, lstm_dir, blend_dir);
  const data::Dataset ds = data::read_dataset(file, false);
  const auto names = split_names(ds, ec.split, file);
  const double k_max = lstm.cfg.data.k_max;
  const auto prepared = runs::prepare_episodes(runs::pick(ds, names), lstm.cfg.data.features, lstm.norm,
                                                lstm.cfg.data.C, k_max);
  const auto tracks = runs::predict_beta(lstm, prepared);
  const int K = static_cast<int>(prepared[0].u.size());
  std::vector<EpisodeEval> ev(prepared.size());
  double lstm_loss = 0, blend_loss = 0;
  int64_t lstm_rows = 0, blend_rows = 0;
  const auto loss_kind = dist::parse_beta_loss(lstm.cfg.model.loss);
  for (size_t i = 0; i < prepared.size(); ++i) {
    const auto& e = prepared[i];
    auto& x = ev[i];
    x.e = &e;
    const auto in = runs::blend_inputs(e, tracks[i], blend.baseline_beta, blend.cfg.blend.max_obstacles, k_max);
    if (in.dim != blend.dim) throw DataError(file + ": the blended model expects " + std::to_string(blend.dim) + " inputs, this data gives " + std::to_string(in.dim));
    x.p[0] = in.lstm_p;
    x.p[1] = in.base_p;
    x.p[2] = runs::predict_blended(blend, in);
    x.R = std::max<int64_t>(1, e.reach_end);
    const auto& time = e.source->time;
    const double t_end = time[std::min<int64_t>(x.R, e.T - 1)] - time[0];
    for (int64_t t = 0; t < e.T; ++t) x.tau.push_back(t_end > 0 ? (time[t] - time[0]) / t_end : 0.0);
    // test-set losses, same definitions as in training
    const int64_t lstm_end = lstm.cfg.data.phase == "reach" ? x.R : e.T;
    for (int64_t t = 0; t < lstm_end; ++t) {
      const double a = tracks[i].alpha[t], b = tracks[i].beta[t];
      double l;
      if (loss_kind == dist::BetaLoss::kParam) l = std::pow((a - e.alpha[t]) / k_max, 2) + std::pow((b - e.beta[t]) / k_max, 2);
      else if (loss_kind == dist::BetaLoss::kNll) l = -dist::beta_log_pdf(std::clamp<double>(e.m, 1e-6, 1 - 1e-6), a, b);
      else l = -std::log(std::max(1e-300, dist::betainc(a, b, e.cell_hi) - dist::betainc(a, b, e.cell_lo)));
      lstm_loss += l;
      ++lstm_rows;
    }
    const int64_t blend_end = blend.cfg.blend.phase == "reach" ? x.R : e.T;
    for (int64_t t = 0; t < blend_end; ++t) {
      blend_loss += -std::log(std::max(1e-300, x.p[2][t * K + e.target]));
      ++blend_rows;
    }
  }

  TargetEvalResult res;
  res.episodes = static_cast<int64_t>(ev.size());
  res.baseline_beta = blend.baseline_beta;
  const int nb = ec.bins, cb = ec.calibration_bins;
  std::vector<std::vector<double>> rel_conf(3, std::vector<double>(cb)), rel_acc(3, std::vector<double>(cb)),
      rel_n(3, std::vector<double>(cb));
  for (int m = 0; m < 3; ++m) {
    MethodScore s;
    s.method = kMethods[m];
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
        const double conf = x.p[m][t * K + pred];
        const int c = std::min(cb - 1, static_cast<int>(conf * cb));
        rel_conf[m][c] += conf, rel_acc[m][c] += ok, rel_n[m][c] += 1;
        n += 1;
      }
      rates.push_back(double(correct) / x.R);
      early.push_back(last_wrong < 0 ? 0.0 : last_wrong + 1 >= x.R ? 1.0 : x.tau[last_wrong + 1]);
      final_ok += last_wrong != x.R - 1;
      for (int b = 0; b < nb; ++b)
        if (bn[b] > 0) bin_sum[b] += bc[b] / bn[b], bin_p[b] += bp[b] / bn[b], bin_eps[b] += 1;
    }
    s.correct = stats::bootstrap_mean(rates, static_cast<uint64_t>(cfg.common.seed), ec.bootstrap);
    s.nll = nll / n;
    s.brier = brier / n;
    double ece = 0;
    for (int c = 0; c < cb; ++c)
      if (rel_n[m][c] > 0) ece += rel_n[m][c] / n * std::abs(rel_acc[m][c] / rel_n[m][c] - rel_conf[m][c] / rel_n[m][c]);
    s.ece = ece;
    s.earliness_mean = stats::mean(early);
    s.earliness_median = stats::median(early);
    s.final_correct = final_ok / ev.size();
    for (int b = 0; b < nb; ++b) {
      s.curve.push_back(bin_eps[b] > 0 ? bin_sum[b] / bin_eps[b] : NAN);
      s.curve_p.push_back(bin_eps[b] > 0 ? bin_p[b] / bin_eps[b] : NAN);
    }
    res.steps = static_cast<int64_t>(n);
    res.methods.push_back(s);
  }

  // ---- tables ---------------------------------------------------------------
  auto written = [&](const std::string& name) {
    for (const char* ext : {".md", ".csv", ".json"}) res.files.push_back(out + "/" + name + ext);
  };
  Table t42{"Table 4.2 - training results (target object prediction)",
            {"Model", "Epochs", "Best epoch", "Batch size", "Train set loss", "Test set loss", "Thesis epochs",
             "Thesis train loss", "Thesis test loss"},
            {},
            "Train set loss: mean training loss (dropout on) of the best epoch; test set loss: the same loss on the " +
                std::to_string(res.episodes) + " " + ec.split + " episodes with dropout off. LSTM loss: '" +
                lstm.cfg.model.loss + "'; blended: cross-entropy. Loss scales differ from the thesis's Keras losses."};
  t42.rows.push_back({"LSTM model", std::to_string(lstm.info.epochs_run), std::to_string(lstm.info.state.best_epoch),
                      std::to_string(lstm.cfg.train.batch_size), fmt(lstm.info.state.best_train_loss, 4),
                      fmt(lstm_loss / std::max<int64_t>(1, lstm_rows), 4), "279", "0.0997", "0.0805"});
  t42.rows.push_back({"Blended model", std::to_string(blend.info.epochs_run), std::to_string(blend.info.state.best_epoch),
                      std::to_string(blend.cfg.train.batch_size), fmt(blend.info.state.best_train_loss, 4),
                      fmt(blend_loss / std::max<int64_t>(1, blend_rows), 4), "278", "0.0163", "0.0141"});
  t42.write(out, "table_4_2_training");
  written("table_4_2_training");

  Table t43{"Table 4.3 - average correct rate over the reach phase",
            {"Method", "Correct rate (%)", "95% CI low", "95% CI high", "Thesis (%)"},
            {},
            "Mean over " + std::to_string(res.episodes) + " " + ec.split +
                " episodes of each episode's per-step correct fraction from start until grab >= 0.5 (argmax of the "
                "object probabilities); percentile bootstrap over episodes (" + std::to_string(ec.bootstrap) +
                " resamples). Baseline beta = " + fmt(blend.baseline_beta, 3) + " /m, fitted on the LSTM's training episodes."};
  for (int m = 0; m < 3; ++m)
    t43.rows.push_back({kMethods[m], pct(res.methods[m].correct.estimate), pct(res.methods[m].correct.lo),
                        pct(res.methods[m].correct.hi), fmt(kThesisRate[m])});
  t43.write(out, "table_4_3_correct_rate");
  written("table_4_3_correct_rate");

  Table cal{"Calibration over the reach phase (beyond the thesis)",
            {"Method", "NLL", "Brier", "ECE"},
            {},
            "Per step: NLL = -log p(true object), Brier = sum_k (p_k - y_k)^2, ECE over " + std::to_string(cb) +
                " confidence bins of the top probability."};
  for (int m = 0; m < 3; ++m)
    cal.rows.push_back({kMethods[m], fmt(res.methods[m].nll, 4), fmt(res.methods[m].brier, 4), fmt(res.methods[m].ece, 4)});
  cal.write(out, "table_calibration");
  written("table_calibration");

  Table ear{"Earliness (beyond the thesis)",
            {"Method", "Mean earliness (tau)", "Median earliness (tau)", "Correct at grab (%)"},
            {},
            "Earliness: the normalised time tau = t / t_grab after which the prediction stays correct until the grab "
            "(1 = not correct at the end, 0 = correct throughout)."};
  for (int m = 0; m < 3; ++m)
    ear.rows.push_back({kMethods[m], fmt(res.methods[m].earliness_mean, 3), fmt(res.methods[m].earliness_median, 3),
                        pct(res.methods[m].final_correct)});
  ear.write(out, "table_earliness");
  written("table_earliness");

  Table curve{"Figure 4.1 data - correct rate and P(intended object) per normalised-time bin",
              {"tau", "lstm_correct", "baseline_correct", "blended_correct", "lstm_p", "baseline_p", "blended_p"},
              {},
              ""};
  std::ostringstream dat;
  for (int b = 0; b < nb; ++b) {
    const double c = (b + 0.5) / nb;
    curve.rows.push_back({fmt(c, 3), fmt(res.methods[0].curve[b], 4), fmt(res.methods[1].curve[b], 4),
                          fmt(res.methods[2].curve[b], 4), fmt(res.methods[0].curve_p[b], 4),
                          fmt(res.methods[1].curve_p[b], 4), fmt(res.methods[2].curve_p[b], 4)});
    dat << c;
    for (int m = 0; m < 3; ++m) dat << ' ' << res.methods[m].curve[b];
    for (int m = 0; m < 3; ++m) dat << ' ' << res.methods[m].curve_p[b];
    dat << '\n';
  }
  curve.write(out, "fig_4_1_curves");
  written("fig_4_1_curves");

  // ---- figures --------------------------------------------------------------
  if (ec.plots) {
    write_data(out + "/fig_4_1.dat", dat.str());
    const std::string head = "set terminal pngcairo size 900,600 font ',11' noenhanced\nset grid\nset key bottom right\n";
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
    // reliability
    std::ostringstream rel;
    for (int c = 0; c < cb; ++c) {
      rel << (c + 0.5) / cb;
      for (int m = 0; m < 3; ++m)
        rel << ' ' << (rel_n[m][c] > 0 ? rel_conf[m][c] / rel_n[m][c] : NAN) << ' '
            << (rel_n[m][c] > 0 ? rel_acc[m][c] / rel_n[m][c] : NAN);
      rel << '\n';
    }
    write_data(out + "/reliability.dat", rel.str());
    plot::render(out, "reliability",
                 head + "set output 'reliability.png'\nset title 'Reliability diagram (reach phase)'\nset size square\n"
                        "set xlabel 'confidence (top probability)'\nset ylabel 'accuracy'\nset xrange [0:1]\nset yrange [0:1]\n"
                        "plot x w l dt 2 lc rgb 'gray' title 'perfect', 'reliability.dat' u 2:3 w lp lw 2 title 'LSTM', "
                        "'' u 4:5 w lp lw 2 title 'baseline', '' u 6:7 w lp lw 2 title 'blended'\n");
    // example episode (Fig. 4.2) and its Beta densities (Fig. 3.3)
    // Fig. 4.2 example: the named episode, else the one where LSTM and baseline disagree most.
    size_t ex = 0;
    int64_t most = -1;
    for (size_t i = 0; i < ev.size(); ++i) {
      if (!ec.example_episode.empty()) {
        if (ev[i].e->name == ec.example_episode) ex = i;
        continue;
      }
      int64_t d = 0;
      for (int64_t t = 0; t < ev[i].R; ++t) d += argmax_row(ev[i].p[0], t, K) != argmax_row(ev[i].p[1], t, K);
      if (d > most) most = d, ex = i;
    }
    const auto& x = ev[ex];
    const auto& src = *x.e->source;
    std::ostringstream traj, pred, objs, obst, dens;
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
    write_data(out + "/fig_4_2_traj.dat", traj.str());
    write_data(out + "/fig_4_2_pred.dat", pred.str());
    write_data(out + "/fig_4_2_objects.dat", objs.str());
    write_data(out + "/fig_4_2_obstacles.dat", obst.str());
    plot::render(out, "fig_4_2_episode",
                 "set terminal pngcairo size 1400,600 font ',11' noenhanced\nset output 'fig_4_2_episode.png'\n"
                 "set multiplot layout 1,2 title 'Prediction over time, episode " + x.e->name + " (" + x.e->group +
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
    // Fig. 3.3: Beta density over the line early and late in the reach
    const int64_t t_early = std::min<int64_t>(x.R - 1, std::max<int64_t>(0, x.R / 10));
    const int64_t t_late = std::max<int64_t>(0, x.R - 1 - x.R / 20);
    for (int i = 0; i <= 400; ++i) {
      const double u = (i + 0.5) / 401.0;
      dens << u << ' ' << std::exp(dist::beta_log_pdf(u, tracks[ex].alpha[t_early], tracks[ex].beta[t_early])) << ' '
           << std::exp(dist::beta_log_pdf(u, tracks[ex].alpha[t_late], tracks[ex].beta[t_late])) << '\n';
    }
    write_data(out + "/fig_3_3_density.dat", dens.str());
    std::ostringstream arrows;
    for (int k = 0; k < K; ++k)
      arrows << "set arrow from " << x.e->u[k] << ", graph 0 to " << x.e->u[k] << ", graph 1 nohead lw "
             << (k == x.e->target ? 3 : 1) << " lc rgb '" << (k == x.e->target ? "#e0a000" : "#d03030") << "'\n";
    plot::render(out, "fig_3_3_beta_density",
                 "set terminal pngcairo size 1200,500 font ',11' noenhanced\nset output 'fig_3_3_beta_density.png'\n"
                 "set multiplot layout 1,2 title 'Beta density over the object line, episode " + x.e->name +
                     " (objects: vertical lines, target thick)'\nset grid\nset xlabel 'line coordinate u'\n"
                     "set ylabel 'density'\nset xrange [0:1]\n" + arrows.str() +
                     "set title sprintf('early: tau = %.2f, alpha %.1f, beta %.1f', " + fmt(x.tau[t_early], 3) + ", " +
                     fmt(tracks[ex].alpha[t_early], 2) + ", " + fmt(tracks[ex].beta[t_early], 2) + ")\n"
                     "plot 'fig_3_3_density.dat' u 1:2 w l lw 2 notitle\n"
                     "set title sprintf('late: tau = %.2f, alpha %.1f, beta %.1f', " + fmt(x.tau[t_late], 3) + ", " +
                     fmt(tracks[ex].alpha[t_late], 2) + ", " + fmt(tracks[ex].beta[t_late], 2) + ")\n"
                     "plot 'fig_3_3_density.dat' u 1:3 w l lw 2 notitle\nunset multiplot\n");
    for (const char* p : {"fig_4_1a_correct_rate.png", "fig_4_1b_target_probability.png", "reliability.png",
                          "fig_4_2_episode.png", "fig_3_3_beta_density.png"})
      res.files.push_back(out + "/" + p);
  }

  // ---- report ---------------------------------------------------------------
  std::string md = "# Target-object prediction: evaluation\n\nData: `" + file + "` (" + ec.split + " split, " +
                   std::to_string(res.episodes) + " episodes, " + std::to_string(res.steps) +
                   " reach-phase steps).\nLSTM run: `" + lstm_dir + "`; blended run: `" + blend_dir +
                   "`; commit " + git_commit() + ".\n\n";
  for (const Table* t : {&t42, &t43, &cal, &ear}) md += t->markdown() + "\n";
  if (ec.plots)
    md += "### Figures\n\n![Fig. 4.1a](fig_4_1a_correct_rate.png)\n![Fig. 4.1b](fig_4_1b_target_probability.png)\n"
          "![Fig. 4.2](fig_4_2_episode.png)\n![Fig. 3.3](fig_3_3_beta_density.png)\n![Reliability](reliability.png)\n";
  write_file_atomic(out + "/REPORT.md", md);
  res.files.push_back(out + "/REPORT.md");
  std::string js = "{\"episodes\": " + std::to_string(res.episodes) + ", \"steps\": " + std::to_string(res.steps) +
                   ", \"baseline_beta\": " + fmt(res.baseline_beta, 6) + ", \"methods\": {";
  for (int m = 0; m < 3; ++m) {
    const auto& s = res.methods[m];
    js += std::string(m ? ", " : "") + "\"" + kKeys[m] + "\": {\"correct_rate\": " + fmt(s.correct.estimate, 6) +
          ", \"ci_low\": " + fmt(s.correct.lo, 6) + ", \"ci_high\": " + fmt(s.correct.hi, 6) + ", \"nll\": " +
          fmt(s.nll, 6) + ", \"brier\": " + fmt(s.brier, 6) + ", \"ece\": " + fmt(s.ece, 6) +
          ", \"earliness_mean\": " + fmt(s.earliness_mean, 6) + "}";
  }
  js += "}}\n";
  write_file_atomic(out + "/results.json", js);
  res.files.push_back(out + "/results.json");
  return res;
}

}  // namespace teleintent::eval
