// Point-of-grasp baselines and scoring geometry of the grasp scenario
// (thesis §3.3.3, BRIEF §4-5).
//  - Ray baseline: direction = the hand's motion averaged over the last 5
//    samples (effector, world frame); the ray from the hand is intersected
//    with the cylinders (side and top cap); the first hit's segment is the
//    prediction; speed < 2 cm/s or no hit keeps the previous prediction; none
//    yet = -1 (counted wrong).
//  - Segment of an image point: the pixel is cast as a ray through the camera
//    model (camera/K, camera/T_world_cam) against the scene's cylinders (not the
//    noisy depth): top cap -> top, side -> side, a miss -> -1.
// Segments are 2 * object + (0 top | 1 side).
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "teleintent/data/episode.h"

namespace teleintent::baselines {

struct RayHit {
  int segment = -1;  // -1: no hit
  double t = 0;      // ray parameter of the hit
};

// First hit of origin + t * dir (t > 0) with the cylinders.
RayHit ray_cylinders(const std::array<double, 3>& origin, const std::array<double, 3>& dir,
                     const std::vector<data::Cylinder>& objects);

struct RayBaselineConfig {
  int window = 5;             // samples averaged for the direction
  double min_speed = 0.02;    // m/s below which the previous prediction is kept
};

// Per-step predicted segment (-1 = none yet) for a grasp episode.
std::vector<int> ray_baseline(const data::Episode& ep, const RayBaselineConfig& cfg = {});

// Segment hit by the camera ray through continuous stored-image coordinates (u, v).
int segment_from_pixel(const data::Episode& ep, double u, double v);

}  // namespace teleintent::baselines
