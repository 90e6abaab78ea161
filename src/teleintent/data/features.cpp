#include "teleintent/data/features.h"

#include <algorithm>
#include <cmath>

#include "teleintent/core/error.h"

namespace teleintent::data {

namespace {
int axes_count(const std::string& axes) { return axes == "xy" ? 2 : 3; }
const char* kAxisNames[] = {"x", "y", "z"};
}  // namespace

int FeatureSpec::dim(int K) const { return FeatureExtractor(*this, K).dim(); }

std::vector<std::string> FeatureSpec::columns(int K) const {
  std::vector<std::string> c;
  const std::vector<int> ax = axes == "xy" ? std::vector<int>{0, 2} : std::vector<int>{0, 1, 2};
  for (const auto& n : names) {
    if (n == "grab" || n == "hand_yaw" || n == "tracked") c.push_back(n);
    else if (n == "object_positions")
      for (int k = 0; k < K; ++k) c.push_back("object" + std::to_string(k) + "_x"), c.push_back("object" + std::to_string(k) + "_y");
    else if (n == "palm_normal")
      for (int a = 0; a < 3; ++a) c.push_back(n + "_" + kAxisNames[a]);
    else if (n == "effector_line" || n == "effector_velocity_line") c.push_back(n + "_u"), c.push_back(n + "_v");
    else if (n == "objects_line")
      for (int k = 0; k < K; ++k)
        for (const char* q : {"_du", "_dv", "_dist"}) c.push_back("line_object" + std::to_string(k) + q);
    else
      for (int a : ax) c.push_back(n + "_" + kAxisNames[a]);
  }
  return c;
}

FeatureExtractor::FeatureExtractor(const FeatureSpec& spec, int K) : xy_(spec.axes == "xy"), K_(K) {
  const int A = axes_count(spec.axes);
  for (const auto& n : spec.names) {
    Kind k;
    int d;
    if (n == "grab") k = Kind::kGrab, d = 1;
    else if (n == "hand_velocity") k = Kind::kHandVelocity, d = A;
    else if (n == "hand_position_abs") k = Kind::kHandPositionAbs, d = A;
    else if (n == "hand_position_rel") k = Kind::kHandPositionRel, d = A;
    else if (n == "hand_yaw") k = Kind::kHandYaw, d = 1;
    else if (n == "tracked") k = Kind::kTracked, d = 1;
    else if (n == "object_positions") k = Kind::kObjectPositions, d = 2 * K;
    else if (n == "palm_normal") k = Kind::kPalmNormal, d = 3;
    else if (n == "effector_line") k = Kind::kEffectorLine, d = 2;
    else if (n == "effector_velocity_line") k = Kind::kEffectorVelocityLine, d = 2;
    else if (n == "objects_line") k = Kind::kObjectsLine, d = 3 * K;
    else throw ConfigError("config key 'data.features': unknown feature '" + n + "'");
    kinds_.push_back(k);
    dim_ += d;
  }
}

bool FeatureExtractor::uses(Kind k) const { return std::find(kinds_.begin(), kinds_.end(), k) != kinds_.end(); }

void FeatureExtractor::reset(const Scene& scene) {
  const bool line = uses(Kind::kEffectorLine) || uses(Kind::kEffectorVelocityLine) || uses(Kind::kObjectsLine);
  if ((uses(Kind::kObjectPositions) || uses(Kind::kObjectsLine)) && static_cast<int>(scene.objects.size()) != K_)
    throw DataError("features: the scene has " + std::to_string(scene.objects.size()) + " objects, expected " + std::to_string(K_));
  scene_ = scene;
  if (line) {
    ax_ = scene.line[0][0], ay_ = scene.line[0][1];
    dx_ = scene.line[1][0] - ax_, dy_ = scene.line[1][1] - ay_;
    len2_ = dx_ * dx_ + dy_ * dy_;
    if (!scene.has_line || !(len2_ > 1e-12))
      throw DataError("features: effector_line / objects_line need the scene's object line (scene/line with two distinct ends)");
    std::vector<double> u(scene.objects.size()), v(scene.objects.size());
    for (size_t k = 0; k < u.size(); ++k) line_uv(scene.objects[k].x, scene.objects[k].y, u[k], v[k]);
    std::vector<int> order(u.size());
    for (size_t k = 0; k < u.size(); ++k) order[k] = static_cast<int>(k);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return u[a] < u[b]; });
    obj_u_.clear(), obj_v_.clear();
    for (int j : order) obj_u_.push_back(u[j]), obj_v_.push_back(v[j]);
  }
  n_ = 0;
}

void FeatureExtractor::line_uv(double x, double y, double& u, double& v) const {
  const double rx = x - ax_, ry = y - ay_;
  u = (rx * dx_ + ry * dy_) / len2_;
  v = (dx_ * ry - dy_ * rx) / len2_;
}

void FeatureExtractor::row(const FeatureSample& s, float* o) {
  if (n_ == 0) origin_ = s.position;
  auto push = [&](const Vec3& v) {
    *o++ = v[0];
    if (!xy_) *o++ = v[1];
    *o++ = v[2];
  };
  double u = 0, v = 0;
  line_uv(s.effector[0], s.effector[1], u, v);
  for (Kind k : kinds_) switch (k) {
      case Kind::kGrab: *o++ = s.grab; break;
      case Kind::kHandVelocity: push(s.velocity); break;
      case Kind::kHandPositionAbs: push(s.position); break;
      case Kind::kHandPositionRel:
        push({s.position[0] - origin_[0], s.position[1] - origin_[1], s.position[2] - origin_[2]});
        break;
      case Kind::kHandYaw: *o++ = s.yaw; break;
      case Kind::kTracked: *o++ = s.tracked ? 1.f : 0.f; break;
      case Kind::kObjectPositions:
        for (const auto& ob : scene_.objects) *o++ = ob.x, *o++ = ob.y;
        break;
      case Kind::kPalmNormal:
        for (float x : s.palm_normal) *o++ = x;
        break;
      case Kind::kEffectorLine: *o++ = float(u), *o++ = float(v); break;
      case Kind::kEffectorVelocityLine: {
        const double dt = s.time - prev_t_;
        const bool ok = n_ > 0 && dt > 1e-6;
        *o++ = ok ? float((u - prev_u_) / dt) : 0.f;
        *o++ = ok ? float((v - prev_v_) / dt) : 0.f;
        break;
      }
      case Kind::kObjectsLine:
        for (size_t j = 0; j < obj_u_.size(); ++j) {
          const double du = obj_u_[j] - u, dv = obj_v_[j] - v;
          *o++ = float(du), *o++ = float(dv), *o++ = float(std::hypot(du, dv));
        }
        break;
    }
  prev_t_ = s.time, prev_u_ = u, prev_v_ = v;
  ++n_;
}

FeatureSample episode_feature_sample(const Episode& ep, int64_t t) {
  FeatureSample s;
  s.time = ep.time[t];
  s.grab = ep.hand_grab[t];
  s.yaw = ep.hand_yaw[t];
  s.velocity = ep.hand_velocity[t];
  s.position = ep.hand_position[t];
  s.palm_normal = ep.hand_palm_normal[t];
  s.tracked = ep.hand_tracked[t] != 0;
  for (int k = 0; k < 3; ++k) s.effector[k] = ep.effector_position[t][k];
  return s;
}

void extract_features(const Episode& ep, const FeatureSpec& spec, std::vector<float>& out) {
  const int64_t T = ep.num_samples();
  FeatureExtractor fx(spec, static_cast<int>(ep.scene.objects.size()));
  fx.reset(ep.scene);
  const size_t first = out.size();
  out.resize(first + size_t(T * fx.dim()));
  for (int64_t t = 0; t < T; ++t) fx.row(episode_feature_sample(ep, t), out.data() + first + t * fx.dim());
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
