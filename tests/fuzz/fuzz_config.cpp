// The config layer: a YAML file plus `--set` overrides, resolved into the
// simulator's config (both scenarios) as `simulate --config F --set ...` does.
// Input: the file's text; lines "--set KEY=VALUE" are taken out as overrides.
#include <sstream>

#include "fuzz_util.h"
#include "teleintent/core/config.h"
#include "teleintent/core/run_config.h"
#include "teleintent/sim/grasp.h"
#include "teleintent/sim/pick_place_config.h"

namespace {
using namespace teleintent;

struct FuzzSim {
  std::string scenario = "pick_place";
  sim::PickPlaceConfig pick_place;
  sim::GraspConfig grasp;
  template <class V>
  void visit(V& v) {
    v.choice("scenario", scenario, {"pick_place", "grasp"}, "scenario");
    if (scenario == "grasp") grasp.visit(v);
    else pick_place.visit(v);
  }
};

struct FuzzConfig {
  RunCommon common;
  FuzzSim sim;
  template <class V>
  void visit(V& v) {
    common.visit(v);
    v.section("sim", sim);
  }
};
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string file, line;
  std::vector<std::string> sets;
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  while (std::getline(in, line)) {
    if (line.rfind("--set ", 0) == 0) sets.push_back(line.substr(6));
    else file += line + "\n";
  }
  const std::string path = fuzz::as_file(reinterpret_cast<const uint8_t*>(file.data()), file.size(), ".yaml");
  fuzz::expect_clean([&] {
    const auto c = config::load<FuzzConfig>(path, sets);
    (void)config::to_yaml(c);  // the resolved config prints (what every run folder saves)
  });
  return 0;
}
