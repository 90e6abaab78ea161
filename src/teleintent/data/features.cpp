#include "teleintent/data/features.h"

#include <cmath>

#include "teleintent/core/error.h"

namespace teleintent::data {

namespace {
int axes_count(const std::string& axes) { return axes == "xy" ? 2 : 3; }
const char* kAxisNames[] = {"x", "y", "z"};
void push_axes(const Vec3& v, const std::string& axes, std::vector<float>& out) {
  if (axes == "xy") {
    out.push_back(v[0]);
    out.push_back(v[2]);
  } else {
    out.insert(out.end(), v.begin(), v.end());
  }
}
}  // namespace

int FeatureSpec::dim(int K) const {
  int d = 0;
  const int A = axes_count(axes);
  for (const auto& n : names) {
    if (n == "grab" || n == "hand_yaw" || n == "tracked") d += 1;
    else if (n == "hand_velocity" || n == "hand_position_abs" || n == "hand_position_rel") d += A;
    else if (n == "object_positions") d += 2 * K;
    else if (n == "palm_normal") d += 3;
    else throw ConfigError("config key 'data.features': unknown feature '" + n + "'");
  }
  return d;
}

std::vector<std::string> FeatureSpec::columns(int K) const {
  std::vector<std::string> c;
  const std::vector<int> ax = axes == "xy" ? std::vector<int>{0, 2} : std::vector<int>{0, 1, 2};
  for (const auto& n : names) {
    if (n == "grab" || n == "hand_yaw" || n == "tracked") c.push_back(n);
    else if (n == "object_positions")
      for (int k = 0; k < K; ++k) c.push_back("object" + std::to_string(k) + "_x"), c.push_back("object" + std::to_string(k) + "_y");
    else if (n == "palm_normal")
      for (int a = 0; a < 3; ++a) c.push_back(n + "_" + kAxisNames[a]);
    else
      for (int a : ax) c.push_back(n + "_" + kAxisNames[a]);
  }
  return c;
}

void extract_features(const Episode& ep, const FeatureSpec& spec, std::vector<float>& out) {
  const int64_t T = ep.num_samples();
  const Vec3 origin = ep.hand_position[0];
  out.reserve(out.size() + T * spec.dim(static_cast<int>(ep.scene.objects.size())));
  for (int64_t t = 0; t < T; ++t) {
    for (const auto& n : spec.names) {
      if (n == "grab") out.push_back(ep.hand_grab[t]);
      else if (n == "hand_velocity") push_axes(ep.hand_velocity[t], spec.axes, out);
      else if (n == "hand_position_abs") push_axes(ep.hand_position[t], spec.axes, out);
      else if (n == "hand_position_rel") {
        const Vec3& p = ep.hand_position[t];
        push_axes({p[0] - origin[0], p[1] - origin[1], p[2] - origin[2]}, spec.axes, out);
      } else if (n == "hand_yaw") out.push_back(ep.hand_yaw[t]);
      else if (n == "tracked") out.push_back(ep.hand_tracked[t]);
      else if (n == "object_positions")
        for (const auto& o : ep.scene.objects) out.push_back(o.x), out.push_back(o.y);
      else if (n == "palm_normal") out.insert(out.end(), ep.hand_palm_normal[t].begin(), ep.hand_palm_normal[t].end());
    }
  }
}

void Normalizer::fit(const std::vector<const std::vector<float>*>& rows, int dim) {
  std::vector<double> s(dim, 0.0), s2(dim, 0.0);
  double n = 0;
  for (const auto* r : rows) {
    for (size_t i = 0; i + dim <= r->size(); i += dim) {
      for (int j = 0; j < dim; ++j) {
        s[j] += (*r)[i + j];
        s2[j] += double((*r)[i + j]) * (*r)[i + j];
      }
      n += 1;
    }
  }
  if (n < 1) throw Error("Normalizer::fit: no training samples");
  mean.resize(dim);
  stdev.resize(dim);
  for (int j = 0; j < dim; ++j) {
    const double m = s[j] / n;
    const double var = std::max(0.0, s2[j] / n - m * m);
    mean[j] = static_cast<float>(m);
    // A constant feature (e.g. the object positions of a fixed scene) is centred, not scaled.
    stdev[j] = static_cast<float>(var > 1e-12 ? std::sqrt(var) : 1.0);
  }
}

void Normalizer::apply(float* rows, size_t n_rows) const {
  const size_t d = mean.size();
  for (size_t i = 0; i < n_rows; ++i)
    for (size_t j = 0; j < d; ++j) rows[i * d + j] = (rows[i * d + j] - mean[j]) / stdev[j];
}

}  // namespace teleintent::data
