// Run-time target predictor: fused kernels against libtorch and the offline
// evaluation path, no allocation per step, stale-sample handling, and the
// `predict` command (file replay and the stdin protocol).
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <tuple>

#include "teleintent/data/h5_store.h"
#include "teleintent/runtime/fused.h"
#include "teleintent/runtime/target_predictor.h"
#include "teleintent/train/beta_seq_task.h"
#include "teleintent/train/blended_task.h"
#include "test_util.h"

// Counting global operator new (only while g_counting is set on this thread).
namespace {
std::atomic<long> g_news{0};
thread_local bool g_counting = false;
}  // namespace
void* operator new(std::size_t n) {
  if (g_counting) ++g_news;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
// noinline: inlined, GCC 12 sees free() on the result of operator new and
// warns (-Wmismatched-new-delete), though this operator new is malloc.
[[gnu::noinline]] void operator delete(void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, std::size_t) noexcept { std::free(p); }

using namespace teleintent;
using testutil::run_cli;
namespace fs = std::filesystem;

namespace {

// Tiny trained runs (a sequence model of `kind`, configs/models/KIND.yaml,
// with look-back `lookback` + blended MLP) on a 60-episode file, made once per
// kind and look-back for all test cases.
struct Trained {
  std::string file, blended, residual;  // blended: the shipped config (combine pool); residual: combine residual
};
const Trained& trained(int lookback, const std::string& kind = "beta_lstm") {
  static testutil::TempDir dir;
  static std::map<std::string, Trained> made;
  const std::string key = kind + std::to_string(lookback);
  auto it = made.find(key);
  if (it != made.end()) return it->second;
  Trained t;
  t.file = dir / "pp.h5";
  if (!fs::exists(t.file))
    REQUIRE(run_cli("simulate -q --set sim.episodes=60 --set sim.splits.test_per_group=2 --set run_folder=false --out " +
                    t.file).status == 0);
  const std::string runs = dir / ("runs_" + key);
  auto r = run_cli("train -q --config configs/models/" + kind + ".yaml --set data.file=" + t.file + " --set runs_dir=" + runs +
                   " --set train.epochs=2 --set model.hidden=24 --set model.dense1=12 --set model.dense2=6"
                   " --set data.lookback=" + std::to_string(lookback));
  INFO(r.err);
  REQUIRE(r.status == 0);
  r = run_cli("train -q --config configs/models/blended_mlp.yaml --set runs_dir=" + runs + " --set train.epochs=2" +
              " --set blend.lstm_run=latest:" + kind);
  INFO(r.err);
  REQUIRE(r.status == 0);
  t.blended = testutil::only_run(runs, "blended_mlp-");
  r = run_cli("train -q --config configs/models/blended_mlp.yaml --set runs_dir=" + runs + " --set train.epochs=2" +
              " --set name=blended_residual --set model.combine=residual --set blend.lstm_run=latest:" + kind);
  INFO(r.err);
  REQUIRE(r.status == 0);
  t.residual = testutil::only_run(runs, "blended_residual-");
  return made[key] = t;
}

// Test episode `name` with every sample tracked (as offline), and what the
// offline evaluation computes for it: the Beta track, the blended inputs and
// the blended probabilities.
struct Offline {
  data::Episode ep;
  runs::BetaTrack track;
  runs::BlendInputs in;
  std::vector<double> pb;
};
Offline offline(const data::Dataset& ds, const std::string& name, runs::BetaSeqRun& seq, runs::BlendedRun& blend) {
  Offline o;
  for (const auto& e : ds.episodes)
    if (e.name == name) o.ep = e;
  std::fill(o.ep.hand_tracked.begin(), o.ep.hand_tracked.end(), 1);
  const auto& dc = seq.cfg.data;
  const auto prep = runs::prepare_episodes({&o.ep}, dc.features, seq.norm, dc.C, dc.k_max);
  o.track = runs::predict_beta(seq, prep)[0];
  o.in = runs::blend_inputs(prep[0], o.track, blend.baseline_beta, blend.cfg.blend.max_obstacles, dc.k_max);
  o.pb = runs::predict_blended(blend, o.in);
  return o;
}

}  // namespace

TEST_CASE("fast exp, sigmoid and tanh are accurate over the whole float range", "[runtime]") {
  double worst = 0;
  for (double xd = -87.0; xd <= 88.0; xd += 0.0137) {
    const float x = static_cast<float>(xd);  // compare at the float input itself
    const double e = std::exp(static_cast<double>(x));
    worst = std::max(worst, std::abs(runtime::fast_exp(x) - e) / e);
  }
  CHECK(worst < 3e-7);
  float v[5] = {-50.f, -1.f, 0.f, 1e-4f, 30.f};
  float w[5];
  std::copy(v, v + 5, w);
  runtime::sigmoid_inplace(v, 5);
  runtime::tanh_inplace(w, 5);
  for (int i = 0; i < 5; ++i) {
    const double x = std::array<double, 5>{-50, -1, 0, 1e-4, 30}[i];
    CHECK(v[i] == Approx(1 / (1 + std::exp(-x))).margin(1e-7));
    CHECK(w[i] == Approx(std::tanh(x)).margin(2e-7));
  }
}

TEST_CASE("the fused LSTM and dense layers match libtorch", "[runtime]") {
  torch::manual_seed(3);
  torch::nn::LSTM lstm(torch::nn::LSTMOptions(5, 16).batch_first(true));
  torch::nn::Linear fc(16, 4);
  const auto x = torch::randn({1, 9, 5});
  const auto ref = std::get<0>(lstm->forward(x)).squeeze(0);  // (9, 16)
  auto get = [&](const char* n) { return lstm->named_parameters()[n].detach().contiguous(); };
  const auto wih = get("weight_ih_l0"), whh = get("weight_hh_l0"), bih = get("bias_ih_l0"), bhh = get("bias_hh_l0");
  runtime::FusedLstm f(5, 16, wih.data_ptr<float>(), whh.data_ptr<float>(), bih.data_ptr<float>(), bhh.data_ptr<float>(), 3);
  f.reset_all();
  double worst = 0;
  for (int t = 0; t < 9; ++t) {
    f.step(x[0][t].contiguous().data_ptr<float>(), 3);  // three identical slots
    for (int s = 0; s < 3; ++s)
      for (int k = 0; k < 16; ++k) worst = std::max(worst, double(std::abs(f.h(s)[k] - ref[t][k].item<float>())));
  }
  CHECK(worst < 1e-6);
  const auto w = fc->weight.detach().contiguous(), b = fc->bias.detach().contiguous();
  runtime::FusedDense d(16, 4, w.data_ptr<float>(), b.data_ptr<float>(), true);
  float y[4];
  const auto h = ref[8].contiguous();
  d.forward(h.data_ptr<float>(), y);
  const auto yr = torch::relu(fc(ref[8]));
  for (int k = 0; k < 4; ++k) CHECK(y[k] == Approx(yr[k].item<float>()).margin(1e-6));
}

TEST_CASE("the run-time predictor matches libtorch and the offline evaluation on recorded episodes", "[runtime]") {
  for (const auto& [lookback, pool] : std::vector<std::pair<int, bool>>{{7, true}, {0, true}, {7, false}}) {
    INFO("look-back " << lookback << (pool ? ", pooling blender" : ", residual blender"));
    const auto& tr = trained(lookback);
    const std::string& bdir = pool ? tr.blended : tr.residual;
    runtime::TargetPredictor fused(bdir, runtime::Backend::kFused), lt(bdir, runtime::Backend::kLibtorch);
    CHECK(fused.lookback() == lookback);
    auto ds = data::read_dataset(tr.file, false);
    auto blend = runs::load_blended_run(bdir);
    CHECK(blend.model->options.pool() == pool);
    auto lstm = runs::load_beta_seq_run(blend.lstm_run);
    double raw_diff = 0, alpha_rel = 0, p_diff = 0;
    int64_t steps = 0;
    for (const auto& name : ds.splits.test) {
      const auto ref = offline(ds, name, lstm, blend);
      const auto& ep = ref.ep;
      const auto& in = ref.in;
      const auto& pb = ref.pb;
      const auto& track = ref.track;
      fused.reset(ep.scene);
      lt.reset(ep.scene);
      for (int64_t t = 0; t < ep.num_samples(); ++t, ++steps) {
        const auto s = runtime::episode_sample(ep, t);
        const auto& a = fused.step(s);
        const auto& b = lt.step(s);
        REQUIRE_FALSE(a.stale);
        for (int k = 0; k < 2; ++k) raw_diff = std::max(raw_diff, double(std::abs(a.raw[k] - b.raw[k])));
        alpha_rel = std::max(alpha_rel, std::abs(a.alpha - track.alpha[t]) / track.alpha[t]);
        alpha_rel = std::max(alpha_rel, std::abs(a.beta - track.beta[t]) / track.beta[t]);
        for (int k = 0; k < a.K; ++k) {
          p_diff = std::max(p_diff, std::abs(a.blended_p[k] - pb[t * a.K + k]));
          p_diff = std::max(p_diff, std::abs(a.lstm_p[k] - in.lstm_p[t * a.K + k]));
          CHECK(a.baseline_p[k] == Approx(in.base_p[t * a.K + k]).margin(1e-12));
        }
      }
    }
    CHECK(steps > 1000);
    CHECK(raw_diff <= 1e-5);   // fused vs libtorch forward
    CHECK(alpha_rel <= 1e-5);  // vs the offline Beta track
    CHECK(p_diff <= 1e-5);     // cell and blended probabilities vs the offline evaluation
  }
}

TEST_CASE("a Beta-GRU run predicts at run time through libtorch as the offline evaluation does", "[runtime]") {
  for (int lookback : {7, 0}) {  // windows, and the recurrent state carried over the whole prefix
    INFO("look-back " << lookback);
    const auto& tr = trained(lookback, "beta_gru");
    CHECK(runtime::default_backend(tr.blended) == runtime::Backend::kLibtorch);
    CHECK_THROWS_WITH(runtime::TargetPredictor(tr.blended, runtime::Backend::kFused),
                      Catch::Contains("a beta_gru run has no fused run-time path"));
    runtime::TargetPredictor lt(tr.blended, runtime::Backend::kLibtorch);
    auto ds = data::read_dataset(tr.file, false);
    auto blend = runs::load_blended_run(tr.blended);
    auto gru = runs::load_beta_seq_run(blend.lstm_run);
    REQUIRE(gru.kind->name == "beta_gru");
    double alpha_rel = 0, p_diff = 0;
    int64_t steps = 0;
    for (const auto& name : ds.splits.test) {
      const auto ref = offline(ds, name, gru, blend);
      const auto& ep = ref.ep;
      const auto& pb = ref.pb;
      const auto& track = ref.track;
      lt.reset(ep.scene);
      for (int64_t t = 0; t < ep.num_samples(); ++t, ++steps) {
        const auto& a = lt.step(runtime::episode_sample(ep, t));
        REQUIRE_FALSE(a.stale);
        alpha_rel = std::max(alpha_rel, std::abs(a.alpha - track.alpha[t]) / track.alpha[t]);
        alpha_rel = std::max(alpha_rel, std::abs(a.beta - track.beta[t]) / track.beta[t]);
        for (int k = 0; k < a.K; ++k) p_diff = std::max(p_diff, std::abs(a.blended_p[k] - pb[t * a.K + k]));
      }
    }
    CHECK(steps > 1000);
    CHECK(alpha_rel <= 1e-5);
    CHECK(p_diff <= 1e-5);
  }
}

TEST_CASE("a step allocates nothing after warm-up", "[runtime]") {
  for (int lookback : {7, 0}) {
    const auto& tr = trained(lookback);
    runtime::TargetPredictor pr(tr.blended, runtime::Backend::kFused);
    const auto ds = data::read_dataset(tr.file, false);
    const auto& ep = ds.episodes[0];
    pr.reset(ep.scene);
    std::vector<runtime::HandSample> samples;
    for (int64_t t = 0; t < 1050; ++t) samples.push_back(runtime::episode_sample(ep, t % ep.num_samples()));
    for (int64_t t = 0; t < 1050; ++t) samples[t].time = 0.01 * t, samples[t].tracked = true;
    samples[700].velocity[1] = NAN;  // a held step is allocation-free too
    for (int t = 0; t < 50; ++t) pr.step(samples[t]);
    g_news = 0;
    g_counting = true;
    for (int t = 50; t < 1050; ++t) pr.step(samples[t]);
    g_counting = false;
    CHECK(g_news.load() == 0);
    CHECK(pr.last().steps == 1049);  // 50 + 1000 - the held one
  }
}

TEST_CASE("bad samples are held and flagged stale, and the models recover", "[runtime]") {
  const auto& tr = trained(7);
  runtime::TargetPredictor pr(tr.blended, runtime::Backend::kFused);
  const auto ds = data::read_dataset(tr.file, false);
  const auto& ep = ds.episodes[1];
  CHECK_THROWS_AS(pr.step(runtime::episode_sample(ep, 0)), Error);  // no scene yet
  auto flat = ep.scene;  // a degenerate object line would give NaN probabilities
  flat.line[1] = flat.line[0];
  CHECK_THROWS_WITH(pr.reset(flat), Catch::Contains("two distinct, finite ends"));
  pr.reset(ep.scene);
  CHECK(pr.last().stale);
  CHECK(pr.last().reason == runtime::StaleReason::kNoSample);
  auto s = runtime::episode_sample(ep, 0);
  s.tracked = true;
  const auto first = pr.step(s);
  CHECK_FALSE(first.stale);
  auto bad = runtime::episode_sample(ep, 1);
  bad.tracked = true;
  bad.velocity[0] = NAN;  // hand_velocity is in every shipped feature set
  auto held = pr.step(bad);
  CHECK(held.stale);
  CHECK(held.reason == runtime::StaleReason::kNan);
  CHECK(held.alpha == first.alpha);
  CHECK(held.steps == 1);
  bad = runtime::episode_sample(ep, 1);
  bad.tracked = false;
  CHECK(pr.step(bad).reason == runtime::StaleReason::kUntracked);
  CHECK(pr.missing(ep.time[1]).reason == runtime::StaleReason::kMissing);
  auto late = runtime::episode_sample(ep, 0);
  late.tracked = true;
  CHECK(pr.step(late).reason == runtime::StaleReason::kLate);
  auto ok = runtime::episode_sample(ep, 2);
  ok.tracked = true;
  const auto& back = pr.step(ok);
  CHECK_FALSE(back.stale);
  CHECK(back.steps == 2);
  // the simulator's dropout model: every untracked sample is flagged, every tracked one predicts
  int64_t untracked = 0, stale = 0, samples = 0;
  for (const auto& e : ds.episodes) {
    pr.reset(e.scene);
    for (int64_t t = 0; t < e.num_samples(); ++t, ++samples) {
      untracked += e.hand_tracked[t] == 0;
      stale += pr.step(runtime::episode_sample(e, t)).stale;
    }
  }
  CHECK(untracked > 0);
  CHECK(stale == untracked);
  // a scene with another object count is refused
  data::Scene two = ep.scene;
  two.objects.pop_back();
  CHECK_THROWS_AS(pr.reset(two), DataError);
}

TEST_CASE("bench times the target predictor and checks every input and --out before the first timing", "[runtime]") {
  const auto& tr = trained(7);
  testutil::TempDir t;
  const std::string plain = "bench --run " + tr.blended + " --input " + tr.file + " --steps 200";
  const std::string bench = plain + " --no-reference";
  auto r = run_cli(bench + " --out " + (t / "bench.json"));
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("| fused kernels (teleintent) | 200 |"));
  CHECK_THAT(r.out, Catch::Contains("not run (--no-reference)"));
  CHECK_THAT(r.out, Catch::Contains("bench --run " + tr.blended + " --input " + tr.file + " --steps 200 --no-reference --out"));
  CHECK_THAT(testutil::read_file(t / "bench.json"), Catch::Contains("\"p99 (us)\""));
  fs::create_directories(t / "folder");
  const std::vector<std::tuple<std::string, int, std::string>> cases = {
      {" --out " + (t / "folder"), 4, (t / "folder") + ": exists and is not a regular file"},
      {" --out " + (t / "none/b.json"), 4, (t / "none/b.json") + ": its folder " + (t / "none") + " does not exist"},
      {" --steps abc", 2, "--steps: expected an integer in [100, 100000000], got 'abc'"},
  };
  // a --python given must import torch, checked before the first timing
  const std::vector<std::tuple<std::string, int, std::string>> python_cases = {
      {" --python ''", 2, "--python"},
      {" --python /bin/false", 2, "--python /bin/false: cannot import torch (exit status 1, no output)"},
      {" --python /bin/true", 2, "--python /bin/true: expected a Python interpreter that imports torch (it exited 0"},
      {" --python /nonexistent/python", 2, "--python /nonexistent/python: expected an executable Python interpreter"},
      {" --python " + (t / "folder"), 2, "expected an executable Python interpreter"},
      {" --python /bin/false --no-reference", 2, "excludes"},
      // a target run given as the grasp run, and a grasp file whose frames the grasp model does not take
      {" --grasp-run " + tr.blended + " --grasp-input " + testutil::fixture("h5/good/grasp_small.h5"), 2,
       "expected a grasp"},
  };
  for (const auto& [args, status, message] : cases) {
    INFO(args);
    r = run_cli(bench + args);
    CHECK(r.status == status);
    CHECK_THAT(r.err, Catch::Contains(message));
    CHECK(r.out.empty());  // nothing timed, no table printed
  }
  for (const auto& [args, status, message] : python_cases) {
    INFO(args);
    r = run_cli(plain + args);
    CHECK(r.status == status);
    CHECK_THAT(r.err, Catch::Contains(message));
    CHECK(r.out.empty());
  }
}

TEST_CASE("predict replays episodes and serves JSON lines on stdin", "[runtime]") {
  const auto& tr = trained(7);
  const auto ds = data::read_dataset(tr.file, false);
  const auto& ep = ds.episodes[2];
  auto r = run_cli("predict --run " + tr.blended + " --input " + tr.file + " --episode " + ep.name);
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK(std::count(r.out.begin(), r.out.end(), '\n') == ep.num_samples());
  CHECK_THAT(r.out, Catch::Contains("\"episode\": \"" + ep.name + "\", \"step\": 0,"));
  CHECK_THAT(r.out, Catch::Contains("\"p_blended\": ["));
  CHECK_THAT(r.out, Catch::Contains("\"latency_us\": "));
  r = run_cli("predict --run " + tr.blended + " --input " + tr.file + " --episode nope");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("--episode"));
  // stdin: a scene, two samples, a missing one, a bad line, a reset
  testutil::TempDir t;
  const auto& o = ep.scene.objects;
  std::string scene = "{\"type\": \"scene\", \"objects\": [";
  for (size_t k = 0; k < o.size(); ++k)
    scene += (k ? ", [" : "[") + std::to_string(o[k].x) + ", " + std::to_string(o[k].y) + ", " + std::to_string(o[k].radius) + "]";
  scene += "], \"obstacles\": [], \"line\": [[" + std::to_string(ep.scene.line[0][0]) + ", " +
           std::to_string(ep.scene.line[0][1]) + "], [" + std::to_string(ep.scene.line[1][0]) + ", " +
           std::to_string(ep.scene.line[1][1]) + "]], \"start\": [" + std::to_string(ep.scene.start[0]) + ", " +
           std::to_string(ep.scene.start[1]) + "]}\n";
  const std::string sample = "{\"type\": \"sample\", \"time\": %T, \"grab\": 0, \"velocity\": [0.1, 0, 0], \"position\": "
                             "[0, 0.2, 0], \"effector\": [0.0, 0.0, 0.1]}\n";
  auto at = [&](const char* time) {
    std::string s = sample;
    return s.replace(s.find("%T"), 2, time);
  };
  testutil::write_file(t / "in.jsonl", scene + at("0.0") + at("0.0167") + "{\"type\": \"missing\", \"time\": 0.033}\n" +
                                           "{\"type\": \"sample\", \"time\": 0.05}\nnot json at all: [\n" +
                                           "{\"type\": \"reset\"}\n" + at("0.0") + at("0.0") +
                                           "{\"type\": \"sample\", \"time\": 0.1, \"gab\": 1}\n");
  r = run_cli("predict --run " + tr.blended + " --input - < " + (t / "in.jsonl"));
  CHECK(r.status == 3);  // bad lines answered, then a non-zero exit at EOF
  CHECK_THAT(r.out, Catch::Contains("{\"ok\": \"scene\", \"objects\": 3}"));
  CHECK_THAT(r.out, Catch::Contains("\"step\": 1, \"time\": 0.016700, \"stale\": false"));
  CHECK_THAT(r.out, Catch::Contains("\"stale\": true, \"reason\": \"missing\""));
  CHECK_THAT(r.out, Catch::Contains("\"stale\": true, \"reason\": \"nan\""));  // a sample without hand fields
  CHECK_THAT(r.out, Catch::Contains("{\"error\": \"line 6: not a JSON object"));
  CHECK_THAT(r.out, Catch::Contains("{\"ok\": \"reset\"}"));
  // after the reset, times start again, but must increase; a misspelt field is refused, not ignored
  CHECK_THAT(r.out, Catch::Contains("{\"error\": \"line 9: 'time': expected more than the previous sample's 0.0"));
  CHECK_THAT(r.out, Catch::Contains("{\"error\": \"line 10: sample: unknown field \\\"gab\\\" (expected time, grab,"));
  CHECK(std::count(r.out.begin(), r.out.end(), '\n') == 10);
  CHECK_THAT(r.err, Catch::Contains("3 bad line"));
  // --assist: the arbitrated command per sample; the operator's command from the
  // hand velocity (gain 2: world (0.2, 0)) or the sample's "command"
  std::string commanded = at("0.0167");
  commanded.replace(commanded.rfind('}'), 1, ", \"command\": [0.3, -0.1]}");
  std::string bad_command = at("0.05");
  bad_command.replace(bad_command.rfind('}'), 1, ", \"command\": [0.3, \"x\"]}");
  testutil::write_file(t / "assist.jsonl", scene + at("0.0") + commanded + "{\"type\": \"missing\", \"time\": 0.033}\n" +
                                               bad_command);
  r = run_cli("predict --run " + tr.blended + " --input - --assist ramp < " + (t / "assist.jsonl"));
  INFO(r.out << r.err);
  CHECK(r.status == 3);
  CHECK_THAT(r.out, Catch::Contains("\"step\": 0,") && Catch::Contains("\"u_operator\": [0.2, 0]"));
  CHECK_THAT(r.out, Catch::Contains("\"u_operator\": [0.3, -0.1]"));
  CHECK_THAT(r.out, Catch::Contains("\"u_operator\": [0, 0], \"u_robot\": [0, 0], \"u\": [0, 0]"));  // missing
  CHECK_THAT(r.out, Catch::Contains("{\"error\": \"line 5: 'command[1]'"));
  CHECK_THAT(r.out, !Catch::Contains("-0,") && !Catch::Contains("-0]"));  // a zero component prints as 0
  // without --assist nothing reads a sample's command: refused like any field the sample does not take
  r = run_cli("predict --run " + tr.blended + " --input - < " + (t / "assist.jsonl"));
  CHECK(r.status == 3);
  CHECK_THAT(r.out, Catch::Contains("{\"error\": \"line 3: sample: unknown field \\\"command\\\" (expected time, grab,"));
  // a file replay's options on stdin are refused, not ignored; a missing line's errors say "missing"
  r = run_cli("predict --run " + tr.blended + " --input - --episode " + ep.name + " < /dev/null");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("--episode: replays episodes of a file; with --input - the samples come from stdin"));
  r = run_cli("predict --run " + tr.blended + " --input - --realtime < /dev/null");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("--realtime: replays a file at its recorded rate"));
  testutil::write_file(t / "missing.jsonl", "{\"type\": \"missing\", \"time\": 0}\n" + scene + "{\"type\": \"missing\"}\n");
  r = run_cli("predict --run " + tr.blended + " --input - < " + (t / "missing.jsonl"));
  CHECK(r.status == 3);
  CHECK_THAT(r.out, Catch::Contains("{\"error\": \"line 1: missing before any scene\"}") &&
                        Catch::Contains("{\"error\": \"line 3: missing: 'time' missing\"}"));
  r = run_cli("predict --run " + tr.blended + " --input " + tr.file + " --episode " + ep.name + " --assist entropy");
  REQUIRE(r.status == 0);
  CHECK(std::count(r.out.begin(), r.out.end(), '\n') == ep.num_samples());
  CHECK_THAT(r.out, Catch::Contains("\"assist\": {\"object\": "));
  r = run_cli("predict --run " + tr.blended + " --input " + tr.file + " --episode " + ep.name + " --assist handover");
  REQUIRE(r.status == 0);
  CHECK(std::count(r.out.begin(), r.out.end(), '\n') == ep.num_samples());
  CHECK_THAT(r.out, Catch::Contains("\"assist\": {\"object\": ") && Catch::Contains("\"alpha\": 0,"));
  testutil::write_file(t / "bad_handover.yaml", "assist:\n  arbitration:\n    veto_s: -1\n");
  r = run_cli("predict --run " + tr.blended + " --input " + tr.file + " --assist handover --assist-config " +
              (t / "bad_handover.yaml"));
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("assist.arbitration.veto_s"));
  r = run_cli("predict --run " + tr.blended + " --input " + tr.file + " --on-object");  // a grasp option
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("--on-object: the grasp predictor (an lstm_mdn run) has the on-object point"));
  r = run_cli("predict --run " + tr.blended + " --input " + tr.file + " --assist max");
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("--assist"));
  testutil::write_file(t / "bad_assist.yaml", "assist:\n  arbitration:\n    p_lo: 2\n");
  r = run_cli("predict --run " + tr.blended + " --input " + tr.file + " --assist ramp --assist-config " + (t / "bad_assist.yaml"));
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("assist.arbitration.p_lo"));
}

TEST_CASE("predict --realtime replays at the recorded rate", "[runtime]") {
  const auto& tr = trained(7);
  const auto ds = data::read_dataset(tr.file, false);
  const auto& ep = ds.episodes[3];
  const auto t0 = std::chrono::steady_clock::now();
  const auto r = run_cli("predict --realtime --run " + tr.blended + " --input " + tr.file + " --episode " + ep.name);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  REQUIRE(r.status == 0);
  CHECK(wall >= ep.time.back() - ep.time[0]);  // never faster than recorded
  CHECK_THAT(r.err, Catch::Contains("of samples replayed in"));
}

// The number after `label` on the first line of `text` that starts with it (NaN when none).
static double figure_after(const std::string& text, const std::string& label) {
  for (size_t at = text.find(label); at != std::string::npos; at = text.find(label, at + 1))
    if (at == 0 || text[at - 1] == '\n') {
      const size_t digit = text.find_first_of("0123456789", at + label.size());
      return digit == std::string::npos ? std::nan("") : std::stod(text.substr(digit));
    }
  return std::nan("");
}

TEST_CASE("scripts/target_ensemble.py: one pair twice is its own ensemble, and scores what eval scores", "[runtime]") {
  if (testutil::run_program("/usr/bin/python3 -c 'import h5py, numpy'").status != 0) {
    WARN("not checked: /usr/bin/python3 lacks h5py or numpy (scripts/setup.sh --bench installs them)");
    return;
  }
  const auto& tr = trained(7);
  const std::string runs = fs::path(tr.blended).parent_path().string();
  const std::string bin = "TELEINTENT_BIN='" + std::string(TELEINTENT_CLI) + "' ";
  auto r = testutil::run_program(bin + "/usr/bin/python3 scripts/target_ensemble.py '" + tr.file + "' '" + runs + "' '" + runs + "'");
  INFO(r.out << r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("60 episodes, 2 members"));
  const std::string member = fs::path(runs).filename().string();
  const double lstm = figure_after(r.out, "  lstm " + member), blended = figure_after(r.out, "  blended " + member);
  CHECK(figure_after(r.out, "  lstm ensemble, mean") == lstm);
  CHECK(figure_after(r.out, "  lstm ensemble, geometric") == lstm);
  CHECK(figure_after(r.out, "  blended ensemble, mean") == blended);
  CHECK(figure_after(r.out, "  blended ensemble, geometric") == blended);
  // the same models scored by eval over the same episodes (its reach and replay may differ by a sample)
  testutil::TempDir t;
  const auto ev = run_cli("eval --config configs/eval/pick_place.yaml --set runs_dir=" + (t / "runs") + " --set eval.file=" +
                          tr.file + " --set eval.split=all --set eval.plots=false --set eval.blended_run=" + tr.blended +
                          " --set eval.lstm_run=" + testutil::only_run(runs, "beta_lstm-"));
  INFO(ev.out << ev.err);
  REQUIRE(ev.status == 0);
  CHECK(figure_after(r.out, "  baseline") == Approx(figure_after(ev.out, "Baseline method  correct")).margin(0.5));
  CHECK(lstm == Approx(figure_after(ev.out, "LSTM model       correct")).margin(0.5));
  CHECK(blended == Approx(figure_after(ev.out, "Blended model    correct")).margin(0.5));
  // refusals: one line, exit 1
  r = testutil::run_program(bin + "/usr/bin/python3 scripts/target_ensemble.py '" + tr.file + "' '" + std::string(t / "runs") + "'");
  CHECK(r.status == 1);
  CHECK_THAT(r.err, Catch::Contains("no blended_mlp-* run"));
  r = testutil::run_program(bin + "/usr/bin/python3 scripts/target_ensemble.py '" + (t / "none.h5") + "' '" + runs + "'");
  CHECK(r.status == 1);
  CHECK_THAT(r.err, Catch::Contains("none.h5: not a readable pick_place file"));
}

#include "teleintent/baselines/grasp_ray.h"
#include "teleintent/runtime/grasp_predictor.h"
#include "teleintent/train/mdn_task.h"

TEST_CASE("the run-time grasp predictor matches the offline LSTM-MDN frame by frame", "[runtime]") {
  testutil::TempDir t;
  REQUIRE(run_cli("simulate -q --config configs/sim/grasp.yaml --set sim.scenes=3 --set sim.splits.test_scenes=1 "
                  "--set sim.splits.val_scenes=1 --set run_folder=false --out " + (t / "g.h5")).status == 0);
  const std::string mdn_dir = testutil::train_tiny_grasp(t / "g.h5", t / "runs");
  runtime::GraspPredictor gp(mdn_dir);
  CHECK(gp.window() == 7);
  auto run = runs::load_mdn_run(mdn_dir);
  auto ds = data::read_dataset(t / "g.h5", true);
  // the default hand features need the camera: without it every frame is held
  REQUIRE(gp.needs_camera());
  CHECK(gp.step(runtime::episode_sample(ds.episodes[0], 0), ds.episodes[0].grasp.depth.data(), gp.image(), gp.image()).reason ==
        runtime::StaleReason::kNoCamera);
  auto zero_k = data::grasp_camera(ds.episodes[0]);
  zero_k.K.fill(0.f);
  CHECK_THROWS_WITH(gp.set_camera(zero_k), Catch::Contains("fx, fy > 0"));
  const auto test_cam = data::grasp_camera(ds.episodes[std::stoi(ds.splits.test[0].substr(3))]);
  gp.set_camera(test_cam);  // the one test scene's camera (a pose per scene)
  double mean_diff = 0, palm_diff = 0;
  for (const auto& name : ds.splits.test) {
    data::Episode ep;
    for (const auto& e : ds.episodes)
      if (e.name == name) ep = e;
    std::fill(ep.hand_tracked.begin(), ep.hand_tracked.end(), 1);
    const auto in = runs::cached_mdn_episodes(run.autoencoder, {&ep}, run.cfg.data.hand_set());
    const auto tr = runs::predict_mdn(run, in[0]);
    const auto head = dist::mdn_head(tr.raw, run.cfg.model.components, run.cfg.model.scale_floor);
    gp.reset();
    const int64_t px = ep.grasp.height * ep.grasp.width;
    for (int64_t s = 0; s < ep.num_samples(); ++s) {
      const auto& p = gp.step(runtime::episode_sample(ep, s), ep.grasp.depth.data() + s * px, ep.grasp.height, ep.grasp.width);
      REQUIRE_FALSE(p.stale);
      const auto m = dist::to_mixture(head, s).mean_point();
      mean_diff = std::max({mean_diff, std::abs(p.mean[0] - m[0] * ep.grasp.width), std::abs(p.mean[1] - m[1] * ep.grasp.height)});
      // the palm head's frame (the camera's, for camera_frame features) back to the world
      const auto w = data::grasp_palm_to_world(run.cfg.data.hand_set(), data::grasp_camera(ep),
                                               {tr.palm[s][0].item<double>(), tr.palm[s][1].item<double>(), tr.palm[s][2].item<double>()});
      REQUIRE(data::grasp_camera(ep).T_world_cam == test_cam.T_world_cam);
      for (int j = 0; j < 3; ++j) palm_diff = std::max(palm_diff, std::abs(p.palm[j] - w[j]));
    }
  }
  CHECK(mean_diff < 1e-3);  // pixels
  CHECK(palm_diff < 1e-5);
  // a NaN sample, an untracked one and a frame of the wrong size are held
  const auto& ep = ds.episodes[0];
  gp.reset();
  const auto& first = gp.step(runtime::episode_sample(ep, 0), ep.grasp.depth.data(), ep.grasp.height, ep.grasp.width);
  const auto mean0 = first.mean;
  auto bad = runtime::episode_sample(ep, 1);
  bad.velocity[0] = NAN;
  CHECK(gp.step(bad, ep.grasp.depth.data(), ep.grasp.height, ep.grasp.width).reason == runtime::StaleReason::kNan);
  auto no_hand = runtime::episode_sample(ep, 1);
  no_hand.effector[2] = NAN;  // the camera features need the effector
  CHECK(gp.step(no_hand, ep.grasp.depth.data(), ep.grasp.height, ep.grasp.width).reason == runtime::StaleReason::kNan);
  CHECK(gp.step(runtime::episode_sample(ep, 1), ep.grasp.depth.data(), 50, 50).reason == runtime::StaleReason::kMissing);
  const auto& held = gp.missing(ep.time[2]);
  CHECK(held.stale);
  CHECK(held.mean == mean0);
  CHECK(held.steps == 1);

  SECTION("the fused path matches the libtorch modules and allocates nothing per frame") {
    runtime::GraspPredictor lt(mdn_dir, runtime::Backend::kLibtorch);
    lt.set_camera(data::grasp_camera(ds.episodes[0]));
    const auto& e = ds.episodes[0];
    const int64_t px = e.grasp.height * e.grasp.width;
    std::vector<runtime::HandSample> samples;
    for (int64_t f = 0; f < 1060; ++f) {
      samples.push_back(runtime::episode_sample(e, f % e.num_samples()));
      samples.back().time = 0.01 * f, samples.back().tracked = true;
    }
    samples[700].velocity[1] = NAN;  // a held frame is allocation-free too
    gp.reset();
    lt.reset();
    double mean_d = 0, palm_d = 0, scale_d = 0;
    for (int64_t f = 0; f < 60; ++f) {
      const uint16_t* d = e.grasp.depth.data() + (f % e.num_samples()) * px;
      const auto& a = gp.step(samples[f], d, e.grasp.height, e.grasp.width);
      const auto& b = lt.step(samples[f], d, e.grasp.height, e.grasp.width);
      for (int j = 0; j < 2; ++j) mean_d = std::max(mean_d, std::abs(a.mean[j] - b.mean[j]));
      for (int j = 0; j < 3; ++j) palm_d = std::max(palm_d, std::abs(a.palm[j] - b.palm[j]));
      for (size_t j = 0; j < a.mixture.scale.size(); ++j)
        scale_d = std::max(scale_d, std::abs(a.mixture.scale[j] - b.mixture.scale[j]));
    }
    CHECK(mean_d < 1e-3);  // pixels
    CHECK(palm_d < 1e-5);
    CHECK(scale_d < 1e-3);
    g_news = 0;
    g_counting = true;
    for (int64_t f = 60; f < 1060; ++f)  // 1000 frames after 60 of warm-up
      gp.step(samples[f], e.grasp.depth.data() + (f % e.num_samples()) * px, e.grasp.height, e.grasp.width);
    g_counting = false;
    CHECK(g_news.load() == 0);
    CHECK(gp.missing(20.0).steps == 1059);  // all but the NaN frame
  }
  SECTION("a hand-only model (model.encoder: false) ignores the frames, offline and at run time") {
    auto tr = run_cli("train -q --config configs/models/lstm_mdn.yaml --set runs_dir=" + (t / "hand") +
                      " --set data.autoencoder_run=" + run.autoencoder.dir +
                      " --set train.epochs=1 --set model.hand_hidden=8 --set model.dense=16 --set model.encoder=false --set model.mask_prior=false");
    INFO(tr.err);
    REQUIRE(tr.status == 0);
    const std::string hand_dir = testutil::only_run(t / "hand", "lstm_mdn-");
    auto hr = runs::load_mdn_run(hand_dir);
    CHECK(hr.model->fc->weight.size(1) == 8);  // the hand LSTM only
    const auto& e = ds.episodes[0];
    const auto in = runs::cached_mdn_episodes(hr.autoencoder, {&e}, hr.cfg.data.hand_set());
    const auto off = runs::predict_mdn(hr, in[0]);
    const auto head = dist::mdn_head(off.raw, hr.cfg.model.components, hr.cfg.model.scale_floor);
    runtime::GraspPredictor hf(hand_dir), hl(hand_dir, runtime::Backend::kLibtorch);
    hf.set_camera(data::grasp_camera(e));
    hl.set_camera(data::grasp_camera(e));
    const int64_t px = e.grasp.height * e.grasp.width;
    const std::vector<uint16_t> blank(size_t(px), 0);
    double d = 0;
    for (int64_t f = 0; f < std::min<int64_t>(40, e.num_samples()); ++f) {
      auto smp = runtime::episode_sample(e, f);
      smp.tracked = true;
      const auto& a = hf.step(smp, blank.data(), e.grasp.height, e.grasp.width);  // frames do not matter
      const auto& b = hl.step(smp, e.grasp.depth.data() + f * px, e.grasp.height, e.grasp.width);
      if (e.hand_tracked[f] == 0) continue;
      const auto m = dist::to_mixture(head, f).mean_point();
      d = std::max({d, std::abs(a.mean[0] - m[0] * e.grasp.width), std::abs(b.mean[1] - m[1] * e.grasp.height)});
    }
    CHECK(d < 1e-3);
  }
  SECTION("the on-object point is the offline mixture x decoded-mask pixel, on both backends (predict --on-object)") {
    // relative hand features need no camera: the on-object point's table-input frames do
    auto tr = run_cli("train -q --config configs/models/lstm_mdn.yaml --set runs_dir=" + (t / "hand_obj") +
                      " --set data.autoencoder_run=" + run.autoencoder.dir + " --set data.hand_features=relative" +
                      " --set train.epochs=1 --set model.hand_hidden=8 --set model.dense=16 --set model.encoder=false --set model.mask_prior=false");
    INFO(tr.err);
    REQUIRE(tr.status == 0);
    const std::string hand_dir = testutil::only_run(t / "hand_obj", "lstm_mdn-");
    auto hr = runs::load_mdn_run(hand_dir);
    REQUIRE(hr.autoencoder.model->options.skips());  // the shipped autoencoder: the decoder reads the window's maps
    const auto& e = ds.episodes[0];
    const auto in = runs::cached_mdn_episodes(hr.autoencoder, {&e}, hr.cfg.data.hand_set());
    const auto head = dist::mdn_head(runs::predict_mdn(hr, in[0]).raw, hr.cfg.model.components, hr.cfg.model.scale_floor);
    auto& ae = hr.autoencoder;
    const int64_t H = e.grasp.height, W = e.grasp.width, px = H * W;
    // the grasp evaluation's decoded masks, every window at full resolution (T, H*W)
    const auto masks = runs::prepare_mdn_episodes(ae.model, {&e}, hr.cfg.data.hand_set(), ae.cfg.data.window, ae.cfg.data,
                                                  ae.model->options.image())[0].latent;
    runtime::GraspPredictor of(hand_dir), ol(hand_dir, runtime::Backend::kLibtorch), plain(hand_dir);
    CHECK_FALSE(of.on_object());
    of.set_on_object(true);
    ol.set_on_object(true);
    CHECK(of.on_object());
    for (auto* g : {&of, &ol, &plain}) g->set_camera(data::grasp_camera(e));
    double d = 0;
    int moved = 0;
    std::array<double, 2> prev{-1, -1};
    for (int64_t f = 0; f < e.num_samples(); ++f) {  // the whole reach: a 1-epoch net may hold one pixel for a while
      auto smp = runtime::episode_sample(e, f);
      smp.tracked = true;
      const uint16_t* frame = e.grasp.depth.data() + f * px;
      const auto a = of.step(smp, frame, H, W).on_object;
      const auto b = ol.step(smp, frame, H, W).on_object;
      CHECK(std::isnan(plain.step(smp, frame, H, W).on_object[0]));  // off: no decoding
      auto m = dist::to_mixture(head, f);
      for (int c = 0; c < m.components(); ++c) {
        m.mean[2 * c] *= double(W), m.mean[2 * c + 1] *= double(H);
        m.scale[2 * c] *= double(W), m.scale[2 * c + 1] *= double(H);
      }
      const auto want = m.map_pixel(masks.data() + f * px, int(H), int(W));
      d = std::max({d, std::abs(a[0] - want[0]), std::abs(a[1] - want[1]), std::abs(b[0] - want[0]), std::abs(b[1] - want[1])});
      moved += a != prev;
      prev = a;
    }
    CHECK(d < 1e-3);  // pixels
    CHECK(moved > 1);  // it follows the frames and the hand, not a constant
    of.reset();
    CHECK(std::isnan(of.missing(1.0).on_object[0]));
    // a table-input autoencoder needs the camera once the frames are decoded, also for a hand-only run
    runtime::GraspPredictor nc(hand_dir);
    CHECK_FALSE(nc.needs_camera());
    nc.set_on_object(true);
    CHECK(nc.needs_camera());
    auto smp = runtime::episode_sample(e, 0);
    smp.tracked = true;
    CHECK(nc.step(smp, e.grasp.depth.data(), H, W).reason == runtime::StaleReason::kNoCamera);
  }
  SECTION("a scene: mask model reads the decoded object mask, offline and at run time (libtorch)") {
    // a 1-epoch scene: mask run with a 20 x 20 grid and `extra` settings, into t / dir
    auto train_mask = [&](const std::string& dir, const std::string& extra) {
      auto tr = run_cli("train -q --config configs/models/lstm_mdn.yaml --set runs_dir=" + (t / dir) +
                        " --set data.autoencoder_run=" + run.autoencoder.dir +
                        " --set train.epochs=1 --set model.hand_hidden=8 --set model.dense=16 --set model.encoder=true"
                        " --set model.scene=mask --set model.mask_grid=20 --set model.heads=5 --set model.mask_prior=false" + extra);
      INFO(tr.err);
      REQUIRE(tr.status == 0);
      return testutil::only_run(t / dir, "lstm_mdn-");
    };
    const auto& e = ds.episodes[0];
    const int64_t px = e.grasp.height * e.grasp.width;
    // the largest gap (pixels) between the run-time mixture mean and the offline one over the first 30 frames
    auto mean_gap = [&](runs::MdnRun& r, const std::string& dir, runtime::Backend backend = runtime::Backend::kLibtorch) {
      const auto in = runs::cached_mdn_episodes(r.autoencoder, {&e}, r.cfg.data.hand_set(), nullptr, 20);
      REQUIRE(in[0].latent.size() == size_t(e.num_samples() * 400));
      const auto head = dist::mdn_head(runs::predict_mdn(r, in[0]).raw, r.cfg.model.components, r.cfg.model.scale_floor);
      runtime::GraspPredictor mp(dir, backend);
      mp.set_camera(data::grasp_camera(e));
      double d = 0;
      for (int64_t f = 0; f < std::min<int64_t>(30, e.num_samples()); ++f) {
        auto smp = runtime::episode_sample(e, f);
        smp.tracked = true;
        const auto& a = mp.step(smp, e.grasp.depth.data() + f * px, e.grasp.height, e.grasp.width);
        REQUIRE_FALSE(a.stale);
        if (e.hand_tracked[f] == 0) continue;
        const auto m = dist::to_mixture(head, f).mean_point();
        d = std::max({d, std::abs(a.mean[0] - m[0] * e.grasp.width), std::abs(a.mean[1] - m[1] * e.grasp.height)});
      }
      return d;
    };
    const std::string mask_dir = train_mask("mask", " --set model.heads=2");
    auto mr = runs::load_mdn_run(mask_dir);
    CHECK(mr.model->options.latent() == 400);
    CHECK(mr.model->fc->weight.size(1) == 8 + 2 * 6);  // hand LSTM + 6 numbers per attention head
    // the fused kernels have no decoder: auto picks libtorch, fused is refused with one line
    CHECK(runtime::parse_backend("auto", mask_dir) == runtime::Backend::kLibtorch);
    CHECK(runtime::parse_backend("auto", mdn_dir) == runtime::Backend::kFused);
    CHECK_THROWS_WITH(runtime::GraspPredictor(mask_dir, runtime::Backend::kFused), Catch::Contains("no fused run-time path"));
    CHECK(mean_gap(mr, mask_dir) < 1e-3);
    // a grid that does not divide the image is refused before training
    auto bad = run_cli("train -q --config configs/models/lstm_mdn.yaml --set runs_dir=" + (t / "mask_bad") +
                       " --set data.autoencoder_run=" + run.autoencoder.dir +
                       " --set model.encoder=true --set model.scene=mask --set model.mask_grid=30");
    CHECK(bad.status != 0);
    CHECK_THAT(bad.err, Catch::Contains("model.mask_grid: 30 does not divide"));
    CHECK_FALSE(std::filesystem::exists(t / "mask_bad"));
    // mask_prior: the mask enters the loss, not the inputs (heads 0); the run loads, and the run-time mixture is
    // the offline one
    const std::string prior_dir = train_mask("prior", " --set model.heads=0 --set model.mask_prior=true");
    auto pm = runs::load_mdn_run(prior_dir);
    CHECK(pm.model->fc->weight.size(1) == 8);  // the hand LSTM only
    CHECK(pm.model->mdn->weight.size(1) == 16);
    CHECK(mean_gap(pm, prior_dir) < 1e-3);
    // it reads only the hand, so the fused kernels run it (auto picks them), and its prediction is the
    // on-object point, on without --on-object
    CHECK(runtime::parse_backend("auto", prior_dir) == runtime::Backend::kFused);
    CHECK(mean_gap(pm, prior_dir, runtime::Backend::kFused) < 1e-3);
    {
      runtime::GraspPredictor fp(prior_dir, runtime::Backend::kFused), lp(prior_dir, runtime::Backend::kLibtorch);
      CHECK(fp.on_object());
      fp.set_camera(data::grasp_camera(e)), lp.set_camera(data::grasp_camera(e));
      for (int64_t f = 0; f < 12; ++f) {
        auto smp = runtime::episode_sample(e, f);
        smp.tracked = true;
        const auto a = fp.step(smp, e.grasp.depth.data() + f * px, e.grasp.height, e.grasp.width).on_object;
        const auto b = lp.step(smp, e.grasp.depth.data() + f * px, e.grasp.height, e.grasp.width).on_object;
        REQUIRE(std::isfinite(a[0]));
        CHECK(std::abs(a[0] - b[0]) + std::abs(a[1] - b[1]) <= 1.0);  // the same pixel from both paths (float ties aside)
      }
    }
    // its evaluation says which row is its prediction
    auto ev = run_cli("eval --config configs/eval/grasp.yaml --set runs_dir=" + (t / "prior_eval") + " --set eval.mdn_run=" +
                      prior_dir + " --set eval.plots=false --set eval.bootstrap=100");
    INFO(ev.err);
    REQUIRE(ev.status == 0);
    const std::string prior_ev = testutil::only_run(t / "prior_eval", "eval_grasp-");
    CHECK_THAT(testutil::read_file(prior_ev + "/table_4_6_correct_rate.md"),
               Catch::Contains("trained on that product (model.mask_prior)"));
    CHECK_THAT(testutil::read_file(prior_ev + "/table_4_5_lstm_mdn.md"), Catch::Contains("NLLs are of its mixture alone"));
    // and pairs that row, not the mixture mean, against the ray
    CHECK_THAT(ev.out, Catch::Contains("the network's prediction: x encoder mask)"));
    const auto pj = nlohmann::json::parse(testutil::read_file(prior_ev + "/results.json"));
    CHECK(pj["network"] == "mask_posterior");
    CHECK(pj["network_minus_ray"]["all"].get<double>() ==
          Approx(pj["methods"]["mask_posterior"]["all"].get<double>() - pj["methods"]["ray_baseline"]["all"].get<double>())
              .margin(2e-6));
    CHECK_THAT(testutil::read_file(prior_ev + "/table_paired_network_ray.md"),
               Catch::Contains("| Network x encoder mask - ray baseline |"));
    // its prediction needs the mask: an evaluation without it is refused in one line
    auto nomask = run_cli("eval --config configs/eval/grasp.yaml --set runs_dir=" + (t / "prior_eval2") +
                          " --set eval.mdn_run=" + prior_dir + " --set eval.plots=false --set eval.mask_posterior=false");
    CHECK(nomask.status != 0);
    CHECK_THAT(nomask.err, Catch::Contains("eval.mask_posterior") && Catch::Contains("expected true"));
    if (std::filesystem::exists(t / "prior_eval2"))  // and leaves no run folder
      for (const auto& d : std::filesystem::directory_iterator(t / "prior_eval2"))
        CHECK(d.path().filename().string().rfind("eval_grasp-", 0) != 0);
    // the prior needs the decoded mask, and a mask nobody reads is refused, each before a run folder exists
    for (const auto& [set, msg] : std::vector<std::pair<std::string, std::string>>{
             {" --set model.encoder=false", "model.mask_prior: needs model.encoder: true and model.scene: mask"},
             {" --set model.mask_prior=false", "model.heads: 0 leaves the mask unused"}}) {
      auto b = run_cli("train -q --config configs/models/lstm_mdn.yaml --set runs_dir=" + (t / "prior_bad") +
                       " --set data.autoencoder_run=" + run.autoencoder.dir + set);
      CHECK(b.status != 0);
      CHECK_THAT(b.err, Catch::Contains(msg));
      CHECK_FALSE(std::filesystem::exists(t / "prior_bad"));
    }
  }
  SECTION("predict replays grasp episodes and serves depth frames as base64 over stdin") {
    const auto& e = ds.episodes[0];
    auto r = run_cli("predict --run " + mdn_dir + " --input " + (t / "g.h5") + " --episode " + e.name);
    INFO(r.err);
    REQUIRE(r.status == 0);
    std::istringstream lines(r.out);
    std::vector<std::string> out;
    for (std::string l; std::getline(lines, l);) out.push_back(l);
    REQUIRE(static_cast<int64_t>(out.size()) == e.num_samples());
    // each line as the library computes it on the same frames
    auto number_after = [](const std::string& l, const std::string& key) {
      const auto k = l.find("\"" + key + "\": ");
      REQUIRE(k != std::string::npos);
      return std::atof(l.c_str() + k + key.size() + 4 + (l[k + key.size() + 4] == '[' ? 1 : 0));
    };
    gp.reset();
    const int64_t px = e.grasp.height * e.grasp.width;
    for (int64_t f = 0; f < e.num_samples(); ++f) {
      const auto& p = gp.step(runtime::episode_sample(e, f), e.grasp.depth.data() + f * px, e.grasp.height, e.grasp.width);
      CHECK(number_after(out[f], "mean") == Approx(p.mean[0]).margin(1e-3));
      CHECK_THAT(out[f], Catch::Contains(p.stale ? "\"stale\": true" : "\"stale\": false"));
      // the mean lifted onto the scene's cylinders through the camera
      CHECK(number_after(out[f], "segment") == baselines::segment_from_pixel(e, p.mean[0], p.mean[1]));
      CHECK_THAT(out[f], !Catch::Contains("on_object"));  // only with --on-object
    }
    // --on-object: the library's on-object point and its segment on every line
    r = run_cli("predict --run " + mdn_dir + " --input " + (t / "g.h5") + " --episode " + e.name + " --on-object");
    INFO(r.err);
    REQUIRE(r.status == 0);
    std::istringstream olines(r.out);
    std::vector<std::string> oout;
    for (std::string l; std::getline(olines, l);) oout.push_back(l);
    REQUIRE(oout.size() == out.size());
    runtime::GraspPredictor go(mdn_dir);
    go.set_on_object(true);
    go.set_camera(data::grasp_camera(e));
    for (int64_t f = 0; f < e.num_samples(); ++f) {
      const auto& p = go.step(runtime::episode_sample(e, f), e.grasp.depth.data() + f * px, e.grasp.height, e.grasp.width);
      if (p.steps == 0) {
        CHECK_THAT(oout[f], Catch::Contains("\"on_object\": null"));
        continue;
      }
      CHECK(number_after(oout[f], "on_object") == Approx(p.on_object[0]).margin(1e-3));
      CHECK(number_after(oout[f], "on_object_segment") == baselines::segment_from_pixel(e, p.on_object[0], p.on_object[1]));
    }
    // stdin: scene with camera, frames as base64 little-endian uint16
    auto b64 = [](const uint16_t* d, size_t n) {
      const char* a = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
      std::string bytes;
      for (size_t i = 0; i < n; ++i) bytes += char(d[i] & 0xff), bytes += char(d[i] >> 8);
      std::string o;
      for (size_t i = 0; i < bytes.size(); i += 3) {
        const size_t m = std::min<size_t>(3, bytes.size() - i);
        uint32_t x = 0;
        for (size_t j = 0; j < 3; ++j) x = (x << 8) | (j < m ? uint8_t(bytes[i + j]) : 0);
        for (size_t j = 0; j < 4; ++j) o += j <= m ? a[(x >> (18 - 6 * j)) & 63] : '=';
      }
      return o;
    };
    std::ostringstream in;
    in << "{\"type\": \"scene\", \"objects\": [";
    for (size_t k = 0; k < e.scene.objects.size(); ++k) {
      const auto& c = e.scene.objects[k];
      in << (k ? ", " : "") << "[" << c.x << ", " << c.y << ", " << c.z_base << ", " << c.radius << ", " << c.height << "]";
    }
    in.precision(9);
    in << "], \"K\": [";
    for (int j = 0; j < 9; ++j) in << (j ? ", " : "") << e.grasp.K[j];
    in << "], \"T_world_cam\": [";
    for (int j = 0; j < 16; ++j) in << (j ? ", " : "") << e.grasp.T_world_cam[j];
    in << "]}\n";
    for (int64_t f = 0; f < 3; ++f) {
      const auto s = runtime::episode_sample(e, f);
      in << "{\"type\": \"sample\", \"time\": " << s.time << ", \"velocity\": [" << s.velocity[0] << ", " << s.velocity[1]
         << ", " << s.velocity[2] << "], \"position\": [" << s.position[0] << ", " << s.position[1] << ", " << s.position[2]
         << "], \"palm_normal\": [" << s.palm_normal[0] << ", " << s.palm_normal[1] << ", " << s.palm_normal[2]
         << "], \"effector\": [" << s.effector[0] << ", " << s.effector[1] << ", " << s.effector[2]
         << "], \"tracked\": " << (s.tracked ? 1 : 0) << ", \"height\": " << e.grasp.height << ", \"width\": " << e.grasp.width
         << ", \"depth\": \"" << b64(e.grasp.depth.data() + f * px, size_t(px)) << "\"}\n";
    }
    in << "{\"type\": \"sample\", \"time\": 9.0, \"velocity\": [0, 0, 0], \"position\": [0, 0, 0], \"palm_normal\": [0, 0, 1]}\n";
    in << "{\"type\": \"missing\", \"time\": 9.5}\n";
    in << "{\"type\": \"sample\", \"time\": 10.0, \"velocity\": [0, 0, 0], \"position\": [0, 0, 0], \"palm_normal\": [0, 0, 1], \"depth\": \"@@@@\"}\n";
    in << "{\"type\": \"sample\", \"time\": 11.0, \"velocity\": [0, 0, 0], \"position\": [0, 0, 0], \"palm_normal\": [0, 0, 1], "
       << "\"height\": " << e.grasp.height << ".5, \"width\": " << e.grasp.width << ", \"depth\": \"@@@@\"}\n";
    testutil::write_file(t / "in.jsonl", in.str());
    r = run_cli("predict --run " + mdn_dir + " --input - < " + (t / "in.jsonl"));
    std::istringstream sl(r.out);
    std::vector<std::string> so;
    for (std::string l; std::getline(sl, l);) so.push_back(l);
    INFO(r.out << r.err);
    REQUIRE(so.size() == 8);
    CHECK_THAT(so[0], Catch::Contains("\"camera\": true"));
    for (int f = 0; f < 3; ++f) {
      CHECK(number_after(so[1 + f], "mean") == Approx(number_after(out[f], "mean")).margin(2e-3));
      CHECK(number_after(so[1 + f], "segment") == number_after(out[f], "segment"));
    }
    CHECK_THAT(so[4], Catch::Contains("\"stale\": true, \"reason\": \"missing\""));  // a sample without a frame
    CHECK_THAT(so[5], Catch::Contains("\"stale\": true"));
    CHECK_THAT(so[6], Catch::Contains("\"error\": \"line 7: sample: 'depth': expected base64"));
    CHECK_THAT(so[7], Catch::Contains("\"error\": \"line 8: 'height': expected a whole number of pixels, got " +
                                      std::to_string(e.grasp.height) + ".5\""));
    CHECK(r.status == 3);
    // a camera-feature run cannot place the hand without the camera
    testutil::write_file(t / "nocam.jsonl", "{\"type\": \"scene\", \"objects\": [[0, 0.5, 0, 0.03, 0.1]]}\n");
    r = run_cli("predict --run " + mdn_dir + " --input - < " + (t / "nocam.jsonl"));
    CHECK_THAT(r.out, Catch::Contains("'K' and 'T_world_cam' missing"));
    CHECK(r.status != 0);
  }
}

#include "teleintent/runtime/stdin_protocol.h"

TEST_CASE("the stdin protocol is strict JSON with the HDF5 path's range checks", "[runtime]") {
  namespace pr = runtime::protocol;
  const auto types = {"scene", "sample", "missing", "reset"};
  const auto refused = [&](const std::string& line, const std::string& message) {
    INFO(line);
    CHECK_THROWS_WITH(pr::parse_message(line, types), Catch::Contains(message));
  };
  // YAML's extensions and duplicate keys no longer pass
  refused("{\"type\": \"sample\", \"time\": .nan}", "not a JSON object");
  refused("{type: sample, time: 1}", "not a JSON object");
  refused("{\"type\": \"sample\", \"time\": 1, \"time\": 2}", "key \"time\" given twice");
  refused("[1, 2]", "expected a JSON object with \"type\": scene | sample | missing | reset");
  refused("{\"type\": \"jump\"}", "'type': expected scene | sample | missing | reset, got \"jump\"");
  refused("{\"type\": \"sample\", \"time\": 1e999}", "not a JSON object");
  // the parser's position, without its exception id
  CHECK_THROWS_WITH(pr::parse_message("{\"type\": \"sample\", \"time\": NaN}", types),
                    Catch::StartsWith("not a JSON object: parse error at line 1, column ") && !Catch::Contains("json.exception"));
  refused(std::string("{\"type\": \"reset\"}\0 garbage", 26), "a NUL byte at column 18");
  const auto sample = [&](const std::string& fields) {
    const auto m = pr::parse_message("{\"type\": \"sample\", " + fields + "}", types);
    return pr::hand_sample(m, pr::time_of(m));
  };
  const auto s = sample("\"time\": 0.5, \"grab\": 0.25, \"velocity\": [1, 2, 3], \"tracked\": 0, \"yaw\": null");
  CHECK(s.time == 0.5);
  CHECK(s.grab == 0.25f);
  CHECK(s.velocity[2] == 3.f);
  CHECK_FALSE(s.tracked);
  CHECK(std::isnan(s.yaw));       // null = absent: the step is held if the model reads it
  CHECK(std::isnan(s.position[0]));
  CHECK_THROWS_WITH(sample("\"time\": 1e308"), Catch::Contains("'time': expected a number in [-1e6, 1e6], got 1e+308"));
  CHECK_THROWS_WITH(sample("\"time\": 1, \"grab\": 5"), Catch::Contains("'grab': expected a number in [0.0, 1.0], got 5"));
  CHECK_THROWS_WITH(sample("\"time\": 1, \"tracked\": \"yes\""), Catch::Contains("'tracked': expected true, false, 1 or 0"));
  CHECK_THROWS_WITH(sample("\"time\": 1, \"velocity\": [1, 2]"), Catch::Contains("'velocity': expected [x, y, z]"));
  CHECK_THROWS_WITH(sample("\"grab\": 1"), Catch::Contains("'time' missing"));
  // fields a message type does not take, and times that do not increase
  const auto fields = [&](const std::string& line, std::initializer_list<const char*> allowed) {
    pr::check_fields(pr::parse_message(line, types), allowed);
  };
  CHECK_NOTHROW(fields("{\"type\": \"missing\", \"time\": 1}", {"time"}));
  CHECK_THROWS_WITH(fields("{\"type\": \"missing\", \"time\": 1, \"grab\": 0}", {"time"}),
                    "missing: unknown field \"grab\" (expected time)");
  CHECK_THROWS_WITH(fields("{\"type\": \"reset\", \"scene\": 1}", {}), "reset: unknown field \"scene\" (expected none)");
  pr::SampleTimes times;
  const auto at = [&](const char* t) { return times.next(pr::parse_message(std::string("{\"type\": \"missing\", \"time\": ") + t + "}", types)); };
  CHECK(at("0.5") == 0.5);
  CHECK(at("0.6") == 0.6);
  CHECK_THROWS_WITH(at("0.6"), Catch::Contains("'time': expected more than the previous sample's 0.6") && Catch::Contains("got 0.6"));
  CHECK_THROWS_WITH(at("0.1"), Catch::Contains("got 0.1"));
  CHECK(at("0.7") == 0.7);  // a refused time does not move the clock
  times.reset();
  CHECK(at("0.1") == 0.1);
  const auto scene = [&](const std::string& fields) {
    return pr::target_scene(pr::parse_message("{\"type\": \"scene\", " + fields + "}", types));
  };
  const std::string line = "\"line\": [[0, 0], [1, 0]], \"start\": [0, -0.5]";
  CHECK(scene("\"objects\": [[0.2, 0, 0.03], [0.8, 0, 0.03]], " + line).objects.size() == 2);
  for (const char* bad : {"[[0.2, 0, 0]]", "[[0.2, 0, -1]]", "[]", "[[0.2, 0]]"}) {
    INFO(bad);
    CHECK_THROWS_WITH(scene(std::string("\"objects\": ") + bad + ", " + line), Catch::Contains("scene"));
  }
  CHECK_THROWS_WITH(scene("\"objects\": [[0.2, 0, 0.03], [0.2, 0.0005, 0.05]], " + line),
                    Catch::Contains("scene: 'objects': objects 0 and 1 stand at the same place"));
  CHECK(scene("\"objects\": [[0.2, 0, 0.03], [0.2, 0.002, 0.03]], " + line).objects.size() == 2);  // 2 mm apart
  CHECK_THROWS_WITH(scene("\"objects\": [[0.2, 0, 0.03]], \"line\": [[1, 1], [1, 1]], \"start\": [0, 0]"),
                    Catch::Contains("'scene.line': expected [[x, y], [x, y]] with two distinct ends"));
  // grasp cameras: a pinhole K and a rigid T_world_cam, or the line is refused
  const std::string obj = "\"objects\": [[0, 0, 0, 0.03, 0.1]]";
  const std::string T = "\"T_world_cam\": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]";
  bool camera = false;
  pr::grasp_scene(pr::parse_message("{\"type\": \"scene\", " + obj + "}", types), 100, camera);
  CHECK_FALSE(camera);
  pr::grasp_scene(pr::parse_message("{\"type\": \"scene\", " + obj + ", \"K\": [50, 0, 50, 0, 50, 50, 0, 0, 1], " + T + "}", types),
                  100, camera);
  CHECK(camera);
  CHECK_THROWS_WITH(
      pr::grasp_scene(pr::parse_message("{\"type\": \"scene\", " + obj + ", \"K\": [0, 0, 0, 0, 0, 0, 0, 0, 0], " + T + "}", types),
                      100, camera),
      Catch::Contains("'K': expected pinhole intrinsics"));
  CHECK_THROWS_WITH(pr::grasp_scene(pr::parse_message("{\"type\": \"scene\", " + obj +
                                                          ", \"K\": [50, 0, 50, 0, 50, 50, 0, 0, 1], "
                                                          "\"T_world_cam\": [2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}",
                                                      types),
                                    100, camera),
                    Catch::Contains("'T_world_cam': expected a rigid transform"));
  // replies are valid JSON and UTF-8 even when the message holds invalid bytes
  const std::string reply = pr::error_reply(3, "bad \xff\xfe value");
  CHECK_THAT(reply, Catch::StartsWith("{\"error\": \"line 3: bad "));
  CHECK(nlohmann::json::parse(reply)["error"].get<std::string>().find("\xef\xbf\xbd") != std::string::npos);
}
