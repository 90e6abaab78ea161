// Left-right mirror image of a recorded pick-and-place episode, for
// training-time augmentation: the world reflected in the plane x = 0 and the
// sensor in its plane x = 0. That is one consistent reflection when the
// sensor's x axis is the world's (the simulator's teleoperation mapping,
// world x = gain v_x, docs/simulator.md): an operator reaching to its right
// becomes one reaching to its left. The scene keeps its conventions: the
// object line still runs from the operator's left to its right (its ends are
// swapped) and the objects are still numbered along it (their order is
// reversed, the labels follow), so in the line frame u becomes 1 - u and v
// keeps its sign: the effector stays on the operator's side of the line.
#pragma once
#include "teleintent/data/episode.h"

namespace teleintent::data {

// Negates every x: the hand's position, velocity and palm normal (sensor
// frame), the effector's position and every scene point (objects, obstacles,
// start, goal, the object line's ends); yaws (hand and effector, about the
// vertical axis) change sign. Swaps the line's ends, reverses the objects and
// maps target and initial_target i to K - 1 - i. The name gets the suffix
// "~mirror". A grasp episode (images, contact labels) is a DataError.
Episode mirror_x(const Episode& ep);

}  // namespace teleintent::data
