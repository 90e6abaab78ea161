// Reads numeric fields out of serialized ROS 1 messages of any type, driven by
// the message definition that travels with them (a bag connection's
// `message_definition`, or a subscriber's connection header). This is what
// lets one spec name `palm.position` of a Leap-style driver message, or
// `pose.position` of a geometry_msgs/PoseStamped, without compiled-in message
// headers for every driver. Hand-written because neither roscpp nor
// rosbag_storage exposes a run-time introspection API (ros_type_introspection
// is not packaged in Debian).
//
// A field path is dot-separated names with optional [index] on array fields
// ("hands[0].palm_position", "data", "" for the message itself). Its leaf is
// a numeric primitive (1 value), time/duration (seconds), a fixed or
// variable-length numeric array, or a message of numeric primitives only
// (geometry_msgs/Point -> x, y, z; Quaternion -> x, y, z, w).
#pragma once
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace teleintent::ros1 {

struct MsgType;

struct MsgField {
  std::string name;
  std::string type;         // primitive name or the full message type
  int array = -2;           // -2 not an array, -1 variable length, else the fixed length
  const MsgType* msg = nullptr;  // for a message field (nullptr for primitives)
  int prim_size = 0;        // bytes of one primitive element; 0 for string
};

struct MsgType {
  std::string name;  // package/Type
  std::vector<MsgField> fields;
  int64_t fixed_size = -1;  // serialized size when it never varies, else -1
};

// The definitions of one top-level type and everything it includes.
class MsgSchema {
 public:
  // Throws DecodeError (naming the type) when the text does not parse.
  MsgSchema(const std::string& datatype, const std::string& definition);
  const MsgType& root() const { return *types_.at(root_); }
  const std::string& datatype() const { return root_; }

 private:
  std::map<std::string, std::unique_ptr<MsgType>> types_;
  std::string root_;
};

struct DecodeError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// A path resolved against a schema; read() walks a serialized message.
class FieldReader {
 public:
  FieldReader() = default;
  // Throws DecodeError "type T has no field 'x' (it has: ...)" and the like.
  FieldReader(const MsgSchema& schema, const std::string& path);
  // Values of the leaf; DecodeError when the buffer is too short.
  void read(const uint8_t* data, size_t size, std::vector<double>& out) const;
  // Number of values the leaf gives (-1: variable).
  int count() const { return count_; }
  const std::string& leaf_type() const { return leaf_type_; }
  bool valid() const { return !steps_.empty() || root_leaf_; }

 private:
  struct Step {
    const MsgType* type;  // the message this step is in
    int field;            // index of the field to take
    int index;            // array index to take (-1: the whole field is the leaf)
  };
  std::vector<Step> steps_;
  const MsgType* root_leaf_ = nullptr;  // path "" : the message itself is the leaf
  int count_ = 0;
  std::string leaf_type_;
};

// True when the root type has `header.stamp` (std_msgs/Header first field).
bool has_header_stamp(const MsgSchema& schema);

}  // namespace teleintent::ros1
