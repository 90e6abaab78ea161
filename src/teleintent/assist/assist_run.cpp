#include "teleintent/assist/assist_run.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <sstream>

#include "teleintent/assist/closed_loop.h"
#include "teleintent/core/error.h"
#include "teleintent/core/json.h"
#include "teleintent/core/plot.h"
#include "teleintent/core/run_dir.h"
#include "teleintent/core/table.h"
#include "teleintent/eval/meters.h"
#include "teleintent/runs/checkpoint.h"

namespace teleintent::assist {

using namespace teleintent::tables;

namespace {

struct RowRuns {
  std::string predictor, arbitration;
  std::vector<Outcome> outcomes;
};

// The predictors' source of intent; the learned ones share one run-time predictor.
std::unique_ptr<IntentSource> make_source(const std::string& name, runtime::TargetPredictor* p) {
  if (name == "none") return make_no_intent();
  if (name == "oracle") return make_oracle();
  if (!p) throw Error("assist: predictor '" + name + "' needs the blended run");
  const auto out = parse_predictor_output(name);
  return make_runtime_intent(*p, out);
}

// Every scene in closed loop with one predictor and arbitration; episode 0 traced.
RowRuns run_row(const AssistRunConfig& cfg, const std::string& predictor, const std::string& arbitration,
                runtime::TargetPredictor* p) {
  RowRuns r{predictor, arbitration, {}};
  auto src = make_source(predictor, p);
  const Arbitration a = parse_arbitration(arbitration == "-" ? "ramp" : arbitration);
  const auto seed = static_cast<uint64_t>(cfg.assist.scene_seed);
  for (int64_t i = 0; i < cfg.assist.episodes; ++i)
    r.outcomes.push_back(run_assisted_episode(cfg.sim, seed, i, *src, a, cfg.assist.arbitration, i == 0));
  return r;
}

std::vector<double> field(const std::vector<Outcome>& o, double Outcome::*f) {
  std::vector<double> v;
  for (const auto& x : o) v.push_back(x.*f);
  return v;
}

std::vector<double> successes(const std::vector<Outcome>& o) {
  std::vector<double> v;
  for (const auto& x : o) v.push_back(x.success ? 1.0 : 0.0);
  return v;
}

// A row's scores, paired over the same scenes with no assistance.
AssistRow score_row(const RowRuns& r, const RowRuns& none, const AssistRunConfig& cfg) {
  const auto seed = static_cast<uint64_t>(cfg.common.seed);
  const int B = cfg.assist.bootstrap;
  AssistRow row;
  row.predictor = r.predictor;
  row.arbitration = r.arbitration;
  row.episodes = static_cast<int64_t>(r.outcomes.size());
  const auto t = field(r.outcomes, &Outcome::time_s), t0 = field(none.outcomes, &Outcome::time_s);
  row.success_rate = stats::bootstrap_mean(successes(r.outcomes), seed, B);
  row.time_s = stats::bootstrap_mean(t, seed, B);
  row.path_m = stats::bootstrap_mean(field(r.outcomes, &Outcome::path_m), seed, B);
  row.effort = stats::bootstrap_mean(field(r.outcomes, &Outcome::effort), seed, B);
  row.time_saved_s = eval::paired_difference(t0, t, seed, B);
  row.success_diff = eval::paired_difference(successes(r.outcomes), successes(none.outcomes), seed, B);
  row.time_saved_fraction = row.time_saved_s.estimate / stats::mean(t0);
  for (const auto& o : r.outcomes)
    row.collisions += o.collided, row.collisions_in_reach += o.collided_in_reach, row.wrong_object += o.wrong_object;
  row.mean_alpha = stats::mean(field(r.outcomes, &Outcome::mean_alpha));
  std::vector<double> onset, right;
  for (const auto& o : r.outcomes)
    if (o.onset_s >= 0) onset.push_back(o.onset_s), right.push_back(o.onset_right ? 1.0 : 0.0);
  row.onset_episodes = static_cast<int64_t>(onset.size());
  row.onset_s = onset.empty() ? std::nan("") : stats::mean(onset);
  row.onset_right = onset.empty() ? std::nan("") : stats::mean(right);
  return row;
}

// The scenes of one operator style (the same indices in every row).
RowRuns only_style(const RowRuns& r, const std::string& style) {
  RowRuns out{r.predictor, r.arbitration, {}};
  for (const auto& o : r.outcomes)
    if (o.style == style) out.outcomes.push_back(o);
  return out;
}

// With a mixed operator: every row again over each style's scenes, in the
// order of sim.operator.styles.
std::vector<StyleRows> score_styles(const std::vector<RowRuns>& runs, const AssistRunConfig& cfg) {
  std::vector<StyleRows> out;
  if (cfg.sim.op.style != "mixed") return out;
  for (const auto& style : cfg.sim.op.styles) {
    const RowRuns none = only_style(runs.front(), style);
    if (none.outcomes.empty()) continue;
    StyleRows s{style, {}};
    for (const auto& r : runs) s.rows.push_back(score_row(only_style(r, style), none, cfg));
    out.push_back(std::move(s));
  }
  return out;
}

json::Json interval_json(const stats::Interval& i, int decimals = 4) {
  return {{"estimate", json::number(i.estimate, decimals)}, {"ci", json::pair(i.lo, i.hi, decimals)}};
}

json::Json row_json(const AssistRow& r) {
  return {{"predictor", r.predictor},
          {"arbitration", r.arbitration},
          {"episodes", r.episodes},
          {"success_rate", json::number(r.success_rate.estimate, 4)},
          {"success_rate_ci", json::pair(r.success_rate.lo, r.success_rate.hi, 4)},
          {"mean_time_s", json::number(r.time_s.estimate, 4)},
          {"mean_time_s_ci", json::pair(r.time_s.lo, r.time_s.hi, 4)},
          {"path_length_m", json::number(r.path_m.estimate, 4)},
          {"collisions", r.collisions},
          {"collisions_in_reach", r.collisions_in_reach},
          {"wrong_object", r.wrong_object},
          {"user_effort", json::number(r.effort.estimate, 4)},
          {"user_effort_ci", json::pair(r.effort.lo, r.effort.hi, 4)},
          {"time_saved_vs_none_s", interval_json(r.time_saved_s)},
          {"time_saved_fraction", json::number(r.time_saved_fraction, 4)},
          {"success_minus_none", interval_json(r.success_diff)},
          {"mean_alpha", json::number(r.mean_alpha, 4)},
          {"onset_episodes", r.onset_episodes},
          {"onset_s", json::number(r.onset_s, 4)},
          {"onset_right", json::number(r.onset_right, 4)}};
}

json::Json rows_json(const std::vector<AssistRow>& rows) {
  json::Json out = json::Json::array();
  for (const auto& r : rows) out.push_back(row_json(r));
  return out;
}

json::Json results_json(const AssistResult& res, const AssistRunConfig& cfg) {
  json::Json j{{"episodes", cfg.assist.episodes}, {"scene_seed", cfg.assist.scene_seed}, {"blended_run", cfg.assist.blended_run},
               {"seconds", json::number(res.seconds, 2)},  {"rows", rows_json(res.rows)}};
  if (res.per_style.empty()) return j;
  json::Json per_style = json::Json::object();
  for (const auto& s : res.per_style) per_style[s.style] = rows_json(s.rows);
  j["per_style"] = per_style;
  return j;
}

// Time saved per style (columns: the rows but none).
Table style_table(const AssistResult& res, const AssistRunConfig& cfg) {
  Table t{"Assistance per operator style: time saved against none (%), [95 % CI of the seconds saved]",
          {"Style", "Scenes", "None: mean time (s)"},
          {},
          "The rows of the main table over each style's scenes only (sim.operator.style mixed, one of sim.operator.styles "
          "per scene), paired with none on the same scenes; percentile bootstrap (" +
              std::to_string(cfg.assist.bootstrap) + " resamples). Cells: saved % [CI low, CI high in s]; "
              "success, collisions and wrong objects of each cell: assist_results.json, per_style."};
  for (size_t i = 1; i < res.rows.size(); ++i) t.header.push_back(res.rows[i].predictor + " " + res.rows[i].arbitration);
  for (const auto& s : res.per_style) {
    std::vector<std::string> row{s.style, std::to_string(s.rows.front().episodes), fmt(s.rows.front().time_s.estimate, 2)};
    for (size_t i = 1; i < s.rows.size(); ++i) {
      const auto& r = s.rows[i];
      row.push_back(pct(r.time_saved_fraction) + " [" + fmt(r.time_saved_s.lo, 2) + ", " + fmt(r.time_saved_s.hi, 2) + "]");
    }
    t.rows.push_back(row);
  }
  return t;
}

Table results_table(const AssistResult& res, const AssistRunConfig& cfg) {
  Table t{"Assistance in closed loop (scenario A)",
          {"Predictor", "Arbitration", "Success (%)", "Mean time (s)", "Time saved vs none (s)", "95% CI low",
           "95% CI high", "Saved (%)", "Path (m)", "Effort (m)", "Collisions", "In reach", "Wrong object", "Mean alpha",
           "Onset (s)", "Onset right (%)"},
          {},
          std::to_string(cfg.assist.episodes) + " seeded scenes (seed " + std::to_string(cfg.assist.scene_seed) +
              "), the same for every row. Time: start to placement; saved: none's time - this row's, paired over "
              "scenes, percentile bootstrap (" + std::to_string(cfg.assist.bootstrap) + " resamples). Effort: the "
              "integral of the operator command's magnitude. Collisions and wrong object: episodes; in reach: the episodes "
              "with an obstacle entered during the reach, where assistance acts (the others' collisions come after it, "
              "when the operator drives alone). Onset: mean reach time "
              "at which the robot's share first reached 0.5, over the episodes where it did, and how often its object "
              "was then the operator's (- : never). docs/assist.md."};
  for (const auto& r : res.rows)
    t.rows.push_back({r.predictor, r.arbitration, pct(r.success_rate.estimate), fmt(r.time_s.estimate, 2),
                      fmt(r.time_saved_s.estimate, 2), fmt(r.time_saved_s.lo, 2), fmt(r.time_saved_s.hi, 2),
                      pct(r.time_saved_fraction), fmt(r.path_m.estimate, 3), fmt(r.effort.estimate, 3),
                      std::to_string(r.collisions), std::to_string(r.collisions_in_reach), std::to_string(r.wrong_object),
                      fmt(r.mean_alpha, 3),
                      r.onset_episodes > 0 ? fmt(r.onset_s, 2) : "-",
                      r.onset_episodes > 0 ? pct(r.onset_right) : "-"});
  return t;
}

const char* kTerm = "set terminal pngcairo size 900,600 font ',11' noenhanced\nset grid\n";

// Time saved per row, with its interval.
std::string plot_time_saved(const std::string& out, const AssistResult& res) {
  std::ostringstream dat;
  for (const auto& r : res.rows)
    dat << plot::file_name(r.predictor + "/" + r.arbitration) << ' ' << r.time_saved_s.estimate << ' ' << r.time_saved_s.lo
        << ' ' << r.time_saved_s.hi << '\n';
  write_file_atomic(out + "/fig_time_saved.dat", dat.str());
  plot::render(out, "fig_time_saved",
               std::string(kTerm) + "set output 'fig_time_saved.png'\nset title 'Time saved against no assistance (95% CI)'\n"
                                    "set ylabel 'seconds'\nset style fill solid 0.5\nset boxwidth 0.6\nset xtics rotate by -30\n"
                                    "plot 'fig_time_saved.dat' u 0:2:xtic(1) w boxes notitle, '' u 0:2:3:4 w yerrorbars lc rgb 'black' notitle\n");
  return out + "/fig_time_saved.png";
}

// Every episode of every row, for the user's own paired analyses (docs/assist.md).
std::string write_episodes(const std::string& out, const std::vector<RowRuns>& runs) {
  std::ostringstream c;
  c << "predictor,arbitration,scene,style,success,time_s,path_m,effort_m,collided,collided_in_reach,wrong_object,mean_alpha,"
       "onset_s,onset_right\n";
  c.precision(6);
  for (const auto& r : runs)
    for (const auto& o : r.outcomes) {
      c << r.predictor << ',' << r.arbitration << ',' << o.index << ',' << o.style << ',' << int(o.success) << ','
        << o.time_s << ',' << o.path_m << ',' << o.effort << ',' << int(o.collided) << ',' << int(o.collided_in_reach) << ','
        << int(o.wrong_object) << ','
        << o.mean_alpha << ',';
      if (o.onset_s >= 0) c << o.onset_s << ',' << int(o.onset_right);
      else c << ',';
      c << '\n';
    }
  write_file_atomic(out + "/assist_episodes.csv", c.str());
  return out + "/assist_episodes.csv";
}

// Episode 0's gripper path per predictor (its row with `arbitration`) and its alpha over time.
std::vector<std::string> plot_example(const std::string& out, const std::vector<RowRuns>& runs, const data::Scene& scene,
                                      const std::string& arbitration) {
  std::string traj = "plot 'fig_assist_scene_obstacles.dat' u 1:2:3 w circles fs solid 0.5 lc rgb '#3060d0' title 'obstacles', "
                     "'fig_assist_scene_objects.dat' u 1:2:3 w circles fs solid 0.3 lc rgb '#30a030' title 'objects'";
  std::string alpha = "plot ";
  std::ostringstream objs, obst;
  for (const auto& o : scene.objects) objs << o.x << ' ' << o.y << ' ' << o.radius << '\n';
  for (const auto& o : scene.obstacles) obst << o.x << ' ' << o.y << ' ' << o.radius << '\n';
  if (scene.obstacles.empty()) obst << "NaN NaN NaN\n";
  write_file_atomic(out + "/fig_assist_scene_objects.dat", objs.str());
  write_file_atomic(out + "/fig_assist_scene_obstacles.dat", obst.str());
  for (const auto& r : runs) {
    if ((r.arbitration != "-" && r.arbitration != arbitration) || r.outcomes.empty()) continue;
    std::ostringstream d;
    for (const auto& p : r.outcomes[0].trace) d << p.t << ' ' << p.effector.x << ' ' << p.effector.y << ' ' << p.alpha << '\n';
    const std::string name = "fig_assist_" + plot::file_name(r.predictor) + ".dat";
    write_file_atomic(out + "/" + name, d.str());
    const std::string title = plot::text(r.predictor + (r.arbitration == "-" ? "" : " (" + r.arbitration + ")"));
    traj += ", '" + name + "' u 2:3 w l lw 2 title '" + title + "'";
    alpha += std::string(alpha == "plot " ? "" : ", ") + "'" + name + "' u 1:4 w l lw 2 title '" + title + "'";
  }
  plot::render(out, "fig_trajectories",
               "set terminal pngcairo size 900,700 font ',11' noenhanced\nset grid\nset size ratio -1\n"
               "set output 'fig_trajectories.png'\nset title 'Gripper paths of scene 0, with and without assistance'\n"
               "set xlabel 'x (m)'\nset ylabel 'y (m)'\nset key outside right\n" + traj + "\n");
  plot::render(out, "fig_alpha",
               std::string(kTerm) + "set output 'fig_alpha.png'\nset title 'Robot share alpha over time, scene 0'\n"
                                    "set xlabel 't (s)'\nset ylabel 'alpha'\nset yrange [0:1]\nset key top right\n" + alpha + "\n");
  return {out + "/fig_trajectories.png", out + "/fig_alpha.png"};
}

void write_report(const std::string& out, const AssistRunConfig& cfg, const std::vector<Table>& tables, AssistResult& res) {
  std::string md = "# Shared autonomy in closed loop: assistance driven by the predictors\n\nPredictors from `" +
                   cfg.assist.blended_run + "`; " + std::to_string(cfg.assist.episodes) + " scenes; " +
                   fmt(res.seconds, 1) + " s of closed-loop episodes; commit " + git_commit() + ".\n\n";
  for (const auto& t : tables) md += t.markdown() + "\n";
  if (cfg.assist.plots)
    md += "\n![time saved](fig_time_saved.png)\n![trajectories](fig_trajectories.png)\n![alpha](fig_alpha.png)\n";
  write_file_atomic(out + "/REPORT.md", md);
  write_file_atomic(out + "/assist_results.json", json::text(results_json(res, cfg)));
  res.files.push_back(out + "/REPORT.md");
  res.files.push_back(out + "/assist_results.json");
}

}  // namespace

namespace {

// The run-time predictor of the learned rows (null when none is asked for).
std::unique_ptr<runtime::TargetPredictor> load_predictor(const AssistRunConfig& cfg) {
  const auto& ac = cfg.assist;
  std::unique_ptr<runtime::TargetPredictor> predictor;
  for (const auto& p : ac.predictors)
    if (p != "none" && p != "oracle" && !predictor)
      predictor = std::make_unique<runtime::TargetPredictor>(ac.blended_run, runtime::parse_backend(ac.backend, ac.blended_run));
  if (predictor && predictor->num_objects() != cfg.sim.scene.num_objects)
    throw ConfigError("config key 'sim.scene.num_objects': " + std::to_string(cfg.sim.scene.num_objects) +
                      " objects, but the predictors of " + ac.blended_run + " take " + std::to_string(predictor->num_objects()));
  return predictor;
}

}  // namespace

void check_assist_inputs(const AssistRunConfig& cfg) { load_predictor(cfg); }

AssistResult run_assist(const AssistRunConfig& cfg, const std::string& out) {
  const auto& ac = cfg.assist;
  const auto predictor = load_predictor(cfg);
  if (predictor)  // the closed loop samples at sim.rate_hz
    runs::warn_other_rate(predictor->lstm_run(), predictor->trained_rate_hz(), "the closed loop (sim.rate_hz)", cfg.sim.rate_hz);
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<RowRuns> runs;
  for (const auto& p : ac.predictors) {
    if (p == "none") {
      runs.push_back(run_row(cfg, p, "-", predictor.get()));
      continue;
    }
    for (const auto& a : ac.arbitrations) {
      spdlog::info("assist: {} with {} arbitration, {} scenes", p, a, ac.episodes);
      runs.push_back(run_row(cfg, p, a, predictor.get()));
    }
  }
  AssistResult res;
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (const auto& r : runs) res.rows.push_back(score_row(r, runs.front(), cfg));
  res.per_style = score_styles(runs, cfg);
  std::vector<Table> tables{results_table(res, cfg)};
  std::vector<std::string> names{"table_assist"};
  if (!res.per_style.empty()) tables.push_back(style_table(res, cfg)), names.push_back("table_assist_styles");
  res.files = write_tables(out, tables, names);
  res.files.push_back(write_episodes(out, runs));
  if (ac.plots) {
    res.files.push_back(plot_time_saved(out, res));
    const auto scene = sim::simulate_pick_place_episode(cfg.sim, static_cast<uint64_t>(ac.scene_seed), 0).episode.scene;
    const bool listed = std::find(ac.arbitrations.begin(), ac.arbitrations.end(), ac.figure_arbitration) != ac.arbitrations.end();
    const std::string& shown = listed ? ac.figure_arbitration : ac.arbitrations.front();
    for (const auto& f : plot_example(out, runs, scene, shown)) res.files.push_back(f);
  }
  write_report(out, cfg, tables, res);
  return res;
}

}  // namespace teleintent::assist
