#include "teleintent/ros/fields.h"

#include "teleintent/core/error.h"
#include "teleintent/core/text.h"

namespace teleintent::ros1 {

namespace {

// Which value counts a field accepts.
bool accepts(FieldId f, int n) {
  switch (f) {
    case kHandPosition:
    case kHandVelocity:
    case kEffectorPosition: return n == 3;
    case kHandPalmNormal: return n == 3 || n == 4;
    case kHandYaw:
    case kEffectorYaw: return n == 1 || n == 4;
    default: return n == 1;
  }
}

const char* expected(FieldId f) {
  switch (f) {
    case kHandPosition:
    case kHandVelocity:
    case kEffectorPosition: return "3 numbers (x, y, z: a Point, Vector3 or float[3])";
    case kHandPalmNormal: return "3 numbers (a direction) or a Quaternion (rotating hand.palm_axis)";
    case kHandYaw:
    case kEffectorYaw: return "1 number (radians) or a Quaternion (its yaw about z)";
    default: return "1 number";
  }
}

// q (x, y, z, w) applied to v.
std::array<double, 3> rotate(const std::array<double, 4>& q, const std::array<double, 3>& v) {
  const double x = q[0], y = q[1], z = q[2], w = q[3];
  const double n = std::sqrt(x * x + y * y + z * z + w * w);
  const double a = x / n, b = y / n, c = z / n, d = w / n;
  const double R[9] = {1 - 2 * (b * b + c * c), 2 * (a * b - c * d),     2 * (a * c + b * d),
                       2 * (a * b + c * d),     1 - 2 * (a * a + c * c), 2 * (b * c - a * d),
                       2 * (a * c - b * d),     2 * (b * c + a * d),     1 - 2 * (a * a + b * b)};
  return {R[0] * v[0] + R[1] * v[1] + R[2] * v[2], R[3] * v[0] + R[4] * v[1] + R[5] * v[2],
          R[6] * v[0] + R[7] * v[1] + R[8] * v[2]};
}

double yaw_of(const FieldValue& f) {
  if (f.n == 1) return f.v[0];
  const double x = f.v[0], y = f.v[1], z = f.v[2], w = f.v[3];
  return std::atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z));
}

}  // namespace

const char* field_name(FieldId f) {
  static const char* names[kNumFields] = {"hand.position", "hand.velocity", "hand.palm_normal", "hand.yaw",
                                          "hand.grab",     "hand.tracked",  "effector.position", "effector.yaw"};
  return names[f];
}

const TopicField& spec_field(const RosSpec& s, FieldId f) {
  switch (f) {
    case kHandPosition: return s.hand.position;
    case kHandVelocity: return s.hand.velocity;
    case kHandPalmNormal: return s.hand.palm_normal;
    case kHandYaw: return s.hand.yaw;
    case kHandGrab: return s.hand.grab;
    case kHandTracked: return s.hand.tracked;
    case kEffectorPosition: return s.effector.position;
    default: return s.effector.yaw;
  }
}

TopicDecoder::TopicDecoder(const RosSpec& spec, const std::string& topic, const std::string& datatype,
                           const std::string& definition, const std::string& where)
    : datatype_(datatype) {
  std::shared_ptr<MsgSchema> schema;
  try {
    schema = std::make_shared<MsgSchema>(datatype, definition);
  } catch (const DecodeError& e) {
    throw DataError(where + ": topic '" + topic + "': cannot read its message definition (" + printable(e.what()) + ")");
  }
  for (int i = 0; i < kNumFields; ++i) {
    const auto id = FieldId(i);
    const TopicField& f = spec_field(spec, id);
    if (f.topic != topic) continue;
    const std::string key = std::string(field_name(id)) + ".field";
    FieldReader r;
    try {
      r = FieldReader(*schema, f.field);
    } catch (const DecodeError& e) {
      throw DataError(where + ": spec key '" + key + "': " + printable(e.what()));
    }
    if (r.count() >= 0 && !accepts(id, r.count()))
      throw DataError(where + ": spec key '" + key + "': '" + f.field + "' of " + datatype + " is " + r.leaf_type() +
                      " (" + std::to_string(r.count()) + " values); expected " + expected(id));
    ids_.push_back(id);
    readers_.push_back(std::move(r));
  }
  schema_ = schema;
  use_header_ = spec.stamp == "header" && has_header_stamp(*schema);
  try {
    if (use_header_) stamp_ = FieldReader(*schema, "header.stamp");
  } catch (const DecodeError& e) {  // a std_msgs/Header without a stamp: a damaged definition (spec key stamp: header)
    throw DataError(where + ": topic '" + topic + "': its message definition has no usable header stamp (" +
                    printable(e.what()) + ")");
  }
}

double TopicDecoder::decode(const uint8_t* data, size_t size, double receipt, std::array<FieldValue, kNumFields>& out) const {
  double t = receipt;
  if (use_header_) {
    stamp_.read(data, size, buf_);
    if (buf_[0] > 0) t = buf_[0];
  }
  for (size_t i = 0; i < ids_.size(); ++i) {
    readers_[i].read(data, size, buf_);
    if (!accepts(ids_[i], int(buf_.size())))
      throw DecodeError(std::string(field_name(ids_[i])) + ": the message gives " + std::to_string(buf_.size()) +
                        " values; expected " + expected(ids_[i]));
    FieldValue& v = out[ids_[i]];
    v.time = t;
    v.n = int(buf_.size());
    for (int k = 0; k < v.n; ++k) v.v[size_t(k)] = buf_[size_t(k)];
  }
  return t;
}

runtime::HandSample assemble(const RosSpec& spec, const std::array<FieldValue, kNumFields>& f, double time) {
  runtime::HandSample s;
  s.time = time;
  const double ls = spec.length_scale();
  auto vec = [&](FieldId id, double scale) {
    return std::array<double, 3>{f[id].v[0] * scale, f[id].v[1] * scale, f[id].v[2] * scale};
  };
  s.position = spec.hand_frame.to_sensor(vec(kHandPosition, ls), true);
  if (!spec.hand.velocity.empty()) s.velocity = spec.hand_frame.to_sensor(vec(kHandVelocity, ls), false);
  std::array<double, 3> normal = spec.hand.palm_axis;
  if (!spec.hand.palm_normal.empty())
    normal = f[kHandPalmNormal].n == 4 ? rotate(f[kHandPalmNormal].v, spec.hand.palm_axis) : vec(kHandPalmNormal, 1.0);
  s.palm_normal = spec.hand_frame.to_sensor(normal, false);
  s.yaw = spec.hand.yaw.empty() ? 0.f : float(yaw_of(f[kHandYaw]));
  s.grab = float(f[kHandGrab].v[0]);
  // a flag, as the data contract takes it: a value other than 1 counts as untracked (the import refuses
  // values other than 0 and 1; the node warns once)
  s.tracked = spec.hand.tracked.empty() || f[kHandTracked].v[0] == 1;
  const auto e = vec(kEffectorPosition, ls);
  s.effector = {e[0], e[1], e[2]};
  return s;
}

double effector_yaw(const RosSpec& spec, const std::array<FieldValue, kNumFields>& f) {
  return spec.effector.yaw.empty() ? 0.0 : yaw_of(f[kEffectorYaw]);
}

}  // namespace teleintent::ros1
