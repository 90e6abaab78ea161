// The spec's fields as decoded values, shared by the bag importer and the
// node: a TopicDecoder turns one serialized message of a topic into the
// values of every spec field on that topic (and the message time), and
// assemble() turns the latest value of each field into a run-time
// HandSample in the schema's units and frames.
#pragma once
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "teleintent/ros/msg_decode.h"
#include "teleintent/ros/topic_spec.h"
#include "teleintent/runtime/target_predictor.h"

namespace teleintent::ros1 {

enum FieldId {
  kHandPosition,
  kHandVelocity,
  kHandPalmNormal,
  kHandYaw,
  kHandGrab,
  kHandTracked,
  kEffectorPosition,
  kEffectorYaw,
  kNumFields
};
const char* field_name(FieldId f);  // "hand.position", ...
const TopicField& spec_field(const RosSpec& spec, FieldId f);

struct FieldValue {
  double time = NAN;  // message time (s); NaN = none yet
  std::array<double, 4> v{};
  int n = 0;  // 1 scalar, 3 vector, 4 quaternion (x, y, z, w)
};

// Decoders for the spec fields carried by one topic, for one message type.
class TopicDecoder {
 public:
  TopicDecoder() = default;
  // Throws DataError "`where`: spec key 'hand.position.field': ..." when a
  // field path does not fit the type or gives the wrong number of values.
  TopicDecoder(const RosSpec& spec, const std::string& topic, const std::string& datatype, const std::string& definition,
               const std::string& where);
  // Fills the values of this topic's fields; returns the message time
  // (header.stamp when the spec says so and it is non-zero, else `receipt`).
  double decode(const uint8_t* data, size_t size, double receipt, std::array<FieldValue, kNumFields>& out) const;
  const std::vector<FieldId>& fields() const { return ids_; }
  const std::string& datatype() const { return datatype_; }

 private:
  std::string datatype_;
  std::shared_ptr<const MsgSchema> schema_;  // the readers point into it
  std::vector<FieldId> ids_;
  std::vector<FieldReader> readers_;
  FieldReader stamp_;
  bool use_header_ = false;
  mutable std::vector<double> buf_;
};

// The hand sample at `time` from the latest value of each field (fields the
// spec leaves out take their defaults). Lengths scale to metres, hand data
// map into the sensor frame, quaternions rotate palm_axis or give a yaw.
runtime::HandSample assemble(const RosSpec& spec, const std::array<FieldValue, kNumFields>& latest, double time);
// The effector's yaw (radians; 0 when the spec has no effector.yaw).
double effector_yaw(const RosSpec& spec, const std::array<FieldValue, kNumFields>& latest);

}  // namespace teleintent::ros1
