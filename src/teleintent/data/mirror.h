// Left-right mirror image of a recorded episode, for training-time
// augmentation: the world reflected in the plane x = 0 and the sensor in its
// plane x = 0. That is one consistent reflection when the sensor's x axis is
// the world's (the simulator's teleoperation mapping, world x = gain v_x,
// docs/simulator.md); an operator reaching to its right becomes one reaching
// to its left. Labels and object order are unchanged.
#pragma once
#include "teleintent/data/episode.h"

namespace teleintent::data {

// Negates every x: the hand's position, velocity and palm normal (sensor
// frame), the effector's position and every scene point (objects, obstacles,
// start, goal, the object line's ends); yaws (hand and effector, measured
// about the vertical axis) change sign. The name gets the suffix "~mirror".
// Pick-and-place episodes only (the grasp scenario's images are not mirrored):
// a grasp episode is a DataError.
Episode mirror_x(const Episode& ep);

}  // namespace teleintent::data
