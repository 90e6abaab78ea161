// `teleintent train`: train a model (any kind of runs/model_kinds.h: beta_lstm,
// beta_gru, blended_mlp, conv_bilstm_ae, lstm_mdn) into a run folder; `--resume RUN_DIR` continues an interrupted run
// from its last checkpoint. Data-parallel: `--nproc N` launches N local ranks;
// a process started by torchrun or srun (RANK/WORLD_SIZE or SLURM_* set) joins
// its group (train/parallel.h).
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>
#include <utility>

#include "common.h"
#include "teleintent/core/allocator.h"
#include "teleintent/core/json.h"
#include "teleintent/core/run_dir.h"
#include "teleintent/data/h5_store.h"
#include "teleintent/eval/lstm_scores.h"
#include "teleintent/train/autoencoder_task.h"
#include "teleintent/runs/model_kinds.h"
#include "teleintent/train/beta_seq_task.h"
#include "teleintent/train/blended_task.h"
#include "teleintent/train/mdn_task.h"
#include "teleintent/train/parallel.h"

namespace fs = std::filesystem;

namespace teleintent::cli {

namespace {

struct TrainOptions {
  CommonOptions common;
  std::string resume;
  std::string run_dir;
  bool quiet = false;
  int nproc = 0;
  int master_port = -1;
  double dist_timeout = 300;
  double bucket_mb = 25;
};
std::string g_run_dir;  // --run-dir: an exact run folder instead of RUNS_DIR/<name>-<timestamp>
// The data-parallel group of this process (null: training alone).
std::shared_ptr<train::DataParallel> g_parallel;
int g_open_runs = 0;

bool is_main() { return !g_parallel || g_parallel->is_main(); }

// Hands the data-parallel group (if any) to a trainer.
void join(train::Trainer& t, int64_t seed) {
  if (g_parallel) t.set_parallel(g_parallel, static_cast<uint64_t>(seed));
}

// model.kind as written (the registry checks it); the default kind when absent.
std::string model_kind(const YAML::Node& root) {
  const YAML::Node& r = root;
  if (r["model"] && r["model"].IsMap() && r["model"]["kind"] && r["model"]["kind"].IsScalar())
    return r["model"]["kind"].Scalar();
  return runs::BetaSeqModelConfig{}.kind;  // the default config is a Beta-LSTM
}

// Creates the run folder (fresh runs) or reuses it (--resume), and adds its log
// file to the console logging that with_config started. Ranks other than 0 use
// the folder rank 0 made.
std::string open_run(const RunCommon& c, const std::string& yaml, const std::string& resume) {
  ThreadSettings threads = c.compute_settings();
  if (const char* pin = std::getenv("TELEINTENT_RANK_THREADS")) threads.intra_op = threads.blas = std::max(1, std::atoi(pin));
  apply_thread_settings(threads);
  const std::string key = "run_dir_" + std::to_string(g_open_runs++);
  if (!is_main()) return g_parallel->share_string(key, "");
  std::string dir = resume;
  if (dir.empty() && !g_run_dir.empty()) {
    if (fs::exists(g_run_dir + "/config.yaml"))
      throw ConfigError("--run-dir " + g_run_dir + ": already holds a run (continue it with --resume)");
    if (fs::exists(g_run_dir) && !fs::is_directory(g_run_dir))
      throw ConfigError("--run-dir " + g_run_dir + ": expected a new or empty folder, not a file");
    if (fs::exists(g_run_dir) && !fs::is_empty(g_run_dir))
      throw ConfigError("--run-dir " + g_run_dir + ": expected a new or empty folder; this one holds files but no run");
    std::error_code ec;
    const std::string created_from = first_missing_folder(g_run_dir);
    fs::create_directories(g_run_dir, ec);
    if (ec) throw IoError(g_run_dir + ": cannot create run folder: " + ec.message());
    if (!created_from.empty()) remember_new_run_dir(g_run_dir, created_from);
    dir = g_run_dir;
    write_provenance(dir, yaml, argv_copy());
  } else if (dir.empty()) {
    dir = create_run_dir(c.runs_dir, c.name, yaml, argv_copy()).dir;
  }
  lock_run_folder(dir);  // a resumed run still training elsewhere is refused before anything is written
  if (!resume.empty())
    write_file_atomic(dir + "/command.txt", read_text(dir + "/command.txt") + shell_join(argv_copy()) + "\n");
  logging::add_file(dir + "/log.txt");
  spdlog::info("run folder {}", dir);
  spdlog::info("compute threads: torch intra-op {}, OpenBLAS {}", torch_threads(), blas_threads());
  spdlog::debug("allocator: {}", allocator_tuning().reason);
  if (g_parallel) {
    const auto& p = g_parallel->options();
    spdlog::info("data-parallel rank 0 of {} ({}-style environment), rendezvous {}:{}, timeout {} s, buckets of {} MB", p.world,
                 p.source, p.master_addr, p.port, p.timeout_s, p.bucket_mb);
    g_parallel->share_string(key, dir);
  }
  return dir;
}

// RUN/parallel.json: the group and the time its all-reduces took (rank 0).
void write_parallel_json(const std::string& dir, const train::TrainSummary& s) {
  if (!g_parallel || !is_main()) return;
  const auto& o = g_parallel->options();
  const auto& st = g_parallel->stats();
  const json::Json j = {{"world_size", o.world},
                        {"rendezvous", o.source},
                        {"master", o.master_addr + ":" + std::to_string(o.port)},
                        {"timeout_s", o.timeout_s},
                        {"bucket_mb", o.bucket_mb},
                        {"train_seconds", json::number(s.seconds, 3)},
                        {"allreduce_seconds", json::number(s.comm_seconds, 3)},
                        {"allreduce_calls", st.allreduce_calls},
                        {"allreduce_bytes", st.allreduce_bytes}};
  write_file_atomic(dir + "/parallel.json", json::text(j));
}

void report(const train::TrainSummary& s, const std::string& dir) {
  if (!is_main()) return;
  write_parallel_json(dir, s);
  std::printf("run             %s\n", dir.c_str());
  std::printf("epochs          %lld run (%s), best epoch %lld\n", (long long)s.state.epoch,
              s.stopped_early ? "early stop" : "epoch limit", (long long)s.state.best_epoch);
  std::printf("loss            train %.6f (best epoch), val %.6f (best)\n", s.state.best_train_loss, s.state.best_val);
  std::printf("wall time       %.1f s\n", s.seconds);
  std::printf("checkpoints     %s, %s\n", s.best_checkpoint.c_str(), s.last_checkpoint.c_str());
  if (g_parallel)
    std::printf("data-parallel   %d ranks, all-reduce %.2f s of %.1f s (%.1f %%)\n", g_parallel->world(), s.comm_seconds,
                s.seconds, s.seconds > 0 ? 100 * s.comm_seconds / s.seconds : 0.0);
}

// The config text a run's checkpoints hash: a fresh run's resolved config; a
// resumed run's config.yaml word for word, also when it predates a key added
// since (which loading fills with its default): re-resolved, the text would
// gain that key and no longer match the checkpoints it wrote.
std::string run_config_text(const std::string& fresh_yaml, const std::string& resume) {
  return resume.empty() ? fresh_yaml : read_text(resume + "/config.yaml");
}

// Trains one sequence model (model.kind) on `train_names` (early stopping on `val_names`) in `dir`.
train::TrainSummary fit_lstm(const runs::BetaSeqRunConfig& cfg, const data::Dataset& ds, const runs::TargetSplits& splits,
                             const std::string& dir, const std::string& yaml, bool resume, bool quiet) {
  auto train_eps = runs::pick(ds, splits.lstm_train);
  std::vector<data::Episode> mirrored;
  if (cfg.data.mirror) runs::add_mirror_images(train_eps, mirrored);
  const auto norm = runs::fit_normalizer(train_eps, cfg.data.features, cfg.data.normalize);
  auto tr = runs::prepare_episodes(train_eps, cfg.data.features, norm, cfg.data.C, cfg.data.k_max);
  auto va = runs::prepare_episodes(runs::pick(ds, splits.val), cfg.data.features, norm, cfg.data.C, cfg.data.k_max);
  const int K = static_cast<int>(ds.episodes[0].scene.objects.size());
  spdlog::info("{} on {}: {} train{} / {} blend / {} val episodes, {} features, lookback {}, loss {} -> {}",
               cfg.model.kind, cfg.data.file, splits.lstm_train.size(), cfg.data.mirror ? " (+ their mirror images)" : "",
               splits.blend.size(), splits.val.size(), norm.dim(),
               cfg.data.lookback, cfg.model.loss, dir);
  torch::manual_seed(static_cast<uint64_t>(cfg.common.seed));
  const auto& kind = runs::find_model_kind(cfg.model.kind, "config key 'model.kind'");
  train::BetaSeqTask task(cfg, kind.build_sequence(cfg.model, norm.dim()), std::move(tr), std::move(va), norm, splits, K);
  task.set_rate_hz(ds.info.rate_hz);
  train::Trainer trainer(cfg.train, task, dir, yaml, kind.name);
  join(trainer, cfg.common.seed);
  return trainer.fit(resume, !quiet);
}

int train_beta_seq(const runs::BetaSeqRunConfig& cfg, const std::string& resume, bool quiet) {
  const std::string yaml = run_config_text(config::to_yaml(cfg), resume);
  // Inputs first: a bad data file leaves no run folder behind.
  const auto ds = data::read_dataset(cfg.data.file, false);
  if (ds.info.scenario != data::Scenario::kPickPlace)
    throw DataError(cfg.data.file + ": scenario is '" + data::scenario_name(ds.info.scenario) + "', " + cfg.model.kind +
                    " needs pick_place");
  const uint64_t seed = static_cast<uint64_t>(cfg.common.seed);
  const auto splits = with_file(cfg.data.file, [&] {
    return runs::make_target_splits(ds.splits, ds.episodes, cfg.data.blend_fraction, seed, cfg.data.blend_folds);
  });
  const std::string dir = open_run(cfg.common, yaml, resume);
  if (cfg.data.blend_folds >= 2 && !fs::exists(dir + "/oof_beta.pt")) {
    // k fold models, each predicting the fold it never trained on (BRIEF §4: out-of-fold outputs).
    const auto folds = runs::make_folds(splits.lstm_train, cfg.data.blend_folds, seed);
    std::vector<std::string> names;
    std::vector<runs::BetaTrack> tracks;
    for (size_t f = 0; f < folds.size(); ++f) {
      const std::string fdir = dir + "/folds/fold_" + std::to_string(f);
      fs::create_directories(fdir);
      auto fs_splits = splits;
      fs_splits.lstm_train.clear();
      for (size_t g = 0; g < folds.size(); ++g)
        if (g != f) fs_splits.lstm_train.insert(fs_splits.lstm_train.end(), folds[g].begin(), folds[g].end());
      fs_splits.blend = folds[f];
      const bool fold_resume = fs::exists(fdir + "/last.pt") || fs::exists(fdir + "/last.prev.pt");
      spdlog::info("fold {}/{}: {} train episodes, predicting {} held-out episodes", f + 1, folds.size(),
                   fs_splits.lstm_train.size(), folds[f].size());
      fit_lstm(cfg, ds, fs_splits, fdir, yaml, fold_resume, quiet);
      if (!is_main()) continue;  // rank 0 predicts and saves the held-out fold
      auto run = runs::load_beta_seq_run(fdir);
      const auto prep = runs::prepare_episodes(runs::pick(ds, folds[f]), cfg.data.features, run.norm, cfg.data.C, cfg.data.k_max);
      const auto t = runs::predict_beta(run, prep);
      names.insert(names.end(), folds[f].begin(), folds[f].end());
      tracks.insert(tracks.end(), t.begin(), t.end());
    }
    if (is_main()) runs::save_oof_tracks(dir + "/oof_beta.pt", names, tracks);
    spdlog::info("out-of-fold LSTM outputs for {} episodes -> {}/oof_beta.pt", names.size(), dir);
  }
  const bool final_resume = !resume.empty() && (fs::exists(dir + "/last.pt") || fs::exists(dir + "/last.prev.pt"));
  const auto summary = fit_lstm(cfg, ds, splits, dir, yaml, final_resume, quiet);
  report(summary, dir);
  if (!is_main()) return 0;
  // Validation correct rates (all steps and reach only) for sweeps and Table 4.1.
  auto run = runs::load_beta_seq_run(dir);
  const auto sc = eval::score_beta_lstm(run, ds, splits.val, seed);
  write_file_atomic(dir + "/scores.json", eval::scores_json(sc, "val", summary.state, summary.seconds));
  std::printf("val correct     all steps %.1f %% [%.1f, %.1f], reach %.1f %% [%.1f, %.1f] (%lld episodes)\n",
              100 * sc.all.estimate, 100 * sc.all.lo, 100 * sc.all.hi, 100 * sc.reach.estimate, 100 * sc.reach.lo,
              100 * sc.reach.hi, (long long)sc.episodes);
  return 0;
}

// --resume of a run trained on another run's checkpoint: refused when `key`
// now gives another checkpoint (payload checksum `now`) than the one it has
// trained on so far (`latest` naming a newer run, or that run trained on).
void refuse_other_input(const std::string& resume, const std::string& what, const std::string& key, const std::string& so_far,
                        const std::string& checkpoint, const std::string& now, const std::string& why) {
  if (so_far.empty() || now.empty() || so_far == now) return;  // runs from before the record: not checked
  throw ConfigError("--resume " + resume + ": trained so far on the " + what + " checkpoint with payload checksum " + so_far +
                    ", but " + key + " now gives " + checkpoint + ", which holds " + now + " (" + why + ")");
}

// A fresh run saves its config with the run it trains on resolved to an
// absolute folder: "latest" would name another run once a newer one exists,
// and --resume, which reads the saved config, could no longer find the one
// this run trains on. A resumed run keeps the config it saved (its
// checkpoints' config hash is of that text).
int train_blended(const runs::BlendedRunConfig& cfg, const std::string& resume, bool quiet) {
  const std::string lstm_dir = resolve_run_folder(cfg.blend.lstm_run, cfg.common.runs_dir, runs::BetaSeqRunConfig{}.common.name,
                                                  "blend.lstm_run");
  runs::BlendedRunConfig saved = cfg;
  if (resume.empty()) saved.blend.lstm_run = fs::absolute(lstm_dir).lexically_normal().string();
  // (model.residual: a key that loading upgrades)
  const std::string yaml = run_config_text(config::to_yaml(saved), resume);
  auto lstm = runs::load_beta_seq_run(lstm_dir);
  if (lstm.splits.blend.empty())  // data.blend_fraction 0 without folds: the LSTM trained on every train episode
    throw ConfigError("config key 'blend.lstm_run': " + lstm_dir + " holds out no blend split for the blender to learn on "
                      "(trained with data.blend_fraction 0 and no blend folds); give a run trained with "
                      "data.blend_fraction > 0 or data.blend_folds >= 2");
  if (!resume.empty() && fs::exists(resume + "/best.pt"))
    refuse_other_input(resume, "LSTM", "blend.lstm_run", runs::load_blended_run(resume).lstm_checksum, lstm.checkpoint,
                       lstm.info.checksum, "resuming would mix two LSTMs' outputs; train a new blended run");
  const std::string file = cfg.blend.file.empty() ? lstm.cfg.data.file : cfg.blend.file;
  const auto ds = data::read_dataset(file, false);
  // the LSTM run's splits name the episodes the blender reads: the file must hold them
  std::set<std::string> held;
  for (const auto& e : ds.episodes) held.insert(e.name);
  for (const auto* split : {&lstm.splits.lstm_train, &lstm.splits.blend, &lstm.splits.val})
    for (const auto& n : *split)
      if (!held.count(n)) {
        const std::string what = file + " has no episode '" + n + "' of the splits of the LSTM run " + lstm_dir;
        if (!cfg.blend.file.empty())
          throw ConfigError("config key 'blend.file': " + what + " (give the file it was trained on, or leave the key empty)");
        throw DataError(what + " (its data.file changed since it was trained)");
      }
  const std::string dir = open_run(cfg.common, yaml, resume);
  // The baseline's beta is fitted on the LSTM's training episodes; the blender
  // learns on the blend split, which the LSTM never saw.
  const auto fit = with_file(file, [&] { return baselines::fit_beta(runs::pick(ds, lstm.splits.lstm_train)); });
  spdlog::info("blended MLP over LSTM {}: baseline beta {:.3f} /m; {} blend / {} val episodes", lstm_dir, fit.beta,
               lstm.splits.blend.size(), lstm.splits.val.size());
  const double k_max = lstm.cfg.data.k_max;
  // Out-of-fold LSTM outputs when the LSTM run has them, else the LSTM on its held-out blend split.
  std::vector<std::string> oof_names;
  std::vector<runs::BetaTrack> oof_tracks;
  const bool oof = runs::load_oof_tracks(lstm_dir + "/oof_beta.pt", oof_names, oof_tracks);
  if (oof) spdlog::info("using out-of-fold LSTM outputs of {} episodes", oof_names.size());
  auto rows = [&](const std::vector<std::string>& names, std::vector<float>& x, std::vector<int64_t>& y, bool use_oof) {
    const auto prep = with_file(file, [&] {
      return runs::prepare_episodes(runs::pick(ds, names), lstm.cfg.data.features, lstm.norm, lstm.cfg.data.C, k_max);
    });
    std::vector<runs::BetaTrack> tracks;
    if (use_oof) {
      for (const auto& n : names) {
        const auto it = std::find(oof_names.begin(), oof_names.end(), n);
        if (it == oof_names.end()) throw DataError(lstm_dir + "/oof_beta.pt: no out-of-fold output for episode '" + n + "'");
        tracks.push_back(oof_tracks[it - oof_names.begin()]);
      }
    } else {
      tracks = runs::predict_beta(lstm, prep);
    }
    int64_t dim = 0;
    for (size_t i = 0; i < prep.size(); ++i) {
      const auto in = runs::blend_inputs(prep[i], tracks[i], fit.beta, cfg.blend.max_obstacles, k_max);
      dim = in.dim;
      const int64_t end = cfg.blend.phase == "reach" ? std::max<int64_t>(1, prep[i].reach_end) : prep[i].T;
      x.insert(x.end(), in.x.begin(), in.x.begin() + end * in.dim);
      y.insert(y.end(), end, prep[i].target);
    }
    return dim;
  };
  std::vector<float> tx, vx;
  std::vector<int64_t> ty, vy;
  const int64_t dim = rows(lstm.splits.blend, tx, ty, oof);
  rows(lstm.splits.val, vx, vy, false);
  const int64_t K = lstm.num_objects;
  torch::manual_seed(static_cast<uint64_t>(cfg.common.seed));
  models::BlendedMlp model = runs::make_blended_model(cfg.model, dim, K);
  train::BlendedTask task(cfg, model, std::move(tx), std::move(ty), std::move(vx), std::move(vy), dim, fit.beta,
                          fs::absolute(lstm_dir).lexically_normal().string(), lstm.info.checksum);
  train::Trainer trainer(cfg.train, task, dir, yaml, "blended_mlp");
  join(trainer, cfg.common.seed);
  report(trainer.fit(!resume.empty(), !quiet), dir);
  return 0;
}

int train_autoencoder(const runs::AutoencoderRunConfig& cfg, const std::string& resume, bool quiet) {
  const std::string yaml = run_config_text(config::to_yaml(cfg), resume);
  const auto ds = data::read_dataset(cfg.data.file, true);
  if (ds.info.scenario != data::Scenario::kGrasp)
    throw DataError(cfg.data.file + ": scenario is '" + data::scenario_name(ds.info.scenario) + "', the autoencoder needs grasp");
  if (ds.splits.train.empty() || ds.splits.val.empty())
    throw DataError(cfg.data.file + ": needs non-empty train and val splits");
  const std::string dir = open_run(cfg.common, yaml, resume);
  const auto tr = runs::pick(ds, ds.splits.train), va = runs::pick(ds, ds.splits.val);
  std::vector<const data::Episode*> both(tr);
  both.insert(both.end(), va.begin(), va.end());
  const int64_t image = with_file(cfg.data.file, [&] { return runs::common_frame_size(both); });
  spdlog::info("autoencoder on {}: {} train / {} val episodes, windows of {} frames every {}, {}x{} images, loss {}",
               cfg.data.file, tr.size(), va.size(), cfg.data.window, cfg.data.stride, image, image, cfg.model.loss);
  torch::manual_seed(static_cast<uint64_t>(cfg.common.seed));
  models::ConvBiLstmAutoencoder model(cfg.model.options(image));
  train::AutoencoderTask task(cfg, model, tr, va);
  train::Trainer trainer(cfg.train, task, dir, yaml, "conv_bilstm_ae");
  join(trainer, cfg.common.seed);
  report(trainer.fit(!resume.empty(), !quiet), dir);
  return 0;
}

int train_mdn(const runs::MdnRunConfig& cfg, const std::string& resume, bool quiet) {
  const std::string ae_dir = resolve_run_folder(cfg.data.autoencoder_run, cfg.common.runs_dir,
                                                runs::AutoencoderRunConfig{}.common.name, "data.autoencoder_run");
  runs::MdnRunConfig saved = cfg;  // as the blended run's: the encoder run resolved, for --resume
  if (resume.empty()) saved.data.autoencoder_run = fs::absolute(ae_dir).lexically_normal().string();
  const std::string yaml = run_config_text(config::to_yaml(saved), resume);
  auto ae = runs::load_autoencoder_run(ae_dir);
  if (!resume.empty() && fs::exists(resume + "/best.pt"))
    refuse_other_input(resume, "autoencoder", "data.autoencoder_run", runs::load_mdn_run(resume).autoencoder_checksum,
                       ae.checkpoint, ae.info.checksum, "resuming would mix two encoders; train a new LSTM-MDN run");
  runs::mdn_mask_grid(cfg.model, ae);  // a bad model.mask_grid fails before the run folder exists
  const std::string file = cfg.data.file.empty() ? ae.cfg.data.file : cfg.data.file;
  const auto ds = data::read_dataset(file, true);
  if (ds.info.scenario != data::Scenario::kGrasp)
    throw DataError(file + ": scenario is '" + data::scenario_name(ds.info.scenario) + "', the LSTM-MDN needs grasp");
  if (cfg.model.encoder) {
    std::vector<const data::Episode*> all;
    for (const auto& e : ds.episodes) all.push_back(&e);
    with_file(file, [&] { runs::check_frame_size(ae, all); });
  }
  const std::string dir = open_run(cfg.common, yaml, resume);
  const int window = ae.cfg.data.window;
  const auto hand = cfg.data.hand_set();
  auto tr = runs::mdn_model_inputs(cfg.model, ae, runs::pick(ds, ds.splits.train), hand);
  auto va = runs::mdn_model_inputs(cfg.model, ae, runs::pick(ds, ds.splits.val), hand);
  const auto [mean, sd] = runs::hand_moments(tr);  // from the training episodes only
  const int64_t latent = runs::mdn_latent_size(cfg.model, ae);
  spdlog::info("LSTM-MDN over frozen encoder {}: {} train / {} val episodes, latent {}, {} components", ae_dir, tr.size(),
               va.size(), latent, cfg.model.components);
  torch::manual_seed(static_cast<uint64_t>(cfg.common.seed));
  models::LstmMdn model(runs::mdn_options(cfg.model, ae, data::grasp_hand_dim(hand)));
  train::MdnTask task(cfg, model, std::move(tr), std::move(va), window, mean, sd,
                      fs::absolute(ae_dir).lexically_normal().string(), ae.info.checksum);
  task.set_rate_hz(ds.info.rate_hz);
  train::Trainer trainer(cfg.train, task, dir, yaml, "lstm_mdn");
  join(trainer, cfg.common.seed);
  report(trainer.fit(!resume.empty(), !quiet), dir);
  return 0;
}

// common.h's naming_config_file, with a resumed run's config.yaml as the
// file its keys came from (a resume takes no --config or --set).
template <class F>
auto naming_config_file(const TrainOptions& o, F&& f) -> decltype(f()) {
  CommonOptions from = o.common;
  if (!o.resume.empty()) from.config = o.resume + "/config.yaml";
  return naming_config_file(from, std::forward<F>(f));
}

// Resolves the config of the kind's task (a ConfigError on a bad key or value)
// and, unless `check_only`, prints it (--print-config) or trains it.
template <class Config, class Train>
int with_config(const YAML::Node& root, const TrainOptions& o, bool check_only, Train train) {
  const auto cfg = naming_config_file(o, [&] {
    auto c = config::resolve<Config>(root);
    require_run_folder(c.common, "train");
    return c;
  });
  if (check_only) return 0;
  if (o.common.print_config) return std::fputs(config::to_yaml(cfg).c_str(), stdout), 0;
  // Console logging before the run folder's log file (open_run): the inputs are
  // loaded (and warned about) first; the log file gets those lines too. Ranks
  // other than 0 print only errors: they load the same inputs, so rank 0's
  // warnings are theirs.
  logging::init(is_main() ? cfg.common.log_level : "error");
  return train(cfg, o.resume, o.quiet);
}

// The trainer of each task (runs/model_kinds.h): kinds are told apart by the registry, not here.
int dispatch(const YAML::Node& root, const TrainOptions& o, bool check_only) {
  using runs::ModelTask;
  const auto task = naming_config_file(o, [&] { return runs::find_model_kind(model_kind(root), "config key 'model.kind'").task; });
  switch (task) {
    case ModelTask::kTargetSequence: return with_config<runs::BetaSeqRunConfig>(root, o, check_only, train_beta_seq);
    case ModelTask::kTargetBlend: return with_config<runs::BlendedRunConfig>(root, o, check_only, train_blended);
    case ModelTask::kGraspEncoder: return with_config<runs::AutoencoderRunConfig>(root, o, check_only, train_autoencoder);
    case ModelTask::kGraspMdn: return with_config<runs::MdnRunConfig>(root, o, check_only, train_mdn);
  }
  return 1;
}

}  // namespace

std::string check_train_config(const YAML::Node& root) {
  dispatch(root, TrainOptions{}, true);
  return model_kind(root);
}

namespace {

int run_train(const TrainOptions& o) {
  YAML::Node root;
  if (!o.resume.empty()) {
    if (!o.common.config.empty() || !o.common.sets.empty())
      throw ConfigError("--resume continues a run with its saved config; --config and --set are not allowed with it");
    if (!fs::exists(o.resume + "/config.yaml")) throw ConfigError("--resume " + o.resume + ": not a run folder (no config.yaml)");
    // a run killed before its first checkpoint starts over; one whose last.pt is gone would
    // train from scratch over its best.pt and scores
    if (!holds_checkpoint(o.resume) && (fs::exists(o.resume + "/best.pt") || fs::exists(o.resume + "/scores.json")))
      throw ConfigError("--resume " + o.resume + ": holds best.pt or scores.json but no last.pt (or last.prev.pt) to "
                        "continue from; resuming would train over them");
    runs::skip_unfinished_warning(o.resume);  // unfinished is why it is resumed
    root = config::load_file(o.resume + "/config.yaml");
    if (!root.IsMap() || root.size() == 0)
      throw ConfigError(o.resume + "/config.yaml: expected the run's saved config (a mapping), got an empty or scalar document");
    // a blended run saved before model.combine resumes as what it was trained with
    if (model_kind(root) == "blended_mlp") runs::upgrade_blended_config(root);
  } else {
    root = o.common.config.empty() ? YAML::Node(YAML::NodeType::Map) : config::load_file(o.common.config);
    for (const auto& s : overrides(o.common)) config::apply_override(root, s);
  }
  if (o.nproc > 1 && !o.common.print_config) {
    // Check the config here (one error, not N), then start the ranks.
    dispatch(root, o, true);
    std::vector<std::string> args;
    const auto& argv = argv_copy();
    for (size_t i = 0; i < argv.size(); ++i) {
      if (argv[i] == "--nproc") { ++i; continue; }
      if (argv[i].rfind("--nproc=", 0) == 0) continue;
      args.push_back(argv[i]);
    }
    const int port = o.master_port >= 0 ? o.master_port : train::env_port(train::environ_map(), 0);
    return train::launch_local_ranks(args, o.nproc, port, o.dist_timeout);
  }
  if (!o.common.print_config) {
    train::ParallelOptions p = train::parallel_from_env(train::environ_map());
    if (o.master_port >= 0) p.port = o.master_port;
    p.timeout_s = o.dist_timeout;
    p.bucket_mb = o.bucket_mb;
    if (p.world > 1) g_parallel = std::make_shared<train::DataParallel>(p);
  }
  return dispatch(root, o, false);
}

}  // namespace

void register_train(CLI::App& app, Runner& run) {
  auto* cmd = app.add_subcommand("train", "train a model (model.kind: " + runs::kind_list() + ") into a run folder");
  auto o = std::make_shared<TrainOptions>();
  add_common_options(cmd, o->common, "train.epochs=5");
  auto* resume = cmd->add_option("--resume", o->resume, "continue the interrupted run in this folder from its last checkpoint")
                     ->check(non_empty())->check(CLI::ExistingDirectory);
  cmd->add_option("--run-dir", o->run_dir, "write the run into exactly this folder (sweeps use it)")
      ->check(non_empty())
      ->excludes(resume);
  cmd->add_flag("-q,--quiet", o->quiet, "no progress bar");
  cmd->add_option("--nproc", o->nproc, "data-parallel: run N local ranks on 127.0.0.1 (one BLAS thread each)")
      ->check(int_range(1, 256));
  cmd->add_option("--master-port", o->master_port,
                  "rendezvous port (default: MASTER_PORT, else 29500; with --nproc a free port)")
      ->check(int_range(1, 65535));
  cmd->add_option("--dist-timeout", o->dist_timeout, "data-parallel: seconds to wait for a rank (rendezvous, each collective)")
      ->check(finite_range(1.0, 86400.0));
  cmd->add_option("--bucket-mb", o->bucket_mb, "data-parallel: gradient all-reduce bucket size in MB")
      ->check(finite_range(0.001, 4096.0));
  cmd->callback([&run, o] { run = [o] { g_run_dir = o->run_dir; return run_train(*o); }; });
}

}  // namespace teleintent::cli
