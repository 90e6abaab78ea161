#include "teleintent/sim/depth_camera.h"

#include <algorithm>
#include <cmath>

#include "teleintent/core/error.h"

namespace teleintent::sim {

namespace {
constexpr double kHalfPi = 1.57079632679489661923;
void normalize(double v[3]) {
  const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  for (int i = 0; i < 3; ++i) v[i] /= n;
}
void cross(const double a[3], const double b[3], double o[3]) {
  o[0] = a[1] * b[2] - a[2] * b[1];
  o[1] = a[2] * b[0] - a[0] * b[2];
  o[2] = a[0] * b[1] - a[1] * b[0];
}

struct Hit {
  double t = 0;      // depth along the optical axis (ray d has d_cam.z = 1)
  double theta = 0;  // incidence angle
  int object = -2;   // -2 none, -1 table/obstacle, k object
};

// Closest hit of ray o + t d (t = optical depth) with the table plane z = 0 and the cylinders.
Hit cast(const double o[3], const double d[3], const std::vector<data::Cylinder>& objects,
         const std::vector<data::Cylinder>& obstacles) {
  Hit best;
  best.t = 1e30;
  const double dn = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  auto consider = [&](double t, const double n[3], int id) {
    if (t <= 1e-9 || t >= best.t) return;
    const double c = std::abs(n[0] * d[0] + n[1] * d[1] + n[2] * d[2]) / dn;
    best = {t, std::acos(std::min(1.0, c)), id};
  };
  if (d[2] < 0) {
    const double up[3] = {0, 0, 1};
    consider(-o[2] / d[2], up, -1);
  }
  auto cyl = [&](const data::Cylinder& c, int id) {
    // top cap
    if (d[2] != 0) {
      const double t = (c.z_base + c.height - o[2]) / d[2];
      const double x = o[0] + t * d[0] - c.x, y = o[1] + t * d[1] - c.y;
      const double up[3] = {0, 0, 1};
      if (x * x + y * y <= double(c.radius) * c.radius) consider(t, up, id);
    }
    // side
    const double ox = o[0] - c.x, oy = o[1] - c.y;
    const double a = d[0] * d[0] + d[1] * d[1], b = 2 * (ox * d[0] + oy * d[1]), cc = ox * ox + oy * oy - double(c.radius) * c.radius;
    const double disc = b * b - 4 * a * cc;
    if (a > 0 && disc >= 0) {
      const double t = (-b - std::sqrt(disc)) / (2 * a);
      const double z = o[2] + t * d[2];
      if (z >= c.z_base && z <= c.z_base + c.height) {
        const double n[3] = {(ox + t * d[0]) / c.radius, (oy + t * d[1]) / c.radius, 0};
        consider(t, n, id);
      }
    }
  };
  for (size_t k = 0; k < objects.size(); ++k) cyl(objects[k], static_cast<int>(k));
  for (const auto& c : obstacles) cyl(c, -1);
  if (best.object == -2) best.t = 0;
  return best;
}
}  // namespace

CameraConfig draw_camera_pose(const CameraConfig& c, Rng& rng) {
  if (!c.randomized()) return c;
  constexpr double kDeg = M_PI / 180.0;
  const double ox = c.position[0] - c.look_at[0], oy = c.position[1] - c.look_at[1], oz = c.position[2] - c.look_at[2];
  const double dist = std::sqrt(ox * ox + oy * oy + oz * oz);
  const double az = std::atan2(oy, ox) + rng.uniform(-1.0, 1.0) * c.orbit_azimuth_deg * kDeg;
  const double el = std::clamp(std::atan2(oz, std::hypot(ox, oy)) + rng.uniform(-1.0, 1.0) * c.orbit_elevation_deg * kDeg,
                               10 * kDeg, 85 * kDeg);
  const double d = dist * (1 + rng.uniform(-1.0, 1.0) * c.orbit_distance);
  CameraConfig o = c;
  o.look_at[0] += rng.uniform(-1.0, 1.0) * c.look_at_jitter;
  o.look_at[1] += rng.uniform(-1.0, 1.0) * c.look_at_jitter;
  o.position = {o.look_at[0] + d * std::cos(el) * std::cos(az), o.look_at[1] + d * std::cos(el) * std::sin(az),
                o.look_at[2] + d * std::sin(el)};
  o.orbit_azimuth_deg = o.orbit_elevation_deg = o.orbit_distance = o.look_at_jitter = 0.0;
  return o;
}

DepthCamera::DepthCamera(const CameraConfig& c) : cfg_(c) {
  f_ = c.width / (2 * std::tan(c.hfov / 2));
  cx_ = c.width / 2.0;
  cy_ = c.height / 2.0;
  x0_ = (c.width - c.crop) / 2.0;
  y0_ = (c.height - c.crop) / 2.0;
  scale_ = double(c.crop) / c.out;
  double z[3] = {c.look_at[0] - c.position[0], c.look_at[1] - c.position[1], c.look_at[2] - c.position[2]};
  normalize(z);
  const double up[3] = {0, 0, 1};
  double x[3], y[3];
  cross(z, up, x);
  if (std::sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]) < 1e-9)
    throw ConfigError("config key 'sim.camera.look_at': the optical axis must not be vertical");
  normalize(x);
  cross(z, x, y);
  for (int i = 0; i < 3; ++i) R_[i * 3 + 0] = x[i], R_[i * 3 + 1] = y[i], R_[i * 3 + 2] = z[i];
  const double fs = f_ / scale_;
  K_ = {float(fs), 0.f, float((cx_ - x0_) / scale_), 0.f, float(fs), float((cy_ - y0_) / scale_), 0.f, 0.f, 1.f};
  T_ = {float(R_[0]), float(R_[1]), float(R_[2]), float(c.position[0]), float(R_[3]), float(R_[4]), float(R_[5]),
        float(c.position[1]), float(R_[6]), float(R_[7]), float(R_[8]), float(c.position[2]), 0.f, 0.f, 0.f, 1.f};
}

double DepthCamera::sigma_mm(double z, double theta) const {
  if (z <= 0) return 0.0;
  const double g = theta < kHalfPi - 1e-3 ? theta * theta / ((kHalfPi - theta) * (kHalfPi - theta)) : 1e6;
  return cfg_.noise_base_mm + cfg_.noise_quad_mm * (z - 0.4) * (z - 0.4) + cfg_.noise_grazing_mm * std::pow(z, 1.5) * g;
}

void DepthCamera::ray(double u, double v, double d[3]) const {
  const double dc[3] = {(u - cx_) / f_, (v - cy_) / f_, 1.0};
  for (int i = 0; i < 3; ++i) d[i] = R_[i * 3] * dc[0] + R_[i * 3 + 1] * dc[1] + R_[i * 3 + 2] * dc[2];
}

bool DepthCamera::project(const std::array<double, 3>& p, double& u, double& v, double& z) const {
  const double q[3] = {p[0] - cfg_.position[0], p[1] - cfg_.position[1], p[2] - cfg_.position[2]};
  double c[3];
  for (int j = 0; j < 3; ++j) c[j] = R_[j] * q[0] + R_[3 + j] * q[1] + R_[6 + j] * q[2];  // R^T q
  z = c[2];
  if (z <= 1e-9) return false;
  u = K_[0] * c[0] / z + K_[2];
  v = K_[4] * c[1] / z + K_[5];
  return true;
}

DepthCamera::StaticScene DepthCamera::render_static(const std::vector<data::Cylinder>& objects,
                                                    const std::vector<data::Cylinder>& obstacles) const {
  const int N = cfg_.out, S = cfg_.supersample;
  StaticScene s;
  s.depth.assign(size_t(N) * N * S * S, 0.f);
  s.theta.assign(s.depth.size(), 0.f);
  s.mask.assign(size_t(N) * N, 0);
  const double o[3] = {cfg_.position[0], cfg_.position[1], cfg_.position[2]};
  const double max_theta = cfg_.max_incidence_deg * M_PI / 180.0;
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j)
      for (int a = 0; a < S; ++a)
        for (int b = 0; b < S; ++b) {
          const double u = x0_ + (j + (b + 0.5) / S) * scale_, v = y0_ + (i + (a + 0.5) / S) * scale_;
          double d[3];
          ray(u, v, d);
          const Hit h = cast(o, d, objects, obstacles);
          const size_t k = ((size_t(i) * N + j) * S + a) * S + b;
          const bool valid = h.object != -2 && h.t >= cfg_.clip_near && h.t <= cfg_.clip_far && h.theta <= max_theta;
          s.depth[k] = valid ? float(h.t) : 0.f;
          s.theta[k] = float(h.theta);
          if (a == S / 2 && b == S / 2 && h.object >= 0) s.mask[size_t(i) * N + j] = 1;
        }
  s.pix_depth.assign(size_t(N) * N, 0.f);
  s.pix_theta.assign(size_t(N) * N, 0.f);
  for (size_t p = 0; p < s.pix_depth.size(); ++p)
    for (int k = 0; k < S * S; ++k) {
      const float t = s.depth[p * S * S + k];
      if (t > 0.f && (s.pix_depth[p] == 0.f || t < s.pix_depth[p])) s.pix_depth[p] = t, s.pix_theta[p] = s.theta[p * S * S + k];
    }
  s.pix_sigma.resize(s.pix_depth.size());
  for (size_t p = 0; p < s.pix_depth.size(); ++p) s.pix_sigma[p] = static_cast<float>(sigma_mm(s.pix_depth[p], s.pix_theta[p]));
  return s;
}

void DepthCamera::render_frame(const StaticScene& s, const std::array<double, 3>& hand, Rng& rng, uint16_t* out) const {
  const int N = cfg_.out, S = cfg_.supersample, SS = S * S;
  const double r = cfg_.hand_radius;
  // Stored-pixel box of the hand sphere.
  int i0 = N, i1 = -1, j0 = N, j1 = -1;
  double hu, hv, hz;
  if (r > 0 && project(hand, hu, hv, hz) && hz > r) {
    const double pr = K_[0] * r / (hz - r) + 2;
    i0 = std::max(0, int(std::floor(hv - pr)));
    i1 = std::min(N - 1, int(std::ceil(hv + pr)));
    j0 = std::max(0, int(std::floor(hu - pr)));
    j1 = std::min(N - 1, int(std::ceil(hu + pr)));
  }
  const double o[3] = {cfg_.position[0], cfg_.position[1], cfg_.position[2]};
  const double max_theta = cfg_.max_incidence_deg * M_PI / 180.0;
  thread_local std::vector<float> z, sg;
  z.resize(size_t(N) * N);
  sg.resize(size_t(N) * N);
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) {
      const size_t p = size_t(i) * N + j;
      const bool in_box = i >= i0 && i <= i1 && j >= j0 && j <= j1;
      if (!in_box) {  // the static scene's valid minimum and its noise, precomputed
        z[p] = s.pix_depth[p];
        sg[p] = s.pix_sigma[p];
        continue;
      }
      float best = 0.f, best_th = 0.f;
      for (int k = 0; k < SS; ++k) {
        float t = s.depth[p * SS + k], tt = s.theta[p * SS + k];
        if (in_box) {  // ray-sphere for this sub-sample
          const int a = k / S, b = k % S;
          const double u = x0_ + (j + (b + 0.5) / S) * scale_, v = y0_ + (i + (a + 0.5) / S) * scale_;
          double d[3];
          ray(u, v, d);
          const double oc[3] = {o[0] - hand[0], o[1] - hand[1], o[2] - hand[2]};
          const double A = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
          const double B = 2 * (oc[0] * d[0] + oc[1] * d[1] + oc[2] * d[2]);
          const double C = oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2] - r * r;
          const double disc = B * B - 4 * A * C;
          if (disc >= 0) {
            const double ts = (-B - std::sqrt(disc)) / (2 * A);
            if (ts > 0 && (t == 0.f || ts < t)) {
              const double pt[3] = {o[0] + ts * d[0] - hand[0], o[1] + ts * d[1] - hand[1], o[2] + ts * d[2] - hand[2]};
              const double c = std::abs(pt[0] * d[0] + pt[1] * d[1] + pt[2] * d[2]) / (r * std::sqrt(A));
              const double ang = std::acos(std::min(1.0, c));
              const bool valid = ts >= cfg_.clip_near && ts <= cfg_.clip_far && ang <= max_theta;
              t = valid ? float(ts) : 0.f;
              tt = float(ang);
            }
          }
        }
        if (t > 0.f && (best == 0.f || t < best)) best = t, best_th = tt;
      }
      z[p] = best;
      sg[p] = static_cast<float>(sigma_mm(best, best_th));
    }
  // Lateral jitter (0.5 native px ~ 0.14 stored px): a pixel shows a neighbour with that probability.
  const double p_jitter = std::min(1.0, cfg_.lateral_jitter_px / scale_);
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) {
      size_t p = size_t(i) * N + j;
      if (p_jitter > 0 && rng.uniform() < p_jitter) {
        const int dir = static_cast<int>(rng.uniform_int(0, 3));
        const int ii = std::clamp(i + (dir == 0) - (dir == 1), 0, N - 1), jj = std::clamp(j + (dir == 2) - (dir == 3), 0, N - 1);
        p = size_t(ii) * N + jj;
      }
      const double zz = z[p];
      if (zz <= 0) {
        out[size_t(i) * N + j] = 0;
        continue;
      }
      const double mm = std::round(zz * 1000.0 + rng.normal(0.0, sg[p]));
      out[size_t(i) * N + j] = static_cast<uint16_t>(std::clamp(mm, 1.0, 65535.0));
    }
}

}  // namespace teleintent::sim
