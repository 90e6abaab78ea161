// The run-time stdin protocol (runtime/stdin_protocol.h): each input line is
// one message, parsed and validated as `predict --input -` does for both
// predictors (target: scene, sample; grasp: scene with camera, sample with
// a 4x4 depth frame), the fields either takes, and the order of the times.
#include <nlohmann/json.hpp>
#include <functional>
#include <sstream>

#include "fuzz_util.h"
#include "teleintent/runtime/stdin_protocol.h"

namespace protocol = teleintent::runtime::protocol;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  std::vector<uint8_t> bytes;
  std::vector<uint16_t> depth(16);  // the caller sizes the frame: image x image
  protocol::SampleTimes times;
  for (std::string line; std::getline(in, line);) {
    const auto target_plain = [](const protocol::Json& m) { protocol::check_target_fields(m, false); };
    const auto target_assist = [](const protocol::Json& m) { protocol::check_target_fields(m, true); };
    const auto grasp = [](const protocol::Json& m) { protocol::check_grasp_fields(m); };
    for (const std::function<void(const protocol::Json&)>& check :
         std::initializer_list<std::function<void(const protocol::Json&)>>{target_plain, target_assist, grasp})
      teleintent::fuzz::expect_clean([&] {
        try {
          check(protocol::parse_message(line, {"scene", "sample", "missing", "reset"}));
        } catch (const nlohmann::json::exception&) {
        }
      });
    teleintent::fuzz::expect_clean([&] {
      try {
        const auto m = protocol::parse_message(line, {"scene", "sample", "missing", "reset"});
        const std::string& type = protocol::message_type(m);
        if (type == "sample") {
          (void)protocol::hand_sample(m, protocol::time_of(m));
          if (m.contains("depth")) protocol::depth_frame(m, 4, bytes, depth);
          (void)times.next(m);
        } else if (type == "missing") {
          (void)times.next(m);
        } else if (type == "reset") {
          times.reset();
        } else if (type == "scene") {
          if (m.contains("camera") || m.contains("K")) {
            bool camera = false;
            (void)protocol::grasp_scene(m, 4, camera);
          } else {
            (void)protocol::target_scene(m);
          }
        }
        (void)protocol::error_reply(1, line);
      } catch (const nlohmann::json::exception&) {  // answered as "bad value" by predict (cmd_predict.cpp)
      }
    });
  }
  return 0;
}
