// The resolved config of `teleintent simulate` (configs/sim/*.yaml): the run
// keys, the output and the scenario's section. Shared by the command and the
// config fuzz target (tests/fuzz/fuzz_config.cpp), so that the fuzzer reads
// exactly what the command reads.
#pragma once
#include <string>

#include "teleintent/core/config.h"
#include "teleintent/core/run_config.h"
#include "teleintent/sim/grasp.h"
#include "teleintent/sim/pick_place_config.h"

namespace teleintent::sim {

struct SimConfig {
  std::string scenario = "pick_place";
  PickPlaceConfig pick_place;
  GraspConfig grasp;
  template <class V>
  void visit(V& v) {
    v.choice("scenario", scenario, {"pick_place", "grasp"}, "simulated scenario: A pick_place, B grasp (depth camera)");
    if (scenario == "grasp") grasp.visit(v);
    else pick_place.visit(v);
  }
};

struct SimulateConfig {
  RunCommon common{"simulate"};
  std::string out = "data/pick_place.h5";
  int gzip_level = 4;
  SimConfig sim;
  template <class V>
  void visit(V& v) {
    common.visit(v);
    v("out", out, "output HDF5 file (written atomically)");
    v("gzip_level", gzip_level, 0, 9, "gzip level of image datasets");
    v.section("sim", sim);
  }
};

}  // namespace teleintent::sim
