#include "teleintent/runs/target_data.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "teleintent/core/error.h"
#include "teleintent/core/rng.h"
#include "teleintent/data/mirror.h"
#include "teleintent/dist/beta.h"

namespace teleintent::runs {

double line_coordinate(const data::Episode& ep, double x, double y) {
  const auto& a = ep.scene.line[0];
  const auto& b = ep.scene.line[1];
  const double dx = b[0] - a[0], dy = b[1] - a[1];
  return ((x - a[0]) * dx + (y - a[1]) * dy) / (dx * dx + dy * dy);
}

data::Normalizer fit_normalizer(const std::vector<const data::Episode*>& eps, const data::FeatureSpec& spec,
                                bool standardise) {
  if (eps.empty()) throw Error("no training episodes to fit the feature normaliser on");
  if (!standardise) {
    const int dim = spec.dim(static_cast<int>(eps[0]->scene.objects.size()));
    return data::Normalizer{std::vector<float>(dim, 0.f), std::vector<float>(dim, 1.f)};
  }
  std::vector<std::vector<float>> rows(eps.size());
  std::vector<const std::vector<float>*> ptrs;
  for (size_t i = 0; i < eps.size(); ++i) {
    data::extract_features(*eps[i], spec, rows[i]);
    ptrs.push_back(&rows[i]);
  }
  data::Normalizer n;
  n.fit(ptrs, spec.dim(static_cast<int>(eps[0]->scene.objects.size())));
  return n;
}

std::vector<PreparedEpisode> prepare_episodes(const std::vector<const data::Episode*>& eps, const data::FeatureSpec& spec,
                                              const data::Normalizer& norm, double C, double k_max) {
  std::vector<PreparedEpisode> out;
  out.reserve(eps.size());
  for (const auto* ep : eps) {
    if (!ep->scene.has_line) throw DataError("episode '" + ep->name + "': scene/line missing (not a pick_place episode)");
    PreparedEpisode p;
    p.name = ep->name;
    p.group = ep->group;
    p.T = ep->num_samples();
    p.target = ep->target;
    p.reach_end = ep->reach_end();
    p.source = ep;
    const int K = static_cast<int>(ep->scene.objects.size());
    if (spec.dim(K) != norm.dim())
      throw DataError("episode '" + ep->name + "': " + std::to_string(spec.dim(K)) +
                      " features, the model expects " + std::to_string(norm.dim()) + " (object count differs?)");
    data::extract_features(*ep, spec, p.x);
    norm.apply(p.x.data(), p.T);
    for (const auto& o : ep->scene.objects) p.u.push_back(line_coordinate(*ep, o.x, o.y));
    std::vector<double> lo, hi;
    dist::cell_edges(p.u, lo, hi);
    p.m = static_cast<float>(std::clamp(p.u[p.target], 0.0, 1.0));
    p.cell_lo = static_cast<float>(lo[p.target]);
    p.cell_hi = static_cast<float>(hi[p.target]);
    const auto& tg = ep->scene.objects[p.target];
    p.alpha.resize(p.T);
    p.beta.resize(p.T);
    for (int64_t t = 0; t < p.T; ++t) {
      const auto& e = ep->effector_position[t];
      const auto bp = dist::beta_target(p.m, std::hypot(e[0] - tg.x, e[1] - tg.y), C, k_max);
      p.alpha[t] = static_cast<float>(bp.alpha);
      p.beta[t] = static_cast<float>(bp.beta);
    }
    out.push_back(std::move(p));
  }
  return out;
}

std::vector<Window> make_windows(const std::vector<PreparedEpisode>& eps, const std::string& phase) {
  std::vector<Window> w;
  for (size_t i = 0; i < eps.size(); ++i) {
    const int64_t end = phase == "reach" ? std::max<int64_t>(1, eps[i].reach_end) : eps[i].T;
    for (int64_t t = 0; t < end; ++t) w.push_back({static_cast<int32_t>(i), static_cast<int32_t>(t)});
  }
  return w;
}

std::vector<std::vector<std::string>> make_folds(const std::vector<std::string>& names, int k, uint64_t seed) {
  std::vector<std::string> v = names;
  Rng rng(seed, 0xF01D5ull);
  for (size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[rng.uniform_int(0, static_cast<int64_t>(i) - 1)]);
  std::vector<std::vector<std::string>> folds(k);
  for (size_t i = 0; i < v.size(); ++i) folds[i % k].push_back(v[i]);
  for (auto& f : folds) std::sort(f.begin(), f.end());
  return folds;
}

TargetSplits make_target_splits(const data::Splits& fs, const std::vector<data::Episode>& eps, double blend_fraction,
                                uint64_t seed, int folds) {
  TargetSplits s;
  data::Splits file = fs;
  if (file.empty()) throw DataError("the data file has no /splits: train, val and test splits are required");
  if (file.train.empty() || file.val.empty() || file.test.empty())
    throw DataError("the data file's splits must all be non-empty (train " + std::to_string(file.train.size()) +
                    ", val " + std::to_string(file.val.size()) + ", test " + std::to_string(file.test.size()) + ")");
  std::vector<std::string> train = file.train;
  s.val = file.val;
  s.test = file.test;
  if (folds >= 2) {  // out-of-fold: the final LSTM and the blender both use the whole train split
    s.lstm_train = s.blend = train;
    std::sort(s.lstm_train.begin(), s.lstm_train.end());
    s.blend = s.lstm_train;
    return s;
  }
  Rng rng(seed, 0xB1E4Dull);
  for (size_t i = train.size(); i > 1; --i) std::swap(train[i - 1], train[rng.uniform_int(0, static_cast<int64_t>(i) - 1)]);
  const size_t n_blend = static_cast<size_t>(std::round(blend_fraction * train.size()));
  s.blend.assign(train.begin(), train.begin() + n_blend);
  s.lstm_train.assign(train.begin() + n_blend, train.end());
  std::sort(s.blend.begin(), s.blend.end());
  std::sort(s.lstm_train.begin(), s.lstm_train.end());
  if (s.lstm_train.empty()) throw DataError("no episodes left to train the LSTM on (blend_fraction too large?)");
  return s;
}

std::vector<const data::Episode*> pick(const data::Dataset& ds, const std::vector<std::string>& names) {
  std::unordered_map<std::string, const data::Episode*> by;
  for (const auto& e : ds.episodes) by[e.name] = &e;
  std::vector<const data::Episode*> out;
  for (const auto& n : names) {
    auto it = by.find(n);
    if (it == by.end()) throw DataError("split names unknown episode '" + n + "'");
    out.push_back(it->second);
  }
  return out;
}

void add_mirror_images(std::vector<const data::Episode*>& eps, std::vector<data::Episode>& storage) {
  // refilled, a storage that `eps` already points into would leave those pointers dangling
  if (!storage.empty()) throw Error("add_mirror_images: the storage must start empty");
  storage.reserve(eps.size());
  for (const data::Episode* e : eps) storage.push_back(data::mirror_x(*e));
  for (const data::Episode& m : storage) eps.push_back(&m);
}

}  // namespace teleintent::runs
