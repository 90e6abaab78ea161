// Files written by another tool (h5py, scripts/make_h5_fixtures.py) must load;
// every file of the broken corpus must fail with its own one-line message.
#include <catch2/catch.hpp>

#include <fstream>

#include "teleintent/core/error.h"
#include "teleintent/data/h5_store.h"
#include "test_util.h"

using namespace teleintent;
using testutil::fixture;

TEST_CASE("h5py defaults: variable-length strings, float32, arbitrary names, splits", "[fixtures]") {
  const auto ds = data::read_dataset(fixture("h5/good/pp_vlen_float32.h5"));
  CHECK(ds.info.generator == "h5py fixture writer");
  REQUIRE(ds.episodes.size() == 3);
  std::vector<std::string> names;
  for (const auto& e : ds.episodes) names.push_back(e.name);
  CHECK(std::find(names.begin(), names.end(), "ép 2 (retry)") != names.end());
  CHECK(ds.splits.train == std::vector<std::string>{"subject03_trial-7"});
  CHECK(ds.splits.test == std::vector<std::string>{"zz last"});
  const auto& e = ds.episodes[0];
  CHECK(e.num_samples() == 8);
  CHECK(e.target == 1);
  CHECK(e.grab_step == 4);
  CHECK(e.labels_stored);
  CHECK(e.time[1] == Approx(1.0 / 60));
  CHECK(e.hand_palm_normal[3][1] == -1.f);
}

TEST_CASE("fixed-length strings, float64 data, gzip chunks, extra keys, no optional fields", "[fixtures]") {
  data::EpisodeReader r(fixture("h5/good/pp_fixed_float64_extra.h5"));
  CHECK(r.info().minor == 3);
  CHECK(r.info().rate_hz == 60.0);
  CHECK(r.names() == std::vector<std::string>{"0"});
  CHECK(r.splits().test == std::vector<std::string>{"0"});
  const auto e = r.read("0");
  CHECK(e.group == "direct");
  CHECK(e.hand_tracked == std::vector<uint8_t>(8, 1));  // absent: all tracked
  CHECK(e.initial_target == -1);
  CHECK(!e.labels_stored);
  // grab = clip(linspace(-0.5, 1.2, 8), 0, 1): first >= 0.5 at index 5
  CHECK(e.grab_step == 5);
  CHECK(e.effector_position[7][1] == Approx(0.5f));
}

TEST_CASE("grasp files from h5py load with images and camera", "[fixtures]") {
  const auto ds = data::read_dataset(fixture("h5/good/grasp_small.h5"));
  REQUIRE(ds.episodes.size() == 2);
  const auto& g = ds.episodes[0].grasp;
  CHECK(g.height == 12);
  CHECK(g.width == 12);
  CHECK(g.depth.size() == 8u * 12 * 12);
  CHECK(g.depth[0] == 0);            // first image row zeroed by the writer
  CHECK(g.depth[12 * 12 + 12] >= 400);
  CHECK(g.K[0] == 6.f);
  CHECK(g.grasp_type == "top");
  CHECK(g.hand_direction.size() == 8);
  CHECK(ds.episodes[1].grasp.hand_direction.empty());
  CHECK(ds.episodes[1].grasp.segment == 7);
}

TEST_CASE("every broken file is rejected with its specific one-line message", "[fixtures]") {
  std::ifstream in(fixture("h5/bad/EXPECTED.tsv"));
  REQUIRE(in);
  int n = 0;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    const auto tab = line.find('\t');
    const std::string file = fixture("h5/bad/" + line.substr(0, tab));
    const std::string expect = line.substr(tab + 1);
    INFO(file);
    std::string msg;
    try {
      data::read_dataset(file);
    } catch (const Error& e) {
      msg = e.what();
      CHECK((e.exit_code() >= 1 && e.exit_code() <= 127));
    }
    CHECK_THAT(msg, Catch::Contains(file) && Catch::Contains(expect));
    CHECK(msg.find('\n') == std::string::npos);
    ++n;
  }
  CHECK(n >= 15);
}
