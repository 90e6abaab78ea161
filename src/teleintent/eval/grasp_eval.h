// Evaluation of the point-of-grasp task (thesis §4.2, BRIEF §5): the LSTM-MDN
// (mixture mean and top component, lifted to object segments by casting the
// pixel's camera ray against the scene's cylinders) against the ray baseline,
// over all steps (tau = t / t_end) and before contact (tau = t / t_contact),
// the palm-normal cosine similarity, and the tables (4.4, 4.5, 4.6) and
// figures (4.3 - 4.7) of the thesis.
#pragma once
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "teleintent/core/run_config.h"
#include "teleintent/core/stats.h"

namespace teleintent::eval {

struct GraspEvalConfig {
  std::string task = "grasp";
  std::string mdn_run = "latest";
  std::string file;
  std::string split = "test";
  int bins = 20;
  int bootstrap = 2000;
  bool plots = true;
  bool mask_posterior = true;
  std::string example_episode;
  template <class V>
  void visit(V& v) {
    v.choice("task", task, {"grasp"}, "evaluation task (target = pick_place models, grasp = point-of-grasp models)");
    v("mdn_run", mdn_run, "LSTM-MDN run folder, 'latest' (newest lstm_mdn-*) or 'latest:NAME' (newest NAME-*); its frozen autoencoder run is found from it");
    v("file", file, "grasp data file to score; empty = the autoencoder run's data.file");
    v.choice("split", split, {"test", "val", "all"}, "episodes scored: the file's test split (BRIEF §5), val, or all");
    v("bins", bins, 2, 1000, "normalised-time bins of the curves (thesis: 20 of 5 %)");
    v("bootstrap", bootstrap, 100, 1000000, "bootstrap resamples of the 95 % intervals");
    v("plots", plots, "draw the figures (gnuplot and OpenCV)");
    v("mask_posterior", mask_posterior, "score the network x encoder mask method (decodes every window's mask: about half of the scoring time)");
    v("example_episode", example_episode, "episode of Figs. 4.3, 4.6, 4.7 (empty: the first scored one whose top component ends on the right segment)");
  }
};

struct GraspEvalRunConfig {
  RunCommon common{"eval_grasp"};
  GraspEvalConfig eval;
  template <class V>
  void visit(V& v) {
    common.visit(v);
    v.section("eval", eval);
  }
};

struct GraspMethodScore {
  std::string key;     // results.json key: mixture_mean, top_component, ray_baseline
  std::string method;  // table label
  std::string thesis_all, thesis_before;  // thesis Table 4.6 (%), "-" where it has no row
  stats::Interval all, before;            // mean per-episode correct rate
  std::vector<double> curve_all, curve_before;  // per tau bin
  std::vector<double> episode_all, episode_before;  // per episode, for paired differences
};

// Table 4.4's test-set figures of the autoencoder.
struct AutoencoderScores {
  double loss = NAN;           // its training loss (model.loss)
  double mse = NAN;            // MSE of the sigmoid masks (the thesis's loss)
  double mean_mask_mse = NAN;  // MSE of the training split's mean mask: what an input-blind model scores
};

struct GraspEvalResult {
  std::vector<GraspMethodScore> methods;  // mixture mean, top component, [network x mask,] ray baseline
  stats::Interval cosine;                 // mean palm-normal cosine similarity
  double angle_deg = 0;                   // acos(mean cosine)
  stats::Interval cosine_current;         // the baseline: the current measured palm normal, in the world frame
  stats::Interval mean_minus_ray_all, mean_minus_ray_before;  // paired over episodes: mixture mean - ray
  bool mask_scored = false;                                     // eval.mask_posterior: the method and the pair below exist
  stats::Interval mask_minus_mean_all, mask_minus_mean_before;  // paired: network x encoder mask - mixture mean
  // The network's own prediction: mask_posterior for a model.mask_prior run (trained on that product), else
  // mixture_mean; and it - ray, paired over episodes.
  std::string network = "mixture_mean";
  stats::Interval network_minus_ray_all, network_minus_ray_before;
  std::vector<double> cosine_curve;
  int64_t episodes = 0, steps = 0;
  std::vector<std::string> episode_names;  // in the order of each method's episode_all / episode_before
  uint64_t seed = 0;                       // of the bootstrap intervals
  int bootstrap = 0;                       // their resamples
  double test_nll = 0, test_mse = 0;
  AutoencoderScores ae;
  std::vector<std::string> files;
};

// Cosine between a predicted palm normal `p` and the true one: 0 for a zero
// vector, NaN for a non-finite one (a diverged network shows as nan in the
// table, not as a plausible 90 degrees).
double palm_cosine(const std::array<double, 3>& p, const float truth[3]);

// Scores and writes every table and figure into `out_dir`.
GraspEvalResult evaluate_grasp(const GraspEvalRunConfig& cfg, const std::string& out_dir);

}  // namespace teleintent::eval
