// Dataset pipeline of the target-object task (thesis §3.2, BRIEF §4-5):
// episodes -> per-episode feature rows (normalised with statistics of the
// LSTM's training episodes only) and Beta targets -> windows that index into
// them (never copies) -> shuffled batches.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "teleintent/data/episode.h"
#include "teleintent/data/features.h"

namespace teleintent::runs {

struct TargetDataConfig {
  std::string file = "data/pick_place.h5";
  data::FeatureSpec features;
  int lookback = 7;
  std::string phase = "all";
  double blend_fraction = 0.3;
  int blend_folds = 0;
  bool normalize = true;
  bool mirror = false;
  double C = 1.0;
  double k_max = 100.0;

  template <class V>
  void visit(V& v) {
    v("file", file, "schema-v1 pick_place file (splits from the file)");
    features.visit(v);
    v("lookback", lookback, 0, 1000, "window length in samples (thesis: 7); 0 = the whole prefix (stateful LSTM)");
    v.choice("phase", phase, {"all", "reach"}, "steps used as training targets: all, or the reach (until grab >= 0.5)");
    v("blend_fraction", blend_fraction, 0.0, 0.9,
      "fraction of the train split held out of LSTM training, on which the blended model learns (BRIEF §4)");
    v("blend_folds", blend_folds, 0, 20,
      "0: use the blend_fraction hold-out; k >= 2: k fold models give out-of-fold LSTM outputs on the whole train "
      "split for the blended model, and the final LSTM trains on all of it");
    v.require(blend_folds != 1, "blend_folds", "0 or at least 2 folds");
    v("normalize", normalize, "standardise every feature with the mean and sd of the LSTM's training rows (false: raw features)");
    v("mirror", mirror,
      "training only: the LSTM also trains on the left-right mirror image of each of its training episodes "
      "(data/mirror.h; the normaliser is fitted on both)");
    v("C", C, 1e-3, 100.0, "Beta target: k = clamp(C / distance, 2 + eps, k_max) (thesis eq. 3.1), C in metres");
    v("k_max", k_max, 3.0, 10000.0, "upper bound of alpha + beta");
  }
};

// One episode ready for training and evaluation.
struct PreparedEpisode {
  std::string name, group;
  int64_t T = 0;
  int64_t target = 0;
  int64_t reach_end = 0;               // start until grab >= 0.5
  std::vector<float> x;                // (T, F) normalised features
  std::vector<float> alpha, beta;      // (T) Beta targets
  float m = 0;                         // target's line coordinate
  float cell_lo = 0, cell_hi = 1;      // the target's cell on the line
  std::vector<double> u;               // (K) objects' line coordinates
  const data::Episode* source = nullptr;
};

// Line coordinate u of (x, y) on the episode's object line (0..1 between its ends).
double line_coordinate(const data::Episode& ep, double x, double y);

std::vector<PreparedEpisode> prepare_episodes(const std::vector<const data::Episode*>& eps, const data::FeatureSpec& spec,
                                              const data::Normalizer& norm, double C, double k_max);

// Normaliser fitted on the feature rows of `eps`; with standardise = false the
// identity (mean 0, sd 1) of the same width.
data::Normalizer fit_normalizer(const std::vector<const data::Episode*>& eps, const data::FeatureSpec& spec,
                                bool standardise = true);

struct Window {
  int32_t episode;  // index into the prepared episodes
  int32_t t;        // last sample of the window
};
// Every target step of every episode (phase "reach": only t < reach_end).
std::vector<Window> make_windows(const std::vector<PreparedEpisode>& eps, const std::string& phase);

// Which episodes each model may see (BRIEF §4, §5): the LSTM trains on
// `lstm_train`, the blended model on `blend` (LSTM outputs on episodes the LSTM
// never saw), both stop early on `val`; every reported number uses `test`.
struct TargetSplits {
  std::vector<std::string> lstm_train, blend, val, test;
};
TargetSplits make_target_splits(const data::Splits& file_splits, const std::vector<data::Episode>& eps,
                                double blend_fraction, uint64_t seed, int folds = 0);
// Fold f of k over `names` (a seeded partition; every name in exactly one fold).
std::vector<std::vector<std::string>> make_folds(const std::vector<std::string>& names, int k, uint64_t seed);

std::vector<const data::Episode*> pick(const data::Dataset& ds, const std::vector<std::string>& names);
// Appends to `eps` the mirror image (data::mirror_x) of each of its episodes,
// kept in `storage`, which must start empty (the pointers stay valid while it lives).
void add_mirror_images(std::vector<const data::Episode*>& eps, std::vector<data::Episode>& storage);

}  // namespace teleintent::runs
