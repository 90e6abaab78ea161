// The ROS 1 message decoder (ros/msg_decode.h), driven by the message
// definition that travels with a bag connection. Input: line 1 the datatype,
// line 2 a field path, then the definition text up to a line "%%", then the
// serialized message bytes.
#include <string>

#include "fuzz_util.h"
#include "teleintent/ros/msg_decode.h"

namespace ros1 = teleintent::ros1;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string s(reinterpret_cast<const char*>(data), size);
  const size_t l1 = s.find('\n');
  if (l1 == std::string::npos) return 0;
  const size_t l2 = s.find('\n', l1 + 1);
  if (l2 == std::string::npos) return 0;
  const size_t sep = s.find("\n%%\n", l2);
  const std::string datatype = s.substr(0, l1), path = s.substr(l1 + 1, l2 - l1 - 1);
  const std::string definition = s.substr(l2 + 1, sep == std::string::npos ? std::string::npos : sep - l2 - 1);
  const std::string payload = sep == std::string::npos ? std::string() : s.substr(sep + 4);
  try {
    const ros1::MsgSchema schema(datatype, definition);
    (void)ros1::has_header_stamp(schema);
    const ros1::FieldReader reader(schema, path);
    std::vector<double> out;
    reader.read(reinterpret_cast<const uint8_t*>(payload.data()), payload.size(), out);
  } catch (const ros1::DecodeError&) {
  }
  return 0;
}
