// `teleintent predict`: run trained models at run time, one JSON line per
// sensor sample, from a recorded file (optionally at the recorded rate) or from
// JSON lines on stdin (another process drives it; protocol in
// docs/runtime.md). A blended_mlp run gives the target predictor (pick_place);
// an lstm_mdn run gives the grasp predictor (grasp files; depth frames).
#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <thread>

#include "common.h"
#include "teleintent/assist/runtime_assist.h"
#include "teleintent/core/json.h"
#include "teleintent/core/run_dir.h"
#include "teleintent/data/h5_store.h"
#include "teleintent/core/table.h"
#include "teleintent/baselines/grasp_ray.h"
#include "teleintent/runs/checkpoint.h"
#include "teleintent/runs/model_kinds.h"
#include "teleintent/runtime/grasp_predictor.h"
#include "teleintent/runtime/stdin_protocol.h"
#include "teleintent/runtime/target_predictor.h"

namespace teleintent::cli {

namespace {

namespace protocol = runtime::protocol;

struct PredictOptions {
  std::string run, input, backend = "auto";
  std::string assist, assist_output = "blended", assist_config;  // --assist ARBITRATION
  std::vector<std::string> episodes;
  bool realtime = false, on_object = false;
  int threads = 1;
};

using Clock = std::chrono::steady_clock;

// JSON has no NaN or Infinity: a non-finite output (a model overflowing) is
// an error line, never printed as a number.
template <class... V>
void require_finite(int64_t step, const V&... v) {
  if (!(std::isfinite(static_cast<double>(v)) && ...))
    throw DataError("step " + std::to_string(step) + ": the model produced a non-finite output (not printed)");
}

// -0 as 0: a command component that is zero prints as 0, not "-0" (x + 0.0
// is +0 for x = -0 under IEEE rounding; this file is not built with
// -fno-signed-zeros).
inline double pz(double x) { return x + 0.0; }

// One line per step, formatted into a fixed buffer (no allocation in the
// loop); `episode` must already be JSON-escaped; `a`: the arbitrated command
// of --assist (nullptr without).
void print_line(const std::string& episode, int64_t step, double time, const runtime::TargetPrediction& p,
                const assist::AssistCommand* a, double latency_us) {
  require_finite(step, time, p.alpha, p.beta);
  if (a) require_finite(step, a->alpha, a->u_operator.x, a->u_operator.y, a->u_robot.x, a->u_robot.y, a->u.x, a->u.y);
  for (int k = 0; k < p.K; ++k) require_finite(step, p.lstm_p[k], p.baseline_p[k], p.blended_p[k]);
  char buf[4096];
  const auto room = [&](int n) { return n < static_cast<int>(sizeof buf) ? sizeof buf - static_cast<size_t>(n) : 0; };
  int n = std::snprintf(buf, sizeof buf,
                        "{\"episode\": \"%s\", \"step\": %lld, \"time\": %.6f, \"stale\": %s, \"reason\": \"%s\", "
                        "\"alpha\": %.6g, \"beta\": %.6g",
                        episode.c_str(), static_cast<long long>(step), time, p.stale ? "true" : "false",
                        runtime::stale_reason_name(p.reason), p.alpha, p.beta);
  auto arr = [&](const char* key, const std::array<double, runtime::kMaxObjects>& v) {
    if (room(n)) n += std::snprintf(buf + n, room(n), ", \"%s\": [", key);
    for (int k = 0; k < p.K; ++k)
      if (room(n)) n += std::snprintf(buf + n, room(n), "%s%.6g", k ? ", " : "", v[k]);
    if (room(n)) n += std::snprintf(buf + n, room(n), "]");
  };
  arr("p_lstm", p.lstm_p);
  arr("p_baseline", p.baseline_p);
  arr("p_blended", p.blended_p);
  if (a && room(n))
    n += std::snprintf(buf + n, room(n),
                       ", \"assist\": {\"object\": %lld, \"alpha\": %.6g, \"u_operator\": [%.6g, %.6g], "
                       "\"u_robot\": [%.6g, %.6g], \"u\": [%.6g, %.6g]}",
                       static_cast<long long>(a->object), a->alpha, pz(a->u_operator.x), pz(a->u_operator.y),
                       pz(a->u_robot.x), pz(a->u_robot.y), pz(a->u.x), pz(a->u.y));
  if (room(n)) n += std::snprintf(buf + n, room(n), ", \"choice\": %d, \"latency_us\": %.2f}\n", p.choice, latency_us);
  if (!room(n)) throw DataError("predict: output line longer than " + std::to_string(sizeof buf) + " bytes (episode name too long?)");
  std::fputs(buf, stdout);
}

double us_since(Clock::time_point t0) { return std::chrono::duration<double, std::micro>(Clock::now() - t0).count(); }

// The episodes --episode names (all when none), checked against the file.
std::vector<const data::Episode*> pick_episodes(const data::Dataset& ds, const PredictOptions& o) {
  std::vector<const data::Episode*> eps;
  for (const auto& name : o.episodes) {
    const data::Episode* found = nullptr;
    for (const auto& e : ds.episodes)
      if (e.name == name) found = &e;
    if (!found) throw ConfigError("--episode: no episode '" + name + "' in " + o.input);
    eps.push_back(found);
  }
  if (o.episodes.empty())
    for (const auto& e : ds.episodes) eps.push_back(&e);
  return eps;
}

// Calls step(t) for every sample of `ep`, with --realtime at the recorded
// times, and reports how far the replay drifted from the episode's duration.
template <class Step>
void replay_episode(const data::Episode& ep, bool realtime, Step step) {
  const auto start = Clock::now();
  const double t0 = ep.time[0];
  for (int64_t t = 0; t < ep.num_samples(); ++t) {
    if (realtime)
      std::this_thread::sleep_until(start + std::chrono::duration_cast<Clock::duration>(
                                                std::chrono::duration<double>(ep.time[t] - t0)));
    step(t);
  }
  std::fflush(stdout);
  if (realtime) {
    const double wall = std::chrono::duration<double>(Clock::now() - start).count();
    const double dur = ep.time.back() - t0;
    spdlog::info("{}: {:.3f} s of samples replayed in {:.3f} s ({:+.2f} %)", ep.name, dur, wall,
                 dur > 0 ? 100.0 * (wall - dur) / dur : 0.0);
  }
}

// The stdin loop of both predictors: one JSON object per line
// (runtime/stdin_protocol.h), handle(message, type) answers it; a bad line is
// answered with {"error": ...} and counted, and the exit status is 3 when
// there was one.
template <class Handle>
int serve_lines(Handle handle) {
  int64_t errors = 0, line_no = 0;
  for (std::string line; std::getline(std::cin, line);) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    try {
      const auto m = protocol::parse_message(line, {"scene", "sample", "missing", "reset"});
      handle(m, protocol::message_type(m));
    } catch (const Error& e) {
      ++errors;
      std::printf("%s\n", protocol::error_reply(line_no, e.what()).c_str());
      spdlog::error("stdin line {}: {}", line_no, protocol::json_string(e.what()));
    } catch (const nlohmann::json::exception& e) {  // a field of an unexpected type the checks let through
      ++errors;
      std::printf("%s\n", protocol::error_reply(line_no, "bad value: " + json::error_text(e)).c_str());
      spdlog::error("stdin line {}: bad value: {}", line_no, protocol::json_string(json::error_text(e)));
    }
    std::fflush(stdout);
  }
  if (errors) throw DataError("stdin: " + std::to_string(errors) + " bad line(s), answered with {\"error\": ...}");
  return 0;
}

// Reads --input and checks that it holds the scenario the predictor replays.
data::Dataset read_input(const PredictOptions& o, data::Scenario want, const char* who) {
  auto ds = data::read_dataset(o.input, want == data::Scenario::kGrasp);
  if (ds.info.scenario != want)
    throw DataError(o.input + ": scenario is '" + data::scenario_name(ds.info.scenario) + "'; " + who + " replays " +
                    data::scenario_name(want) + " episodes");
  return ds;
}

// The arbiter of --assist ARBITRATION (nullptr without): the arbitration
// parameters and the operator model of --assist-config (the `assist`
// command's config format; default its built-in values).
std::unique_ptr<assist::RuntimeAssist> make_assist(const PredictOptions& o) {
  if (o.assist.empty()) return nullptr;
  return assist::make_runtime_assist(o.assist, o.assist_output, o.assist_config);
}

int replay_file(runtime::TargetPredictor& pr, assist::RuntimeAssist* ar, const PredictOptions& o) {
  const auto ds = read_input(o, data::Scenario::kPickPlace, "the target predictor");
  runs::warn_other_rate(pr.lstm_run(), pr.trained_rate_hz(), o.input, ds.info.rate_hz);
  for (const auto* ep : pick_episodes(ds, o)) {
    const std::string quoted = protocol::json_string(ep->name), name = quoted.substr(1, quoted.size() - 2);
    with_file(o.input, [&] { pr.reset(ep->scene); });
    if (ar) ar->reset(ep->scene);
    replay_episode(*ep, o.realtime, [&](int64_t t) {
      const auto s = runtime::episode_sample(*ep, t);
      const auto c0 = Clock::now();
      const auto& p = pr.step(s);
      const assist::AssistCommand* a = ar ? &ar->step(p, s) : nullptr;
      print_line(name, t, s.time, p, a, us_since(c0));
    });
  }
  return 0;
}

int serve_stdin(runtime::TargetPredictor& pr, assist::RuntimeAssist* ar) {
  data::Scene scene;
  bool have_scene = false;
  int64_t step = 0;
  protocol::SampleTimes times;
  return serve_lines([&](const protocol::Json& n, const std::string& type) {
    protocol::check_target_fields(n, ar != nullptr);
    if (type == "scene") {
      const data::Scene s = protocol::target_scene(n);
      pr.reset(s);
      if (ar) ar->reset(s);
      scene = s;
      have_scene = true;
      step = 0;
      times.reset();
      std::printf("{\"ok\": \"scene\", \"objects\": %zu}\n", s.objects.size());
    } else if (type == "reset") {
      if (!have_scene) throw DataError("reset before any scene");
      pr.reset(scene);
      if (ar) ar->reset(scene);
      step = 0;
      times.reset();
      std::printf("{\"ok\": \"reset\"}\n");
    } else if (type == "sample" || type == "missing") {
      if (!have_scene) throw DataError(type + " before any scene");
      const double time = times.next(n);
      const auto sample = type == "missing" ? runtime::HandSample{} : protocol::hand_sample(n, time);
      std::array<double, 2> u{};
      const bool commanded = ar && type == "sample" && protocol::operator_command(n, u);
      const sim::V2 command{u[0], u[1]};
      const auto c0 = Clock::now();
      const runtime::TargetPrediction* p = type == "missing" ? &pr.missing(time) : &pr.step(sample);
      const assist::AssistCommand* a = !ar                  ? nullptr
                                       : type == "missing" ? &ar->missing(*p, time)
                                                            : &ar->step(*p, sample, commanded ? &command : nullptr);
      print_line("stdin", step++, time, *p, a, us_since(c0));
    }
  });
}

// ---- grasp predictor ----

// One grasp line into a fixed buffer; `segment` is the mixture mean's segment
// (2 * object + 0 top | 1 side; -1 = a miss or no camera/scene known).
// With --on-object, `on_object` is the on-object point's segment (the mixture
// x decoded mask pixel of GraspPrediction::on_object), else -2: no field.
void print_grasp_line(const std::string& episode, int64_t step, double time, const runtime::GraspPrediction& p,
                      int segment, double latency_us, int on_object = -2) {
  require_finite(step, time, p.mean[0], p.mean[1], p.top[0], p.top[1], p.palm[0], p.palm[1], p.palm[2]);
  for (int k = 0; k < p.mixture.components(); ++k)
    require_finite(step, p.mixture.logits[k], p.mixture.mean[2 * k], p.mixture.mean[2 * k + 1], p.mixture.scale[2 * k],
                   p.mixture.scale[2 * k + 1]);
  char buf[4096];
  const auto room = [&](int n) { return n < static_cast<int>(sizeof buf) ? sizeof buf - static_cast<size_t>(n) : 0; };
  int n = std::snprintf(buf, sizeof buf,
                        "{\"episode\": \"%s\", \"step\": %lld, \"time\": %.6f, \"stale\": %s, \"reason\": \"%s\", "
                        "\"mean\": [%.3f, %.3f], \"top\": [%.3f, %.3f], \"segment\": %d, \"palm\": [%.6f, %.6f, %.6f]",
                        episode.c_str(), static_cast<long long>(step), time, p.stale ? "true" : "false",
                        runtime::stale_reason_name(p.reason), p.mean[0], p.mean[1], p.top[0], p.top[1], segment,
                        p.palm[0], p.palm[1], p.palm[2]);
  if (on_object != -2 && room(n)) {
    if (p.steps == 0) {  // nothing seen yet
      n += std::snprintf(buf + n, room(n), ", \"on_object\": null, \"on_object_segment\": -1");
    } else {
      require_finite(step, p.on_object[0], p.on_object[1]);
      n += std::snprintf(buf + n, room(n), ", \"on_object\": [%.3f, %.3f], \"on_object_segment\": %d", p.on_object[0],
                         p.on_object[1], on_object);
    }
  }
  const int K = p.mixture.components();
  double wsum = 0, wmax = -1e300;
  for (int k = 0; k < K; ++k) wmax = std::max(wmax, p.mixture.logits[k]);
  for (int k = 0; k < K; ++k) wsum += std::exp(p.mixture.logits[k] - wmax);
  if (room(n)) n += std::snprintf(buf + n, room(n), ", \"weights\": [");
  for (int k = 0; k < K && room(n); ++k)
    n += std::snprintf(buf + n, room(n), "%s%.6g", k ? ", " : "", std::exp(p.mixture.logits[k] - wmax) / wsum);
  if (room(n)) n += std::snprintf(buf + n, room(n), "], \"means\": [");
  for (int k = 0; k < K && room(n); ++k)
    n += std::snprintf(buf + n, room(n), "%s[%.3f, %.3f]", k ? ", " : "", p.mixture.mean[2 * k], p.mixture.mean[2 * k + 1]);
  if (room(n)) n += std::snprintf(buf + n, room(n), "], \"sd\": [");
  for (int k = 0; k < K && room(n); ++k)
    n += std::snprintf(buf + n, room(n), "%s[%.3f, %.3f]", k ? ", " : "", p.mixture.scale[2 * k], p.mixture.scale[2 * k + 1]);
  if (room(n)) n += std::snprintf(buf + n, room(n), "], \"latency_us\": %.2f}\n", latency_us);
  if (!room(n)) throw DataError("predict: output line longer than " + std::to_string(sizeof buf) + " bytes (episode name too long?)");
  std::fputs(buf, stdout);
}

int grasp_segment(const data::Episode* camera, const runtime::GraspPrediction& p) {
  if (!camera || p.steps == 0) return -1;
  return baselines::segment_from_pixel(*camera, p.mean[0], p.mean[1]);
}
// The on-object point's segment with --on-object (-2 = no field), as grasp_segment.
int on_object_segment(const runtime::GraspPredictor& gp, const data::Episode* camera, const runtime::GraspPrediction& p) {
  if (!gp.on_object()) return -2;
  if (!camera || p.steps == 0) return -1;
  return baselines::segment_from_pixel(*camera, p.on_object[0], p.on_object[1]);
}

int replay_grasp(runtime::GraspPredictor& gp, const PredictOptions& o) {
  const auto ds = read_input(o, data::Scenario::kGrasp, "the grasp predictor (an lstm_mdn run)");
  runs::warn_other_rate(gp.run_dir(), gp.trained_rate_hz(), o.input, ds.info.rate_hz);
  for (const auto* ep : pick_episodes(ds, o)) {
    if (ep->grasp.height != gp.image() || ep->grasp.width != gp.image())
      throw DataError(o.input + ": episode '" + ep->name + "': frames of " + std::to_string(ep->grasp.height) + "x" +
                      std::to_string(ep->grasp.width) + ", the model was trained on " + std::to_string(gp.image()) + "x" +
                      std::to_string(gp.image()));
    const std::string quoted = protocol::json_string(ep->name), name = quoted.substr(1, quoted.size() - 2);
    gp.reset();
    if (gp.needs_camera()) gp.set_camera(data::grasp_camera(*ep));
    const int64_t px = ep->grasp.height * ep->grasp.width;
    replay_episode(*ep, o.realtime, [&](int64_t t) {
      const auto s = runtime::episode_sample(*ep, t);
      const auto c0 = Clock::now();
      const auto& p = gp.step(s, ep->grasp.depth.data() + t * px, ep->grasp.height, ep->grasp.width);
      const double us = us_since(c0);
      print_grasp_line(name, t, s.time, p, grasp_segment(ep, p), us, on_object_segment(gp, ep, p));
    });
  }
  return 0;
}

int serve_grasp_stdin(runtime::GraspPredictor& gp) {
  // The scene and camera serve the segment of the prediction; a run on camera
  // hand features (the default) also needs the camera for its inputs.
  data::Episode camera;
  bool have_camera = false, started = false;
  int64_t step = 0;
  std::vector<uint8_t> bytes;
  std::vector<uint16_t> depth(static_cast<size_t>(gp.image() * gp.image()));
  protocol::SampleTimes times;
  return serve_lines([&](const protocol::Json& n, const std::string& type) {
    protocol::check_grasp_fields(n);
    if (type == "scene") {
      const data::Episode e = protocol::grasp_scene(n, gp.image(), have_camera);
      if (have_camera) {
        if (gp.needs_camera()) gp.set_camera(data::grasp_camera(e));
      } else if (gp.needs_camera()) {
        throw DataError("scene: 'K' and 'T_world_cam' missing; this run's hand features (camera) need the camera");
      }
      camera = e;
      gp.reset();
      started = true;
      step = 0;
      times.reset();
      std::printf("{\"ok\": \"scene\", \"objects\": %zu, \"camera\": %s}\n", e.scene.objects.size(),
                  have_camera ? "true" : "false");
    } else if (type == "reset") {
      gp.reset();
      started = true;
      step = 0;
      times.reset();
      std::printf("{\"ok\": \"reset\"}\n");
    } else if (type == "sample" || type == "missing") {
      if (!started) throw DataError(type + " before any scene or reset");
      const double time = times.next(n);
      const runtime::GraspPrediction* p;
      Clock::time_point c0;
      if (type == "missing") {
        c0 = Clock::now();
        p = &gp.missing(time);
      } else {
        const runtime::HandSample s = protocol::hand_sample(n, time);
        const uint16_t* frame = nullptr;
        int64_t h = 0, w = 0;
        if (n.contains("depth") && !n["depth"].is_null()) {
          protocol::depth_frame(n, gp.image(), bytes, depth);
          frame = depth.data();
          h = w = gp.image();
        }
        c0 = Clock::now();
        p = &gp.step(s, frame, h, w);  // no frame: held, flagged missing
      }
      const double us = us_since(c0);
      print_grasp_line("stdin", step++, time, *p, have_camera ? grasp_segment(&camera, *p) : -1, us,
                       on_object_segment(gp, have_camera ? &camera : nullptr, *p));
    }
  });
}

int run_predict(const PredictOptions& o) {
  logging::init("info");
  // options of a file replay mean nothing on stdin: an error, not ignored
  if (o.input == "-" && !o.episodes.empty())
    throw ConfigError("--episode: replays episodes of a file; with --input - the samples come from stdin");
  if (o.input == "-" && o.realtime)
    throw ConfigError("--realtime: replays a file at its recorded rate; with --input - stdin sets the pace");
  ThreadSettings ct;
  ct.intra_op = o.threads;
  ct.blas = 1;  // one meaning of --threads N everywhere: the torch pool (core/run_config.h)
  apply_thread_settings(ct);
  const std::string name = run_model_kind(o.run);
  const runs::ModelKind* kind = runs::lookup_model_kind(name);
  if (!kind || (kind->task != runs::ModelTask::kTargetBlend && kind->task != runs::ModelTask::kGraspMdn))
    throw ConfigError("--run " + o.run + ": a " + (name.empty() ? std::string("folder without a readable config.yaml naming model.kind") : name + " run") +
                      "; predict takes a " +
                      runs::kind_list(runs::ModelTask::kTargetBlend) + " run (target) or a " +
                      runs::kind_list(runs::ModelTask::kGraspMdn) + " run (grasp)");
  const runtime::Backend backend = runtime::parse_backend(o.backend, o.run);
  const char* backend_name = backend == runtime::Backend::kFused ? "fused" : "libtorch";
  if (kind->task == runs::ModelTask::kGraspMdn) {
    if (!o.assist.empty()) throw ConfigError("--assist: a target (blended_mlp) run drives assistance, not " + o.run);
    runtime::GraspPredictor gp(o.run, backend);
    if (o.on_object) gp.set_on_object(true);  // a mask-prior run has it on already (its prediction)
    spdlog::info("grasp predictor: {} ({}x{} frames, window {}, {} backend)", o.run, gp.image(), gp.image(), gp.window(),
                 backend_name);
    return o.input == "-" ? serve_grasp_stdin(gp) : replay_grasp(gp, o);
  }
  if (o.on_object) throw ConfigError("--on-object: the grasp predictor (an lstm_mdn run) has the on-object point, not " + o.run);
  const auto ar = make_assist(o);
  runtime::TargetPredictor pr(o.run, backend);
  spdlog::info("target predictor: {} (sequence run {}, look-back {}, {} objects, {} backend)", o.run, pr.lstm_run(),
               pr.lookback(), pr.num_objects(), backend_name);
  if (ar)
    spdlog::info("assist: {} arbitration on the {} output (docs/assist.md, \"At run time\")",
                 assist::arbitration_name(ar->arbitration()), assist::predictor_output_name(ar->output()));
  return o.input == "-" ? serve_stdin(pr, ar.get()) : replay_file(pr, ar.get(), o);
}

}  // namespace

void register_predict(CLI::App& app, Runner& run) {
  auto* cmd = app.add_subcommand("predict", "run the trained target-intent models sample by sample: one JSON line per step");
  auto o = std::make_shared<PredictOptions>();
  cmd->add_option("-r,--run", o->run,
                  "blended_mlp run folder (target predictor; its Beta-LSTM run is found from it) or lstm_mdn run folder "
                  "(grasp predictor)")
      ->required()
      ->check(non_empty())->check(CLI::ExistingDirectory);
  cmd->add_option("-i,--input", o->input, "schema-v1 file to replay (pick_place or grasp, as the run), or - for JSON lines on stdin")
      ->required()
      ->check(non_empty());
  cmd->add_option("-e,--episode", o->episodes, "replay only these episodes (repeatable; default all)");
  cmd->add_flag("--realtime", o->realtime, "replay at the recorded rate");
  cmd->add_flag("--on-object", o->on_object,
                "grasp runs: also decode each window's object mask and print the most probable grasp pixel on an object "
                "(\"on_object\", \"on_object_segment\"; the evaluation's network x encoder mask)");
  cmd->add_option("--backend", o->backend,
                  "auto (default: fused where the run's kind has it), fused, or libtorch (the modules' forward)")
      ->check(non_empty())->check(CLI::IsMember({"auto", "fused", "libtorch"}));
  cmd->add_option("--threads", o->threads, "compute threads (default 1: a control loop's core)")->check(int_range(1, 256));
  auto* assist = cmd->add_option("--assist", o->assist,
                  "also print the arbitrated command of shared autonomy per sample (\"assist\": docs/assist.md): "
                  "ramp, entropy, concentration or handover")
      ->check(non_empty())->check(CLI::IsMember(assist::arbitration_names()));
  cmd->add_option("--assist-output", o->assist_output, "the prediction that drives assistance: baseline, lstm or blended")
      ->check(non_empty())->check(CLI::IsMember({"baseline", "lstm", "blended"}))
      ->capture_default_str()
      ->needs(assist);
  cmd->add_option("--assist-config", o->assist_config,
                  "YAML in the assist command's format: assist.arbitration.* and sim.* (the operator's teleoperation "
                  "gain and duration model); default its built-in values")
      ->check(non_empty())->check(CLI::ExistingFile)
      ->needs(assist);
  cmd->callback([&run, o] { run = [o] { return run_predict(*o); }; });
}

}  // namespace teleintent::cli
