// The JSON-lines protocol of `predict --input -` (docs/runtime.md): parsing
// and validating one message with a real JSON parser (nlohmann/json, RFC
// 8259: no YAML extensions such as .nan or unquoted keys; duplicate keys and
// invalid UTF-8 refused), the same checks as the HDF5 path (finite values in
// their documented ranges, non-degenerate scenes, valid cameras), and the
// replies, UTF-8-safe. Every error is a DataError naming the field.
#pragma once
#include <nlohmann/json_fwd.hpp>

#include <array>
#include <cstdint>
#include <initializer_list>
#include <string>
#include <vector>

#include "teleintent/data/episode.h"
#include "teleintent/data/features.h"

namespace teleintent::runtime::protocol {

using Json = nlohmann::json;

// One line: a JSON object with a string "type" among `types`.
Json parse_message(const std::string& line, std::initializer_list<const char*> types);
const std::string& message_type(const Json& m);

// Refuses a field that this message type does not take, naming it and the
// ones it takes: a typo such as "gab" for "grab" would otherwise be ignored.
void check_fields(const Json& m, std::initializer_list<const char*> fields);
// check_fields with the fields of each message type of the target predictor
// (docs/runtime.md "The stdin protocol"; a sample's "command" only with
// `assist`, which reads it), and of the grasp predictor.
void check_target_fields(const Json& m, bool assist);
void check_grasp_fields(const Json& m);

// "time": required, finite, |t| <= 1e6 s (as the HDF5 path).
double time_of(const Json& m);

// The times of one scene's samples and missing samples: strictly increasing,
// as the HDF5 path requires of an episode. reset() at a scene or reset line.
class SampleTimes {
 public:
  void reset();
  // time_of(m), refused when not after the previous one since the reset
  double next(const Json& m);

 private:
  double last_ = 0;
  bool have_ = false;
};
// The hand fields of a "sample": a field the sample lacks is NaN (the
// predictor holds the step when its model uses it); present ones must be
// finite (vectors [x, y, z], |v| <= 1e6), grab in [0, 1], tracked a boolean
// or 0/1.
data::FeatureSample hand_sample(const Json& m, double time);
// The optional "command" of a sample: the operator's command [ux, uy]
// (world, m/s, finite, |u| <= 1e6) for `predict --assist`; false when absent.
bool operator_command(const Json& m, std::array<double, 2>& out);
// A pick_place "scene": objects (required) and obstacles as [x, y, radius]
// with radius > 0, line [[x, y], [x, y]] with distinct ends, start [x, y(, z)].
data::Scene target_scene(const Json& m);
// A grasp "scene": objects [x, y, z_base, radius, height] (radius, height > 0);
// `camera` set when K and T_world_cam are given (pinhole K, rigid T_world_cam).
data::Episode grasp_scene(const Json& m, int64_t image, bool& camera);
// "depth": base64 of height x width little-endian uint16 millimetres into `out`.
void depth_frame(const Json& m, int64_t image, std::vector<uint8_t>& bytes, std::vector<uint16_t>& out);

// {"error": "line N: MESSAGE"}, the message as a JSON string (invalid UTF-8 replaced).
std::string error_reply(int64_t line, const std::string& message);
// `s` as a JSON string literal, quotes included (invalid UTF-8 replaced).
std::string json_string(const std::string& s);

// Standard base64 (RFC 4648, '=' padding); false on a bad character or length.
bool base64_decode(const std::string& in, std::vector<uint8_t>& out);

}  // namespace teleintent::runtime::protocol
