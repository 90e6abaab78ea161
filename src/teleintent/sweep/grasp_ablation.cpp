#include "teleintent/sweep/grasp_ablation.h"

#include <string>
#include <vector>

#include "teleintent/core/error.h"
#include "teleintent/core/stats.h"
#include "teleintent/sweep/report_yaml.h"

namespace teleintent::sweep {

namespace {

std::string pc(double v) { return tables::pct(v); }

// The per-episode difference a - b of two evaluations of the same episodes
// (results.json's episode rates), with the evaluation's bootstrap.
stats::Interval paired_rates(const YAML::Node& a_eval, const YAML::Node& a, const YAML::Node& b_eval, const YAML::Node& b,
                             const char* key) {
  const auto names = [](const YAML::Node& e) {
    return e["episode_names"] ? e["episode_names"].as<std::vector<std::string>>() : std::vector<std::string>{};
  };
  if (names(a_eval).empty() || names(a_eval) != names(b_eval))
    throw DataError("reproduce: the grasp evaluations of the ablation scored different episodes (results.json episode_names)");
  const auto x = a[key] ? a[key].as<std::vector<double>>() : std::vector<double>{};
  const auto y = b[key] ? b[key].as<std::vector<double>>() : std::vector<double>{};
  if (x.size() != y.size() || x.size() != names(a_eval).size())
    throw DataError(std::string("reproduce: results.json ") + key + " does not have one rate per episode");
  return stats::paired_difference(x, y, a_eval["bootstrap"]["seed"].as<uint64_t>(),
                                  a_eval["bootstrap"]["resamples"].as<int>());
}

const char* const kNote =
    "Hand only: the mixture mean of the same LSTM-MDN trained without the encoder (model.encoder: false, "
    "model.mask_prior: false). x encoder mask: that mixture times the encoder's decoded object mask, the "
    "most probable pixel on an object, applied after training. Trained with the mask prior (shipped, "
    "configs/models/lstm_mdn.yaml; the network of Table 4.6 above): the same hand-only network trained on "
    "the mixture x the pooled decoded mask, renormalised (model.encoder: true, scene: mask, heads: 0, "
    "mask_prior: true), its prediction read the same way. The thesis's use of the encoder, its latent as a "
    "network input, loses to hand only on scenes the models never saw; its numbers and commands are in "
    "docs/grasp.md. Intervals: bootstrap over episodes; rows starting with a difference are paired over "
    "the same episodes. The encoder earns its place where a row with it is ahead of 'hand only' before "
    "contact.";

}  // namespace

tables::Table grasp_ablation_table(const YAML::Node& hand_only, const YAML::Node& mask_prior) {
  tables::Table t{"Table 4.6 ablation - what the scene encoder adds (segment correct rate, %)",
                  {"Model", "All episode", "95 % CI", "Before contact", "95 % CI"},
                  {},
                  kNote};
  auto row = [&](const std::string& name, const YAML::Node& m) {
    auto ci = [&](const char* k) { return "[" + pc(yaml_number(m[k][0])) + ", " + pc(yaml_number(m[k][1])) + "]"; };
    t.rows.push_back({name, pc(yaml_number(m["all"])), ci("all_ci"), pc(yaml_number(m["before_contact"])), ci("before_contact_ci")});
  };
  const YAML::Node hand = hand_only["methods"]["mixture_mean"], post = hand_only["methods"]["mask_posterior"];
  const YAML::Node trained = mask_prior["methods"]["mask_posterior"];
  if (!post || !trained)
    throw DataError("reproduce: a grasp evaluation of the ablation has no mask_posterior method (eval.mask_posterior: false?)");
  row("ray baseline", hand_only["methods"]["ray_baseline"]);
  row("LSTM-MDN, hand only", hand);
  row("LSTM-MDN, hand only x encoder mask", post);
  row("LSTM-MDN trained with the encoder mask as prior (shipped)", trained);
  auto diff = [&](const std::string& name, const YAML::Node& b) {
    const auto a = paired_rates(mask_prior, trained, hand_only, b, "episode_all");
    const auto c = paired_rates(mask_prior, trained, hand_only, b, "episode_before");
    auto iv = [](const stats::Interval& i) { return "[" + pc(i.lo) + ", " + pc(i.hi) + "]"; };
    t.rows.push_back({name, pc(a.estimate), iv(a), pc(c.estimate), iv(c)});
  };
  diff("difference: trained with the mask prior - hand only", hand);
  diff("difference: trained with the mask prior - hand only x encoder mask", post);
  return t;
}

}  // namespace teleintent::sweep
