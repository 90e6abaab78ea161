// Simulated depth camera of the grasp scenario (BRIEF §3): a fixed pinhole
// camera (640x480, hfov 1.047 rad, f = W / (2 tan(hfov/2))) ray-casting the
// table plane, vertical cylinders (side and cap) and the hand as a sphere.
// Depth is along the optical axis. The stored image is the centre 360x360
// crop brought to 100x100 by the minimum over the *valid* sub-samples of each
// output cell (supersampled rendering; averaging would invent depths between
// object and background). Noise (per frame): axial sigma_z = 1.2 mm +
// 1.9 mm (z/m - 0.4)^2 (Nguyen 2012) plus a grazing-angle term, lateral
// jitter 0.5 native px, invalid (0) at incidence > 80 deg or outside the
// clip range.
//
// Camera frame: x right, y down, z forward (OpenCV). Stored pixel (i, j) covers
// the continuous image coordinates [j, j+1) x [i, i+1); K maps camera
// coordinates to those continuous coordinates.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "teleintent/core/rng.h"
#include "teleintent/data/episode.h"

namespace teleintent::sim {

struct CameraConfig {
  int width = 640, height = 480;
  double hfov = 1.047;
  int crop = 360;
  int out = 100;
  int supersample = 3;
  std::array<double, 3> position{0.0, 0.05, 0.95};
  std::array<double, 3> look_at{0.0, 0.57, 0.05};
  double clip_near = 0.3, clip_far = 3.0;
  double noise_base_mm = 1.2, noise_quad_mm = 1.9, noise_grazing_mm = 0.1;
  double max_incidence_deg = 80.0;
  double lateral_jitter_px = 0.5;
  double hand_radius = 0.04;
  // Per-scene pose draw (0 = the one fixed pose of BRIEF §3): the camera
  // orbits the vertical through look_at, so a model trained on such files
  // has not learned one view of the table (docs/simulator.md, Camera).
  double orbit_azimuth_deg = 0.0, orbit_elevation_deg = 0.0, orbit_distance = 0.0, look_at_jitter = 0.0;
  bool randomized() const {
    return orbit_azimuth_deg > 0 || orbit_elevation_deg > 0 || orbit_distance > 0 || look_at_jitter > 0;
  }

  template <class V>
  void visit(V& v) {
    v("width", width, 16, 8192, "native image width (px)");
    v("height", height, 16, 8192, "native image height (px)");
    v("hfov", hfov, 0.1, 3.0, "horizontal field of view (rad; BRIEF §3: 1.047)");
    v("crop", crop, 8, 8192, "centre crop (px; thesis §3.3.1: 360)");
    v("out", out, 4, 1024, "stored image size (thesis: 100)");
    v("supersample", supersample, 1, 8, "sub-samples per stored pixel and axis (valid minimum)");
    v.vec3("position", position, -10, 10, "camera position in the world (m); keeps all objects inside the crop");
    v.vec3("look_at", look_at, -10, 10, "point on the optical axis (m)");
    v("clip_near", clip_near, 0.0, 10.0, "m, nearer returns are invalid (0)");
    v("clip_far", clip_far, 0.1, 100.0, "m, farther returns are invalid (0)");
    v("noise_base_mm", noise_base_mm, 0.0, 100.0, "axial noise sigma_z = base + quad (z - 0.4)^2 (Nguyen 2012)");
    v("noise_quad_mm", noise_quad_mm, 0.0, 100.0, "see noise_base_mm");
    v("noise_grazing_mm", noise_grazing_mm, 0.0, 100.0, "grazing term: + this * z^1.5 * theta^2 / (pi/2 - theta)^2");
    v("max_incidence_deg", max_incidence_deg, 1.0, 90.0, "returns at grazing angles above this are invalid");
    v("lateral_jitter_px", lateral_jitter_px, 0.0, 10.0, "lateral jitter in native pixels");
    v("hand_radius", hand_radius, 0.0, 0.2, "m, the hand is a sphere of this radius at the palm");
    v("orbit_azimuth_deg", orbit_azimuth_deg, 0.0, 180.0,
      "per scene, the camera turns about the vertical through look_at by U(-this, this) deg (0: fixed pose)");
    v("orbit_elevation_deg", orbit_elevation_deg, 0.0, 80.0,
      "per scene, the elevation of the optical axis changes by U(-this, this) deg (kept in [10, 85])");
    v("orbit_distance", orbit_distance, 0.0, 0.9, "per scene, the camera's distance to look_at scales by 1 + U(-this, this)");
    v("look_at_jitter", look_at_jitter, 0.0, 0.5, "per scene, look_at moves by U(-this, this) m in world x and y");
    v.require(crop <= width && crop <= height, "crop", "a crop no larger than the image");
    v.require(clip_near < clip_far, "clip_far", "> clip_near");
    const double dx = look_at[0] - position[0], dy = look_at[1] - position[1], dz = look_at[2] - position[2];
    v.require(dx * dx + dy * dy + dz * dz > 1e-12, "look_at", "a point other than sim.camera.position (the optical axis runs from one to the other)");
  }
};

// One scene's pose under the orbit keys above: position and look_at drawn
// from `rng`, the orbit keys zeroed. Returns `c` unchanged (drawing nothing)
// when !c.randomized().
CameraConfig draw_camera_pose(const CameraConfig& c, Rng& rng);

class DepthCamera {
 public:
  explicit DepthCamera(const CameraConfig& c);
  const std::array<float, 9>& K() const { return K_; }               // stored image intrinsics
  const std::array<float, 16>& T_world_cam() const { return T_; }
  int size() const { return cfg_.out; }
  // World point -> continuous stored-image coordinates (u, v) and depth z; false when behind.
  bool project(const std::array<double, 3>& p, double& u, double& v, double& z) const;

  // Static part of a scene (table and cylinders), rendered once per episode.
  struct StaticScene {
    std::vector<float> depth;   // (out*out*S*S) sub-sample depth (m), 0 = invalid
    std::vector<float> theta;   // incidence angle of each sub-sample (rad)
    std::vector<uint8_t> mask;  // (out*out) 1 = the pixel centre sees a graspable object
    std::vector<float> pix_depth, pix_theta, pix_sigma;  // (out*out) valid minimum over the sub-samples, its noise sd (mm)
  };
  StaticScene render_static(const std::vector<data::Cylinder>& objects, const std::vector<data::Cylinder>& obstacles) const;

  // One noisy frame (out*out, mm) with the hand sphere at `hand` (world).
  void render_frame(const StaticScene& s, const std::array<double, 3>& hand, Rng& rng, uint16_t* out) const;

 private:
  void ray(double u_native, double v_native, double d[3]) const;
  double sigma_mm(double z, double theta) const;  // axial noise sd at depth z (m), incidence theta
  CameraConfig cfg_;
  double f_, cx_, cy_, x0_, y0_, scale_;
  double R_[9];  // world <- camera rotation (columns: camera axes in the world)
  std::array<float, 9> K_;
  std::array<float, 16> T_;
};

}  // namespace teleintent::sim
