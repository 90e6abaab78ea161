// `teleintent bench`: per-step latency of the run-time target predictor,
// fused kernels vs libtorch modules vs a PyTorch-Python reference of the same
// architecture, measured side by side in one run on one thread (medians and
// ratios; docs/performance.md).
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>

#include <unistd.h>

#include "common.h"
#include "teleintent/assist/runtime_assist.h"
#include "teleintent/core/process.h"
#include "teleintent/core/run_dir.h"
#include "teleintent/data/h5_store.h"
#include "teleintent/core/table.h"
#include "teleintent/runtime/grasp_predictor.h"
#include "teleintent/runs/mdn_run.h"
#include "teleintent/runtime/target_predictor.h"
#include "teleintent/runs/beta_seq_run.h"
#include "teleintent/runs/blended_run.h"

namespace teleintent::cli {

namespace {

namespace fs = std::filesystem;

struct BenchOptions {
  std::string run, input, out, python = "/usr/bin/python3", grasp_run, grasp_input;
  int64_t steps = 10000;
  bool python_given = false;  // --python on the command line: it must run
  bool no_reference = false;  // --no-reference: no PyTorch-Python rows
};

struct Latency {
  std::string name;
  double p50 = NAN, p99 = NAN, max = NAN;
  int64_t steps = 0;
  std::string note;
};

// `ar`: also the arbitrated command of shared autonomy per step (predict --assist).
Latency measure(runtime::TargetPredictor& pr, const std::vector<const data::Episode*>& eps, int64_t steps,
                const std::string& name, assist::RuntimeAssist* ar = nullptr) {
  int64_t total = 0;
  for (const auto* ep : eps) total += ep->num_samples();
  if (total < 2) throw DataError("bench: the input has no samples to replay");
  std::vector<double> us;
  us.reserve(static_cast<size_t>(steps));
  // warm-up episode, then episodes back to back until `steps` samples were timed
  for (int pass = 0; static_cast<int64_t>(us.size()) < steps; ++pass)
    for (const auto* ep : eps) {
      pr.reset(ep->scene);
      if (ar) ar->reset(ep->scene);
      for (int64_t t = 0; t < ep->num_samples() && static_cast<int64_t>(us.size()) < steps; ++t) {
        const auto s = runtime::episode_sample(*ep, t);
        const auto t0 = std::chrono::steady_clock::now();
        const auto& p = pr.step(s);
        if (ar && !std::isfinite(ar->step(p, s).u.x)) std::abort();
        const double d = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
        if (pass > 0 || ep != eps.front()) us.push_back(d);
        if (p.K == 0) std::abort();  // keep the result alive
      }
      if (static_cast<int64_t>(us.size()) >= steps) break;
    }
  std::sort(us.begin(), us.end());
  Latency l;
  l.name = name;
  l.steps = static_cast<int64_t>(us.size());
  l.p50 = us[us.size() / 2];
  l.p99 = us[std::min(us.size() - 1, us.size() * 99 / 100)];
  l.max = us.back();
  return l;
}

// Runs scripts/bench_reference.py with `args` and reads its JSON line.
Latency python_reference(const BenchOptions& o, const std::string& args) {
  Latency l;
  l.name = "PyTorch-Python reference (same networks, random weights)";
  if (o.no_reference) {
    l.note = "not run (--no-reference)";
    return l;
  }
  // No shell: the interpreter and the script's flags as an argument vector
  // (`args` holds only our own flags and numbers, split at spaces).
  std::vector<std::string> argv{o.python, "scripts/bench_reference.py"};
  std::istringstream tokens(args);
  for (std::string a; tokens >> a;) argv.push_back(a);
  argv.insert(argv.end(), {"--steps", std::to_string(o.steps)});
  ProcessOptions po;
  po.capture = po.merge_stderr = true;
  const ProcessResult pr = run_process(argv, po);
  const std::string text = pr.status == -1 && pr.out.empty() ? o.python + ": cannot run" : pr.out;
  auto num = [&](const std::string& key) {
    const auto k = text.find("\"" + key + "\": ");
    return k == std::string::npos ? NAN : std::atof(text.c_str() + k + key.size() + 4);
  };
  l.p50 = num("p50_us"), l.p99 = num("p99_us"), l.max = num("max_us");
  l.steps = static_cast<int64_t>(num("steps"));
  if (!std::isfinite(l.p50)) {
    l.note = "not measured: " + text.substr(0, text.find('\n')) + " (python3-torch missing: scripts/setup.sh --bench installs it)";
    l.steps = 0;
  }
  return l;
}

// The Python reference of a grasp run's networks. scripts/bench_reference.py
// --grasp builds the encoder's CNN: none for a hand-only run.
Latency grasp_reference(const BenchOptions& o, const runs::MdnRun& mdn, const runtime::GraspPredictor& gp) {
  const auto& ao = mdn.autoencoder.cfg.model;
  const auto& mo = mdn.cfg.model;
  if (!mo.encoder) {
    Latency l;
    l.name = "PyTorch-Python reference (same networks, random weights)";
    l.note = "not run: the reference has the encoder's CNN, this run is hand-only";
    return l;
  }
  return python_reference(
      o, "--grasp --image " + std::to_string(gp.image()) + " --c1 " + std::to_string(ao.c1) + " --c2 " +
             std::to_string(ao.c2) + " --c3 " + std::to_string(ao.c3) + " --c4 " + std::to_string(ao.c4) +
             " --feature " + std::to_string(ao.feature) + " --ae-hidden " + std::to_string(ao.hidden) + " --window " +
             std::to_string(gp.window()) + " --hand-hidden " + std::to_string(mo.hand_hidden) + " --dense " +
             std::to_string(mo.dense) + " --components " + std::to_string(mo.components));
}

// A --python given on the command line must be an interpreter that imports
// torch, checked before the first timing (the default interpreter without
// python3-torch only leaves its rows "not measured": the package is optional).
void check_python(const BenchOptions& o) {
  if (!o.python_given || o.no_reference) return;
  std::error_code ec;
  if (!fs::is_regular_file(o.python, ec) || ::access(o.python.c_str(), X_OK) != 0)
    throw ConfigError("--python " + o.python + ": expected an executable Python interpreter (scripts/setup.sh --bench "
                      "installs /usr/bin/python3 with python3-torch)");
  ProcessOptions po;
  po.capture = po.merge_stderr = true;
  // the check prints a token: an exit status 0 alone would pass any program (/bin/true)
  const ProcessResult pr = run_process({o.python, "-c", "import torch; print('teleintent-torch-ok')"}, po);
  if (pr.status == 0 && pr.out.find("teleintent-torch-ok") == std::string::npos)
    throw ConfigError("--python " + o.python + ": expected a Python interpreter that imports torch (it exited 0 "
                      "without printing what its -c program prints)");
  if (pr.status != 0) {
    std::string why = pr.out;
    while (!why.empty() && (why.back() == '\n' || why.back() == '\r')) why.pop_back();
    why = why.empty() ? "exit status " + std::to_string(pr.status) + ", no output" : why.substr(why.find_last_of('\n') + 1);
    throw ConfigError("--python " + o.python + ": cannot import torch (" + why + ")");
  }
}

// The three grasp paths of --grasp-run (fused, libtorch, fused with the
// on-object point), built and checked against every frame size of
// --grasp-input before the first timing: a wrong run or file fails at once.
struct GraspPaths {
  std::unique_ptr<runtime::GraspPredictor> fused, torch, on_object;
};
GraspPaths grasp_paths(const BenchOptions& o, const data::Dataset& gs) {
  GraspPaths g;
  if (o.grasp_run.empty()) return g;
  g.fused = std::make_unique<runtime::GraspPredictor>(o.grasp_run, runtime::Backend::kFused);
  g.torch = std::make_unique<runtime::GraspPredictor>(o.grasp_run, runtime::Backend::kLibtorch);
  g.on_object = std::make_unique<runtime::GraspPredictor>(o.grasp_run, runtime::Backend::kFused);
  g.on_object->set_on_object(true);  // predict --on-object (a mask-prior run's prediction)
  g.fused->set_on_object(false), g.torch->set_on_object(false);  // the mixture alone
  const int64_t n = g.fused->image();
  for (const auto& ep : gs.episodes)
    if (ep.grasp.height != n || ep.grasp.width != n)
      throw DataError(o.grasp_input + ": episode '" + ep.name + "': frames of " + std::to_string(ep.grasp.height) + "x" +
                      std::to_string(ep.grasp.width) + ", the model of " + o.grasp_run + " takes " + std::to_string(n) +
                      "x" + std::to_string(n));
  return g;
}

int run_bench(const BenchOptions& o) {
  logging::init("info");
  ThreadSettings one;  // one core, as a control loop gets
  apply_thread_settings(one);
  // every input checked before the first timing
  const auto ds = data::read_dataset(o.input, false);
  if (ds.info.scenario != data::Scenario::kPickPlace)
    throw DataError(o.input + ": scenario is '" + data::scenario_name(ds.info.scenario) +
                    "'; --input takes pick_place episodes (a grasp file goes to --grasp-input)");
  const auto gs = o.grasp_run.empty() ? data::Dataset{} : data::read_dataset(o.grasp_input, true);
  if (!o.grasp_run.empty() && gs.info.scenario != data::Scenario::kGrasp)
    throw DataError(o.grasp_input + ": --grasp-input needs a grasp file");
  if (!o.out.empty()) check_output_writable(o.out);  // written after the timings
  check_python(o);
  auto grasp = grasp_paths(o, gs);
  std::vector<std::string> names = ds.splits.test.empty() ? std::vector<std::string>{} : ds.splits.test;
  if (names.empty())
    for (const auto& e : ds.episodes) names.push_back(e.name);
  const auto eps = [&] {
    std::vector<const data::Episode*> v;
    for (const auto& n : names)
      for (const auto& e : ds.episodes)
        if (e.name == n) v.push_back(&e);
    return v;
  }();
  const auto blend = runs::load_blended_run(o.run);
  const auto lstm = runs::load_beta_seq_run(blend.lstm_run);
  const bool has_fused = lstm.kind->fused_runtime;  // runs/model_kinds.h
  runtime::TargetPredictor torch_path(o.run, runtime::Backend::kLibtorch);
  with_file(o.input, [&] {
    for (const auto* ep : eps) torch_path.reset(ep->scene);  // the model's object count
  });
  spdlog::info("timing {} steps per path on {} episodes of {}, one thread", o.steps, eps.size(), o.input);
  std::vector<Latency> res;
  // assistance with the `assist` command's defaults (ramp, the blended output)
  assist::RuntimeAssist ar(sim::PickPlaceConfig{}, assist::Arbitration::kRamp, assist::ArbitrationParams{},
                           assist::PredictorOutput::kBlended);
  // and with the handover arbitration, whose take-over re-plans the route
  assist::RuntimeAssist ah(sim::PickPlaceConfig{}, assist::Arbitration::kHandover, assist::ArbitrationParams{},
                           assist::PredictorOutput::kBlended);
  if (has_fused) {
    runtime::TargetPredictor fused(o.run, runtime::Backend::kFused);
    res.push_back(measure(fused, eps, o.steps, "fused kernels (teleintent)"));
    res.push_back(measure(fused, eps, o.steps, "fused kernels + assistance (predict --assist ramp)", &ar));
    res.push_back(measure(fused, eps, o.steps, "fused kernels + assistance (predict --assist handover)", &ah));
  }
  res.push_back(measure(torch_path, eps, o.steps, "libtorch modules (teleintent --backend libtorch)"));
  if (!has_fused) res.push_back(measure(torch_path, eps, o.steps, "libtorch modules + assistance (predict --assist ramp)", &ar));
  const auto& m = lstm.cfg.model;
  if (has_fused)  // the reference script writes the Beta-LSTM
    res.push_back(python_reference(
        o, "--features " + std::to_string(lstm.norm.dim()) + " --hidden " + std::to_string(m.hidden) + " --dense1 " +
               std::to_string(m.dense1) + " --dense2 " + std::to_string(m.dense2) + " --lookback " +
               std::to_string(lstm.cfg.data.lookback) + " --blend-in " + std::to_string(blend.dim) + " --blend1 " +
               std::to_string(blend.cfg.model.dense1) + " --blend2 " + std::to_string(blend.cfg.model.dense2) +
               " --objects " + std::to_string(lstm.num_objects)));
  tables::Table t{"Target predictor: latency per step (look-back " + std::to_string(torch_path.lookback()) + ", " +
                    std::to_string(torch_path.num_objects()) + " objects, one thread)",
                {"Path", "Steps", "p50 (us)", "p99 (us)", "max (us)", has_fused ? "p50 vs fused" : "p50 vs libtorch"},
                {},
                "Full step: " + (has_fused ? std::string("Beta-LSTM") : lstm.kind->name) + ", Beta cell probabilities, goal posterior and blended MLP (the Python reference: "
                "the networks only). Command: " + shell_join(argv_copy()) + "; commit " + git_commit() + "."};
  for (const auto& l : res)
    t.rows.push_back({l.name, std::to_string(l.steps), tables::fmt(l.p50, 2), tables::fmt(l.p99, 2), tables::fmt(l.max, 1),
                      l.steps ? tables::fmt(l.p50 / res[0].p50, 2) + "x" : l.note});
  std::fputs(t.markdown().c_str(), stdout);
  std::string js = t.json();
  if (!o.grasp_run.empty()) {
    // per-frame latency of one backend over the file's episodes (steps/10 frames after one warm-up episode)
    auto time_grasp = [&](runtime::GraspPredictor& gp) {
      std::vector<double> us;
      for (int pass = 0; static_cast<int64_t>(us.size()) < o.steps / 10; ++pass)
        for (const auto& ep : gs.episodes) {
          gp.reset();
          if (gp.needs_camera()) gp.set_camera(data::grasp_camera(ep));
          const int64_t px = ep.grasp.height * ep.grasp.width;
          for (int64_t f = 0; f < ep.num_samples(); ++f) {
            auto s = runtime::episode_sample(ep, f);
            const auto t0 = std::chrono::steady_clock::now();
            gp.step(s, ep.grasp.depth.data() + f * px, ep.grasp.height, ep.grasp.width);
            const double d = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
            if (pass > 0 || &ep != &gs.episodes.front()) us.push_back(d);
          }
          if (static_cast<int64_t>(us.size()) >= o.steps / 10) break;
        }
      std::sort(us.begin(), us.end());
      return us;
    };
    runtime::GraspPredictor& gp = *grasp.fused;
    const auto us = time_grasp(gp);
    const auto ul = time_grasp(*grasp.torch);
    const auto uo = time_grasp(*grasp.on_object);
    const auto mdn = runs::load_mdn_run(o.grasp_run);
    const auto& mo = mdn.cfg.model;
    const Latency py = grasp_reference(o, mdn, gp);
    const double p50 = us[us.size() / 2];
    tables::Table g{"Grasp predictor: latency per depth frame (" + std::to_string(gp.image()) + "x" +
                      std::to_string(gp.image()) + ", window " + std::to_string(gp.window()) + ", one thread)",
                  {"Path", "Frames", "p50 (us)", "p99 (us)", "max (us)", "p50 vs fused"},
                  {{mo.encoder ? "fused (im2col + sgemm CNN, fused LSTMs and dense; no allocation)"
                               : "fused (hand-only run: no CNN; fused LSTMs and dense; no allocation)",
                    std::to_string(us.size()),
                    tables::fmt(p50, 1), tables::fmt(us[std::min(us.size() - 1, us.size() * 99 / 100)], 1),
                    tables::fmt(us.back(), 1), "1.00x"},
                   {mo.encoder ? "libtorch modules (encoder CNN on the new frame, cached window features)"
                               : "libtorch modules (hand-only run: no encoder)",
                    std::to_string(ul.size()),
                    tables::fmt(ul[ul.size() / 2], 1), tables::fmt(ul[std::min(ul.size() - 1, ul.size() * 99 / 100)], 1),
                    tables::fmt(ul.back(), 1), tables::fmt(ul[ul.size() / 2] / p50, 2) + "x"},
                   {"fused + on-object point (libtorch encoder and decoder on every frame: predict --on-object)",
                    std::to_string(uo.size()), tables::fmt(uo[uo.size() / 2], 1),
                    tables::fmt(uo[std::min(uo.size() - 1, uo.size() * 99 / 100)], 1), tables::fmt(uo.back(), 1),
                    tables::fmt(uo[uo.size() / 2] / p50, 2) + "x"},
                   {py.name, std::to_string(py.steps), tables::fmt(py.p50, 1), tables::fmt(py.p99, 1), tables::fmt(py.max, 1),
                    py.steps ? tables::fmt(py.p50 / p50, 2) + "x" : py.note}},
                  "Command: " + shell_join(argv_copy()) + "; the Python reference runs the same networks on random frames (no depth scaling from uint16 "
                      "beyond /1000, no NaN checks)."};
    std::fputs(("\n" + g.markdown()).c_str(), stdout);
    js = "[" + js + ", " + g.json() + "]";
  }
  if (!o.out.empty()) write_file_atomic(o.out, js);
  return 0;
}

}  // namespace

void register_bench(CLI::App& app, Runner& run) {
  auto* cmd = app.add_subcommand("bench", "time the run-time predictor per step: fused vs libtorch vs PyTorch-Python");
  auto o = std::make_shared<BenchOptions>();
  cmd->add_option("-r,--run", o->run, "blended_mlp run folder")->required()->check(non_empty())->check(CLI::ExistingDirectory);
  cmd->add_option("-i,--input", o->input, "pick_place file whose test episodes are replayed")->required()->check(non_empty());
  cmd->add_option("-n,--steps", o->steps, "timed steps per path (>= 10000 for p99)")->check(int_range(100, 100000000));
  cmd->add_option("-o,--out", o->out, "also write the table as JSON here")->check(non_empty());
  auto* grasp_run = cmd->add_option("--grasp-run", o->grasp_run, "also time the grasp predictor of this lstm_mdn run folder")
                        ->check(non_empty())->check(CLI::ExistingDirectory);
  auto* grasp_input = cmd->add_option("--grasp-input", o->grasp_input, "grasp file replayed for --grasp-run (whole episodes, at least steps/10 frames)")
                          ->check(non_empty())
                          ->needs(grasp_run);
  grasp_run->needs(grasp_input);
  auto* python = cmd->add_option("--python", o->python,
                                 "Python interpreter with torch for the reference (default /usr/bin/python3: Debian "
                                 "python3-torch; given, it must import torch)")
                     ->check(non_empty());
  cmd->add_flag("--no-reference", o->no_reference, "leave out the PyTorch-Python reference rows")->excludes(python);
  cmd->callback([&run, o, python] {
    o->python_given = python->count() > 0;
    run = [o] { return run_bench(*o); };
  });
}

}  // namespace teleintent::cli
