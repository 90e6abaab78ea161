#include "teleintent/data/mirror.h"

#include <algorithm>
#include <utility>

#include "teleintent/core/error.h"

namespace teleintent::data {

namespace {
void flip(std::vector<Vec3>& v) {
  for (Vec3& p : v) p[0] = -p[0];
}
void flip(std::vector<Cylinder>& v) {
  for (Cylinder& c : v) c.x = -c.x;
}
void flip(std::vector<float>& yaw) {
  for (float& y : yaw) y = -y;
}
}  // namespace

Episode mirror_x(const Episode& ep) {
  if (!ep.grasp.depth.empty() || !ep.grasp.hand_direction.empty() || !ep.grasp.grasp_type.empty())
    throw DataError("episode '" + ep.name + "': mirror_x takes pick_place episodes, not grasp ones (images, contact labels)");
  Episode m = ep;
  m.name += "~mirror";
  flip(m.hand_position);
  flip(m.hand_velocity);
  flip(m.hand_palm_normal);
  flip(m.effector_position);
  flip(m.hand_yaw);
  flip(m.effector_yaw);
  flip(m.scene.objects);
  flip(m.scene.obstacles);
  m.scene.start[0] = -m.scene.start[0];
  m.scene.goal[0] = -m.scene.goal[0];
  for (Vec3& p : m.scene.line) p[0] = -p[0];
  // back to the scene's conventions: the line from the operator's left to its
  // right, the objects numbered along it
  std::swap(m.scene.line[0], m.scene.line[1]);
  std::reverse(m.scene.objects.begin(), m.scene.objects.end());
  const int64_t K = static_cast<int64_t>(m.scene.objects.size());
  m.target = K - 1 - m.target;
  if (m.initial_target >= 0) m.initial_target = K - 1 - m.initial_target;
  return m;
}

}  // namespace teleintent::data
