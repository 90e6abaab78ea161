#include <catch2/catch.hpp>
#include <hdf5.h>

#include <cmath>
#include <filesystem>
#include <tuple>

#include "teleintent/core/error.h"
#include "teleintent/data/episode_codec.h"
#include "teleintent/data/h5_store.h"
#include "teleintent/sim/simulate.h"
#include "test_util.h"

using namespace teleintent;
using testutil::TempDir;

namespace {

data::Dataset small_pick_place(int episodes = 6, uint64_t seed = 5) {
  sim::PickPlaceConfig cfg;
  cfg.episodes = episodes;
  cfg.splits.test_per_group = 1;
  return sim::simulate_pick_place(cfg, seed, 1).dataset;
}

data::Dataset small_grasp() {
  data::Dataset ds;
  ds.info.scenario = data::Scenario::kGrasp;
  ds.info.generator = "unit test";
  data::Episode ep;
  ep.name = "g0";
  ep.group = "obj0_side";
  const int T = 4, H = 5, W = 6;
  for (int t = 0; t < T; ++t) {
    ep.time.push_back(0.02 * t);
    ep.hand_position.push_back({0.01f * t, 0.2f, -0.01f * t});
    ep.hand_velocity.push_back({0.6f, 0.f, -0.6f});
    ep.hand_palm_normal.push_back({1.f, 0.f, 0.f});
    ep.hand_yaw.push_back(0.1f);
    ep.hand_grab.push_back(t / 3.0f);
    ep.hand_tracked.push_back(t == 2 ? 0 : 1);
    ep.effector_position.push_back({0.f, 0.1f * t, 0.2f});
    ep.effector_yaw.push_back(0.f);
    ep.grasp.hand_direction.push_back({0.f, 0.f, -1.f});
  }
  ep.scene.objects = {{0.f, 0.5f, 0.f, 0.03f, 0.1f}, {0.2f, 0.5f, 0.f, 0.03f, 0.12f}};
  ep.scene.start = {0, 0, 0.3f};
  ep.scene.goal = {0, 0.5f, 0.1f};
  auto& g = ep.grasp;
  g.height = H;
  g.width = W;
  for (int i = 0; i < T * H * W; ++i) {
    g.depth.push_back(static_cast<uint16_t>(500 + i));
    g.mask.push_back(i % 3 == 0);
  }
  g.K = {50, 0, 3, 0, 50, 2.5, 0, 0, 1};
  for (int i = 0; i < 16; ++i) g.T_world_cam[i] = i % 5 == 0;
  g.contact_point = {0.2f, 0.47f, 0.06f};
  g.contact_pixel = {3.5f, 2.0f};
  g.contact_palm_normal = {0, 1, 0};
  g.segment = 3;
  g.contact_step = 3;
  g.grasp_type = "side";
  data::derive_grab_labels(ep);
  ds.episodes.push_back(ep);
  return ds;
}

void require_equal(const data::Episode& a, const data::Episode& b) {
  CHECK(a.name == b.name);
  CHECK(a.target == b.target);
  CHECK(a.group == b.group);
  CHECK(a.switch_step == b.switch_step);
  CHECK(a.time == b.time);
  CHECK(a.hand_position == b.hand_position);
  CHECK(a.hand_velocity == b.hand_velocity);
  CHECK(a.hand_palm_normal == b.hand_palm_normal);
  CHECK(a.hand_yaw == b.hand_yaw);
  CHECK(a.hand_grab == b.hand_grab);
  CHECK(a.hand_tracked == b.hand_tracked);
  CHECK(a.effector_position == b.effector_position);
  CHECK(a.effector_yaw == b.effector_yaw);
  CHECK(a.scene.objects.size() == b.scene.objects.size());
  CHECK(a.scene.obstacles.size() == b.scene.obstacles.size());
  CHECK(a.scene.goal == b.scene.goal);
  CHECK(a.grab_step == b.grab_step);
  CHECK(a.release_step == b.release_step);
}

}  // namespace

TEST_CASE("pick_place datasets round-trip exactly", "[h5]") {
  TempDir t;
  const auto ds = small_pick_place();
  data::write_dataset(t / "pp.h5", ds);
  const auto back = data::read_dataset(t / "pp.h5");
  CHECK(back.info.scenario == data::Scenario::kPickPlace);
  CHECK(back.info.rate_hz == ds.info.rate_hz);
  CHECK(back.info.generator == ds.info.generator);
  REQUIRE(back.episodes.size() == ds.episodes.size());
  for (size_t i = 0; i < ds.episodes.size(); ++i) require_equal(ds.episodes[i], back.episodes[i]);
  CHECK(back.episodes[0].scene.line[1] == ds.episodes[0].scene.line[1]);
  CHECK(back.splits.train == ds.splits.train);
  CHECK(back.splits.test == ds.splits.test);
}

TEST_CASE("grasp datasets round-trip with chunked, compressed images", "[h5]") {
  TempDir t;
  const auto ds = small_grasp();
  data::write_dataset(t / "g.h5", ds, {6});
  const auto back = data::read_dataset(t / "g.h5");
  REQUIRE(back.episodes.size() == 1);
  const auto& a = ds.episodes[0].grasp;
  const auto& b = back.episodes[0].grasp;
  require_equal(ds.episodes[0], back.episodes[0]);
  CHECK(b.height == 5);
  CHECK(b.width == 6);
  CHECK(b.depth == a.depth);
  CHECK(b.mask == a.mask);
  CHECK(b.K == a.K);
  CHECK(b.T_world_cam == a.T_world_cam);
  CHECK(b.hand_direction == a.hand_direction);
  CHECK(b.contact_point == a.contact_point);
  CHECK(b.contact_pixel == a.contact_pixel);
  CHECK(b.segment == 3);
  CHECK(b.contact_step == 3);
  CHECK(b.grasp_type == "side");
  // Reading without images keeps everything else.
  data::EpisodeReader r(t / "g.h5");
  const auto lean = r.read("g0", false);
  CHECK(lean.grasp.depth.empty());
  CHECK(lean.grasp.height == 5);
  CHECK(lean.grasp.segment == 3);
}

TEST_CASE("identical content gives byte-identical files", "[h5]") {
  TempDir t;
  const auto ds = small_pick_place(4);
  data::write_dataset(t / "a.h5", ds);
  data::write_dataset(t / "b.h5", ds);
  CHECK(testutil::read_file(t / "a.h5") == testutil::read_file(t / "b.h5"));
  const auto g = small_grasp();
  data::write_dataset(t / "c.h5", g);
  data::write_dataset(t / "d.h5", g);
  CHECK(testutil::read_file(t / "c.h5") == testutil::read_file(t / "d.h5"));
}

TEST_CASE("the writer validates first and never clobbers an existing file", "[h5]") {
  TempDir t;
  const std::string out = t / "keep.h5";
  testutil::write_file(out, "precious");
  auto ds = small_pick_place(3);
  ds.episodes[1].hand_velocity[5][2] = NAN;
  CHECK_THROWS_WITH(data::write_dataset(out, ds),
                    Catch::Contains(out + ": episode '" + ds.episodes[1].name + "': dataset 'hand/velocity': non-finite"));
  ds.episodes[1].hand_velocity[5][2] = 0.f;
  // finite but absurd: coordinates, angles and radii have bounds (1e30 was stored and read back)
  ds.episodes[1].hand_position[2][0] = 1e30f;
  CHECK_THROWS_WITH(data::write_dataset(out, ds),
                    Catch::Contains("dataset 'hand/position': value 1.00000002e+30 at element 6: expected |v| <= 1e6"));
  ds.episodes[1].hand_position[2][0] = 0.f;
  ds.episodes[1].effector_yaw[0] = -2e6f;
  CHECK_THROWS_WITH(data::write_dataset(out, ds), Catch::Contains("dataset 'effector/yaw': value -2000000 at element 0"));
  ds.episodes[1].effector_yaw[0] = 0.f;
  const float r = ds.episodes[1].scene.objects[0].radius;
  ds.episodes[1].scene.objects[0].radius = 200.f;
  CHECK_THROWS_WITH(data::write_dataset(out, ds),
                    Catch::Contains("dataset 'scene/objects': row 0: radius 200, expected (0, 100] m"));
  ds.episodes[1].scene.objects[0].radius = r;
  ds.episodes[2].name = ds.episodes[0].name;
  CHECK_THROWS_WITH(data::write_dataset(out, ds), Catch::Contains("duplicate episode name"));
  ds.episodes[2].name = "bad/name";
  CHECK_THROWS_WITH(data::write_dataset(out, ds), Catch::Contains("invalid episode name"));
  CHECK(testutil::read_file(out) == "precious");
  size_t files = 0;
  for (auto& e : std::filesystem::directory_iterator(t.path)) files += e.is_regular_file();
  CHECK(files == 1);  // no temporary left behind
  ds.episodes[2].name = "ep_fixed";
  ds.splits = {};
  data::write_dataset(out, ds);  // a valid dataset replaces it
  CHECK(data::EpisodeReader(out).names().size() == 3);
}

TEST_CASE("reading a missing path or a folder is an I/O error naming it", "[h5]") {
  TempDir t;
  CHECK_THROWS_WITH(data::EpisodeReader(t / "nope.h5"), t / "nope.h5" + ": no such file");
  CHECK_THROWS_WITH(data::EpisodeReader(t.path.string()), Catch::Contains("not a regular file"));
  std::filesystem::create_symlink(t / "loop_b.h5", t / "loop_a.h5");
  std::filesystem::create_symlink(t / "loop_a.h5", t / "loop_b.h5");
  CHECK_THROWS_WITH(data::EpisodeReader(t / "loop_a.h5"), t / "loop_a.h5" + ": cannot open: Too many levels of symbolic links");
}

TEST_CASE("a dangling link is an error naming it, not an absent optional dataset", "[h5]") {
  TempDir t;
  const std::string f = t / "pp.h5";
  data::write_dataset(f, small_pick_place());
  // /splits/test and an episode's optional hand/tracked become soft links to nothing
  const auto relink = [&](const std::string& path) {
    const hid_t h = H5Fopen(f.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    REQUIRE(h >= 0);
    REQUIRE(H5Ldelete(h, path.c_str(), H5P_DEFAULT) >= 0);
    REQUIRE(H5Lcreate_soft("/nowhere", h, path.c_str(), H5P_DEFAULT, H5P_DEFAULT) >= 0);
    REQUIRE(H5Fclose(h) >= 0);
  };
  relink("/splits/test");
  CHECK_THROWS_WITH(data::EpisodeReader(f), Catch::Contains(f + ": splits: 'test': a link that points to nothing"));
  data::write_dataset(f, small_pick_place());
  const std::string first = data::EpisodeReader(f).names()[0];
  relink("/episodes/" + first + "/hand/tracked");
  data::EpisodeReader r(f);
  CHECK_THROWS_WITH(r.read(first, false), Catch::Contains("'hand/tracked': a link that points to nothing"));
}

namespace {
size_t passthrough(unsigned, size_t, const unsigned[], size_t nbytes, size_t*, void**) { return nbytes; }
}  // namespace

TEST_CASE("a dataset compressed with a filter this libhdf5 lacks is named as such, not as corrupt", "[h5]") {
  TempDir t;
  const std::string f = t / "pp.h5";
  data::write_dataset(f, small_pick_place());
  const std::string first = data::EpisodeReader(f).names()[0];
  const std::string path = "/episodes/" + first + "/hand/position";
  // rewrite one dataset through a filter registered here only (a stand-in for a plugin compressor)
  const H5Z_filter_t kId = 32050;
  const H5Z_class2_t cls = {H5Z_CLASS_T_VERS, kId, 1, 1, "teleintent test filter", nullptr, nullptr, passthrough};
  REQUIRE(H5Zregister(&cls) >= 0);
  {
    const hid_t h = H5Fopen(f.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    REQUIRE(h >= 0);
    hid_t d = H5Dopen2(h, path.c_str(), H5P_DEFAULT);
    const hid_t space = H5Dget_space(d), type = H5Dget_type(d);
    hsize_t dims[2] = {0, 0};
    REQUIRE(H5Sget_simple_extent_dims(space, dims, nullptr) == 2);
    std::vector<char> bytes(H5Tget_size(type) * dims[0] * dims[1]);
    REQUIRE(H5Dread(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, bytes.data()) >= 0);
    H5Dclose(d);
    REQUIRE(H5Ldelete(h, path.c_str(), H5P_DEFAULT) >= 0);
    const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
    REQUIRE(H5Pset_chunk(dcpl, 2, dims) >= 0);
    REQUIRE(H5Pset_filter(dcpl, kId, H5Z_FLAG_MANDATORY, 0, nullptr) >= 0);
    d = H5Dcreate2(h, path.c_str(), type, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
    REQUIRE(d >= 0);
    REQUIRE(H5Dwrite(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, bytes.data()) >= 0);
    H5Dclose(d), H5Pclose(dcpl), H5Tclose(type), H5Sclose(space);
    REQUIRE(H5Fclose(h) >= 0);
  }
  CHECK_NOTHROW(data::EpisodeReader(f).read(first, false));  // with the filter it reads
  REQUIRE(H5Zunregister(kId) >= 0);
  data::EpisodeReader r(f);
  CHECK_THROWS_WITH(r.read(first, false), Catch::Contains("'hand/position'") &&
                                              Catch::Contains("compressed with HDF5 filter 32050 (teleintent test filter)") &&
                                              Catch::Contains("which this libhdf5 lacks"));
}

TEST_CASE("grab labels are derived from the grab strength when not stored", "[h5]") {
  data::Episode ep;
  ep.hand_grab = {0, 0.2f, 0.5f, 0.9f, 0.7f, 0.3f, 0};
  ep.time.resize(ep.hand_grab.size());
  data::derive_grab_labels(ep);
  CHECK(ep.grab_step == 2);
  CHECK(ep.release_step == 5);
  CHECK(ep.reach_end() == 2);
  ep.hand_grab.assign(7, 0.1f);
  data::derive_grab_labels(ep);
  CHECK(ep.grab_step == -1);
  CHECK(ep.reach_end() == 7);
}

TEST_CASE("grasp cameras and labels outside their ranges are refused, naming the dataset", "[h5]") {
  const auto good = small_grasp().episodes[0];
  REQUIRE_NOTHROW(data::validate_episode(good, data::Scenario::kGrasp, "f.h5: episode 'g0'"));
  auto refused = [&](auto change, const char* what) {
    data::Episode ep = good;
    change(ep.grasp);
    CHECK_THROWS_WITH(data::validate_episode(ep, data::Scenario::kGrasp, "f.h5: episode 'g0'"),
                      Catch::Contains("f.h5: episode 'g0'") && Catch::Contains(what));
  };
  refused([](data::GraspData& g) { g.K.fill(0.f); }, "dataset 'camera/K': expected pinhole intrinsics");
  refused([](data::GraspData& g) { g.K[4] = -50.f; }, "camera/K");
  refused([](data::GraspData& g) { g.T_world_cam[0] = 2.f; }, "dataset 'camera/T_world_cam': expected a rigid transform");
  refused([](data::GraspData& g) { g.T_world_cam[0] = -1.f; }, "camera/T_world_cam");  // a reflection, det -1
  refused([](data::GraspData& g) { g.T_world_cam[15] = 0.f; }, "camera/T_world_cam");
  refused([](data::GraspData& g) { g.contact_pixel = {1e9f, -5.f}; }, "dataset 'label/contact_pixel'");
  refused([](data::GraspData& g) { g.contact_palm_normal = {0.f, 0.f, 0.f}; }, "dataset 'label/palm_normal': expected a unit vector");
}

TEST_CASE("episode times far from the episode start are refused", "[h5]") {
  auto ds = small_pick_place(1);
  auto& ep = ds.episodes[0];
  REQUIRE_NOTHROW(data::validate_episode(ep, data::Scenario::kPickPlace, "f.h5: episode 'e'"));
  for (auto& t : ep.time) t += 1e300;
  ep.time.back() *= 2;  // still increasing
  CHECK_THROWS_WITH(data::validate_episode(ep, data::Scenario::kPickPlace, "f.h5: episode 'e'"),
                    Catch::StartsWith("f.h5: episode 'e': dataset 'time': expected seconds from the episode start"));
}

namespace {
// TELEINTENT_DIRECT_READ=1 for the guard's life: the file read in this process.
struct DirectRead {
  DirectRead() { ::setenv("TELEINTENT_DIRECT_READ", "1", 1); }
  ~DirectRead() { ::unsetenv("TELEINTENT_DIRECT_READ"); }
};

// Everything the file stores, as bytes: the dataset written again.
std::string rewritten(const data::Dataset& ds, const std::filesystem::path& path) {
  data::write_dataset(path, ds);
  return testutil::read_file(path);
}
}  // namespace

TEST_CASE("a file read in the isolated child comes back as a read in this process gives it", "[h5]") {
  TempDir t;
  auto pp = small_pick_place(8, 21);
  pp.episodes[1].operator_style = "curved";
  pp.episodes[2].initial_target = 1, pp.episodes[2].switch_step = 5;
  data::write_dataset(t / "pp.h5", pp);
  data::write_dataset(t / "g.h5", small_grasp());
  for (const char* name : {"pp.h5", "g.h5"}) {
    for (const bool images : {true, false}) {
      const auto isolated = data::read_dataset(t / name, images);
      data::Dataset direct;
      {
        DirectRead d;
        direct = data::read_dataset(t / name, images);
      }
      REQUIRE(isolated.episodes.size() == direct.episodes.size());
      CHECK(isolated.info.schema == direct.info.schema);
      CHECK(isolated.info.minor == direct.info.minor);
      for (size_t i = 0; i < direct.episodes.size(); ++i) {  // the fields the writer does not store
        CHECK(isolated.episodes[i].grasp.has_images == direct.episodes[i].grasp.has_images);
        CHECK(isolated.episodes[i].labels_stored == direct.episodes[i].labels_stored);
        CHECK(isolated.episodes[i].complete == direct.episodes[i].complete);
      }
      if (images) CHECK(rewritten(isolated, t / "a.h5") == rewritten(direct, t / "b.h5"));
    }
  }
  // The rewrite compares something: a changed field changes the bytes.
  auto changed = data::read_dataset(t / "pp.h5");
  changed.episodes[2].switch_step = 6;
  CHECK(rewritten(changed, t / "a.h5") != rewritten(data::read_dataset(t / "pp.h5"), t / "b.h5"));
}

TEST_CASE("the isolated reader's episode encoding refuses bytes that are not one whole episode", "[h5]") {
  const auto ep = small_grasp().episodes[0];
  const std::string bytes = data::encode_episode(ep);
  const auto back = data::decode_episode(bytes);
  CHECK(back.grasp.depth == ep.grasp.depth);
  CHECK(back.grasp.hand_direction == ep.grasp.hand_direction);
  CHECK(back.hand_tracked == ep.hand_tracked);
  CHECK(data::encode_episode(back) == bytes);
  CHECK_THROWS_WITH(data::decode_episode(std::string_view(bytes).substr(0, bytes.size() - 1)),
                    Catch::Contains("malformed bytes"));
  CHECK_THROWS_WITH(data::decode_episode(bytes + "x"), Catch::Contains("malformed bytes"));
  std::string huge = bytes;
  huge[0] = '\xff';  // the name's length: more than the bytes hold
  CHECK_THROWS_WITH(data::decode_episode(huge), Catch::Contains("malformed bytes"));
  data::FileInfo info;
  data::Splits splits;
  data::decode_header(data::encode_header(small_pick_place(6).info, small_pick_place(6).splits), info, splits);
  CHECK(splits.test == small_pick_place(6).splits.test);
  CHECK_THROWS_WITH(data::decode_header("abc", info, splits), Catch::Contains("malformed"));
}

TEST_CASE("a damaged shape that asks for more memory than there is names the dataset and the shape", "[h5]") {
  // One byte of the good fixture each (found with scripts/damage_search.py, seeds 121 and 149): it was
  // 'teleintent: error: std::bad_alloc', exit 1, naming neither the file nor the dataset.
  TempDir t;
  const std::string clean = testutil::read_file(testutil::fixture("h5/good/pp_vlen_float32.h5"));
  REQUIRE(clean.size() == 42824);
  const std::vector<std::tuple<size_t, char, std::string>> cases{
      {40270, '\x5a', "splits: dataset 'val': its shape (25332747903959041,) is beyond this machine's memory"},
      {26220, '\x14', "dataset 'scene/obstacles': its shape (85899345920, 5) is beyond this machine's memory"}};
  for (const auto& [at, byte, says] : cases) {
    INFO(at);
    std::string bytes = clean;
    REQUIRE(bytes[at] == '\0');
    bytes[at] = byte;
    const std::string p = t / "damaged.h5";
    testutil::write_file(p, bytes);
    CHECK_THROWS_AS(data::read_dataset(p), DataError);
    CHECK_THROWS_WITH(data::read_dataset(p), Catch::StartsWith(p + ": ") && Catch::Contains(says));
    DirectRead d;
    CHECK_THROWS_WITH(data::read_dataset(p), Catch::StartsWith(p + ": ") && Catch::Contains(says));
  }
}
