// `teleintent import csv` (data/csv_import.h): a simulated dataset exported to
// CSV (other units, the hand in a world frame, dropout rows left empty, one
// scene per episode in a side file) imports back to the same episodes; the
// result is accepted by inspect, train and eval; bad rows and specs are refused
// with file, line and column, and leave no output file.
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <tuple>

#include "teleintent/data/csv_import.h"
#include "teleintent/data/h5_store.h"
#include "import_util.h"
#include "test_util.h"

using namespace teleintent;
using testutil::run_cli;
using testutil::TempDir;
using testutil::num;
namespace fs = std::filesystem;

namespace {

void write(const std::string& path, const std::string& text) {
  std::ofstream(path) << text;
}

// R = Rz(30) Ry(-10) Rx(90) of the spec below, row-major.
std::array<double, 9> spec_rotation() {
  const double r = M_PI / 2, p = -10 * M_PI / 180, y = 30 * M_PI / 180;
  const double cr = std::cos(r), sr = std::sin(r), cp = std::cos(p), sp = std::sin(p), cy = std::cos(y), sy = std::sin(y);
  return {cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr, sy * cp, sy * sp * sr + cy * cr,
          sy * sp * cr - cy * sr, -sp, cp * sr, cp * cr};
}
const std::array<double, 3> kT{0.1, -0.2, 0.3};

// world = R^T (sensor - t)
std::array<double, 3> to_world(const data::Vec3& s, bool translate) {
  const auto R = spec_rotation();
  double d[3];
  for (int i = 0; i < 3; ++i) d[i] = s[i] - (translate ? kT[i] : 0.0);
  std::array<double, 3> w{};
  for (int i = 0; i < 3; ++i) w[i] = R[i] * d[0] + R[3 + i] * d[1] + R[6 + i] * d[2];
  return w;
}

const char* kSpec = R"(rate_hz: 60
generator: csv round trip
delimiter: ";"
columns:
  time: t_ms
  hand_position: [hx, hy, hz]
  hand_velocity: [vx, vy, vz]
  hand_palm_normal: [nx, ny, nz]
  hand_yaw: yaw
  hand_grab: grab
  hand_tracked: tracked
  effector_position: [ex, ey, ez]
  effector_yaw: eyaw
  episode: episode
  target: target
  group: group
  split: split
units: {time: ms, length: mm, angle: deg}
hand: {frame: world, translation: [0.1, -0.2, 0.3], rpy_deg: [90, -10, 30]}
scene_file: scenes.yaml
)";

// The dataset as one ';'-separated CSV (mm, ms, deg, hand in the world frame;
// hand fields of untracked rows left empty) plus a scene file.
void export_csv(const data::Dataset& ds, const std::string& dir) {
  std::ostringstream csv;
  csv << "episode;t_ms;hx;hy;hz;vx;vy;vz;nx;ny;nz;yaw;grab;tracked;ex;ey;ez;eyaw;target;group;split\n";
  auto split = [&](const std::string& n) {
    for (const auto& s : ds.splits.train)
      if (s == n) return "train";
    for (const auto& s : ds.splits.val)
      if (s == n) return "val";
    return "test";
  };
  for (const auto& e : ds.episodes) {
    for (int64_t t = 0; t < e.num_samples(); ++t) {
      const bool tr = e.hand_tracked[t] != 0;
      const auto p = to_world(e.hand_position[t], true), v = to_world(e.hand_velocity[t], false),
                 n = to_world(e.hand_palm_normal[t], false);
      auto hand = [&](double x) { return tr ? num(x) : std::string(); };
      csv << e.name << ';' << num(1000 * e.time[t] + 5000) << ';' << hand(1000 * p[0]) << ';' << hand(1000 * p[1]) << ';'
          << hand(1000 * p[2]) << ';' << hand(1000 * v[0]) << ';' << hand(1000 * v[1]) << ';' << hand(1000 * v[2]) << ';'
          << hand(n[0]) << ';' << hand(n[1]) << ';' << hand(n[2]) << ';' << hand(e.hand_yaw[t] * 180 / M_PI) << ';'
          << hand(e.hand_grab[t]) << ';' << int(e.hand_tracked[t]) << ';' << num(1000 * e.effector_position[t][0]) << ';'
          << num(1000 * e.effector_position[t][1]) << ';' << num(1000 * e.effector_position[t][2]) << ';'
          << num(e.effector_yaw[t] * 180 / M_PI) << ';' << e.target << ';' << e.group << ';' << split(e.name) << '\n';
    }
  }
  write(dir + "/all.csv", csv.str());
  write(dir + "/scenes.yaml", testutil::scenes_yaml(ds));
  write(dir + "/spec.yaml", kSpec);
}

// A hand-written two-episode file (one per CSV) for the error cases.
struct Small {
  TempDir t;
  std::string spec = t / "spec.yaml", a = t / "trial_a.csv", b = t / "trial_b.csv", out = t / "out.h5";
  static constexpr const char* kHeader = "t,hand_x,hand_y,hand_z,grab,gripper_x,gripper_y,gripper_z\n";
  Small() {
    write(spec, R"(columns:
  time: t
  effector_position: [gripper_x, gripper_y, gripper_z]
scene:
  objects: [[0.45, -0.2, 0, 0.03, 0.12], [0.45, 0, 0, 0.03, 0.12], [0.45, 0.2, 0, 0.03, 0.12]]
  start: [0.1, 0, 0.2]
  goal: [0.2, 0.35, 0.05]
  target: 1
)");
    std::string rows = kHeader;
    for (int i = 0; i < 20; ++i)
      rows += std::to_string(i / 60.0) + "," + std::to_string(0.01 * i) + ",0.2,0.1," + (i > 12 ? "1" : "0") + "," +
              std::to_string(0.1 + 0.01 * i) + ",0,0.2\n";
    write(a, rows);
    write(b, rows);
  }
  testutil::CliResult run(const std::string& extra = "") const {
    return run_cli("import csv --spec " + spec + " " + a + " " + b + " --out " + out + extra);
  }
};

}  // namespace

TEST_CASE("a CSV export of a simulated dataset imports back to the same episodes", "[import]") {
  TempDir t;
  const std::string src = t / "sim.h5";
  REQUIRE(run_cli("simulate -q --set sim.episodes=24 --set sim.splits.test_per_group=1 --set run_folder=false --seed 3 --out " +
                  src).status == 0);
  const auto ds = data::read_dataset(src);
  export_csv(ds, t.path.string());
  const auto r = run_cli("import csv --spec " + (t / "spec.yaml") + " " + (t / "all.csv") + " --out " + (t / "back.h5"));
  INFO(r.err);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("imported        " + std::to_string(ds.episodes.size()) + " episodes"));
  const auto back = data::read_dataset(t / "back.h5");
  CHECK(back.info.generator == "csv round trip");
  REQUIRE(back.episodes.size() == ds.episodes.size());
  int64_t untracked = 0;
  for (size_t i = 0; i < ds.episodes.size(); ++i) {
    untracked += testutil::check_round_trip(ds.episodes[i], back.episodes[i], {1e-7, 1e-5, 1e-5, 1e-5, 1e-5, 1e-6});
    CHECK(std::abs(back.episodes[i].scene.line[1][1] - ds.episodes[i].scene.line[1][1]) < 1e-6);
  }
  CHECK(untracked > 0);  // the dropout rows (empty hand fields) were exercised
  CHECK(back.splits.train == ds.splits.train);
  CHECK(back.splits.val == ds.splits.val);
  CHECK(back.splits.test == ds.splits.test);
  testutil::check_target_pipeline(t / "back.h5", t / "runs");  // inspect, train, eval
}

TEST_CASE("CSV defaults: one episode per file, derived velocity, the spec's scene and target", "[import]") {
  Small s;
  const auto r = s.run();
  INFO(r.err);
  REQUIRE(r.status == 0);
  const auto ds = data::read_dataset(s.out);
  REQUIRE(ds.episodes.size() == 2);
  CHECK(ds.episodes[0].name == "trial_a");
  CHECK(ds.episodes[1].name == "trial_b");
  const auto& e = ds.episodes[0];
  CHECK(e.target == 1);
  CHECK(e.group == "recorded");
  CHECK(e.scene.objects.size() == 3);
  // the line through the objects, half a spacing (0.1 m) past the outer ones
  CHECK(e.scene.line[0][1] == Approx(-0.3f));
  CHECK(e.scene.line[1][1] == Approx(0.3f));
  // hand x moves 0.01 per 1/60 s: 0.6 m/s by central differences, also at the ends
  CHECK(e.hand_velocity[0][0] == Approx(0.6f).epsilon(1e-4));
  CHECK(e.hand_velocity[10][0] == Approx(0.6f).epsilon(1e-4));
  CHECK(e.hand_velocity[19][0] == Approx(0.6f).epsilon(1e-4));
  CHECK(e.hand_palm_normal[5][1] == -1.f);
  CHECK(e.grab_step == 13);
  CHECK(ds.splits.empty());
}

TEST_CASE("bad CSV rows and specs are refused with file, line and column, and leave no output", "[import]") {
  Small s;
  auto refuse = [&](int status, const std::string& message) {
    const auto r = s.run();
    INFO(r.err);
    CHECK(r.status == status);
    CHECK_THAT(r.err, Catch::Contains(message));
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
    CHECK(!fs::exists(s.out));
  };
  auto replace_line = [&](const std::string& file, int line, const std::string& text) {
    std::ifstream in(file);
    std::string all, l;
    for (int n = 1; std::getline(in, l); ++n) all += (n == line ? text : l) + "\n";
    write(file, all);
  };
  // one bad row (or header) each: file, line, replacement, expected message after "FILE:"
  const std::vector<std::tuple<std::string, int, std::string, std::string>> rows = {
      {s.b, 4, "0.05,abc,0.2,0.1,0,0.1,0,0.2", "4: column 'hand_x' (column 2): expected a decimal number, got 'abc'"},
      {s.b, 4, "0.05,0x10,0.2,0.1,0,0.1,0,0.2", "4: column 'hand_x' (column 2): expected a decimal number, got '0x10'"},
      {s.a, 3, "0.03,nan,0.2,0.1,0,0.1,0,0.2", "3: column 'hand_x' (column 2): expected a finite number, got 'nan'"},
      // finite, but beyond the schema's 1e6: named at its own line (1e300 was an Inf at the episode's
      // first line; 1e30 was stored)
      {s.b, 5, "0.05,1e300,0.2,0.1,0,0.1,0,0.2", "5: column 'hand_x' (column 2): value '1e300' is beyond the schema's |x| <= 1e6"},
      {s.b, 5, "0.05,0.1,0.2,0.1,0,0.1,-1e39,0.2", "5: column 'gripper_y' (column 7): value '-1e39' is beyond the schema"},
      {s.b, 5, "0.05,1e30,0.2,0.1,0,0.1,0,0.2", "5: column 'hand_x' (column 2): value '1e30' is beyond the schema's |x| <= 1e6"},
      {s.a, 5, "0.07,0.1,0.2", "5: 3 fields, the header has 8"},
      {s.a, 6, "0.01,0.05,0.2,0.1,0,0.15,0,0.2", "6: column 't' (column 1): time 0.01 is not after the previous row's"},
      {s.a, 2, "0,0,0.2,0.1,1.5,0.1,0,0.2", "2: column 'grab' (column 5): expected a grab strength in [0, 1], got '1.5'"},
      {s.a, 1, "time,hand_x,hand_y,hand_z,grab,gripper_x,gripper_y,gripper_z",
       "1: no column 't' (spec key 'columns.time'; the header has: time, hand_x"},
      {s.a, 1, "t,hand_x,hand_y,hand_z,grab,gripper_x,hand_x,gripper_z",
       "1: header column 7 'hand_x' repeats column 2 (column names must be unique)"},
  };
  for (const auto& [file, line, text, message] : rows)
    DYNAMIC_SECTION("bad line " << line << " of " << fs::path(file).filename().string()) {
      replace_line(file, line, text);
      refuse(3, file + ":" + message);
    }
  SECTION("an empty file") {
    write(s.a, "");
    refuse(3, s.a + ": empty CSV file");
  }
  SECTION("an episode's own target past the spec's scene: the spec key, exit 2") {
    write(s.spec, testutil::read_file(s.spec) + "episodes:\n  trial_a: {target: 7}\n");
    refuse(2, s.spec + ": key 'episodes.trial_a.target': expected an object index of the spec's scene in [0, 2], got 7");
  }
  SECTION("two files of one name in two folders: the episode name they would share") {
    fs::create_directories(s.t / "other");
    fs::copy_file(s.a, s.t / "other/trial_a.csv");
    const auto r = s.run(" " + (s.t / "other/trial_a.csv"));
    CHECK(r.status == 3);
    CHECK_THAT(r.err, Catch::Contains((s.t / "other/trial_a.csv") + ": a second file named 'trial_a' (it also is " + s.a +
                                      "; without an episode column, episodes are named after their files: rename one)"));
    CHECK(!fs::exists(s.out));
  }
  SECTION("a palm normal of length 0") {
    std::string spec = testutil::read_file(s.spec);
    // the grab column (0 on the first rows) read as all three components
    write(s.spec, spec.replace(spec.find("  time: t\n"), 10, "  time: t\n  hand_palm_normal: [grab, grab, grab]\n"));
    refuse(3, s.a + ":2: column 'grab' (column 5): palm normal (0, 0, 0) has no direction");
    // on dropout rows (tracked 0: the grab column again) the zeros are a recorder's filler, repeated as missing
    write(s.spec, spec.replace(spec.find("  time: t\n"), 10, "  time: t\n  hand_tracked: grab\n"));
    const auto r = s.run();
    INFO(r.err);
    REQUIRE(r.status == 0);
    const auto e = data::read_dataset(s.out).episodes[0];
    CHECK(e.hand_tracked[0] == 0);
    CHECK(e.hand_palm_normal[0] == data::Vec3{0, -1, 0});  // the default, nothing to repeat yet
    CHECK(e.hand_palm_normal[19] == data::Vec3{1, 1, 1});  // a tracked row: as given
  }
  SECTION("two objects at the same place") {
    std::string spec = testutil::read_file(s.spec);
    write(s.spec, spec.replace(spec.find("[0.45, 0, 0, 0.03, 0.12]"), 24, "[0.45, -0.2, 0, 0.03, 0.12]"));
    refuse(2, s.spec + ": key 'scene.objects': objects 0 and 1 stand at the same place");
  }
  SECTION("a scene_file that is not there names the key") {
    write(s.spec, testutil::read_file(s.spec) + "scene_file: nosuch.yaml\n");
    refuse(2, s.spec + ": key 'scene_file': " + (s.t / "nosuch.yaml") + ": cannot open config file (no such file)");
  }
  SECTION("an episodes entry for no input episode names the spec file") {
    write(s.spec, testutil::read_file(s.spec) + "episodes:\n  nosuch: {target: 0}\n");
    refuse(2, s.spec + ": key 'episodes.nosuch': no such episode in the input files of import csv");
  }
  SECTION("an unknown spec key") {
    write(s.spec, "columns:\n  tme: t\n");
    refuse(2, s.spec + ": unknown config key 'columns.tme'");
  }
  SECTION("a missing input is a file that cannot be read (exit 4), a folder too, found before any is read") {
    fs::remove(s.b);
    refuse(4, s.b + ": cannot be read: No such file or directory");
    fs::create_directories(s.b);
    refuse(4, s.b + ": cannot be read: a folder, not a file");
  }
  SECTION("an --out under a file is refused before the inputs are read") {
    const auto r = run_cli("import csv --spec " + s.spec + " " + s.a + " --out " + s.a + "/x.h5");
    CHECK(r.status == 4);
    CHECK(r.err == "teleintent: error: " + s.a + "/x.h5: " + s.a + " is a file, not a folder\n");
  }
  SECTION("an unknown top-level spec key lists every key a spec may have, the scene blocks too") {
    write(s.spec, testutil::read_file(s.spec) + "ratehz: 5\n");
    refuse(2, s.spec + ": unknown config key 'ratehz' (expected one of: columns, delimiter, episodes, generator, hand, rate_hz, scene, "
                       "scene_file, units)");
  }
  SECTION("a bad unit") {
    write(s.spec, "units:\n  length: inch\n");
    refuse(2, s.spec + ": config key 'units.length'");
  }
  SECTION("a scene without objects") {
    write(s.spec, "columns: {effector_position: [gripper_x, gripper_y, gripper_z], time: t}\nscene: {start: [0, 0, 0], goal: [1, 1, 0]}\n");
    refuse(2, s.spec + ": key 'scene.objects': missing");
  }
  SECTION("a target outside the scene") {
    std::ifstream in(s.spec);
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    write(s.spec, text.replace(text.find("target: 1"), 9, "target: 7"));
    refuse(2, s.spec + ": key 'scene.target': expected an object index in [0, 2], got '7'");
  }
  SECTION("a target column and the spec's entry for the episode must agree") {
    std::string spec = testutil::read_file(s.spec);
    spec.replace(spec.find("  time: t\n"), 10, "  time: t\n  target: tgt\n");
    write(s.spec, spec + "episodes:\n  trial_a: {target: 2}\n");
    for (const auto& f : {s.a, s.b}) {
      std::istringstream in(testutil::read_file(f));
      std::string all;
      for (std::string l; std::getline(in, l);) all += l + (all.empty() ? ",tgt\n" : ",1\n");
      write(f, all);
    }
    refuse(3, "episode 'trial_a': column 'tgt' gives 1, spec key 'episodes.trial_a.target' gives 2 (give it in one place)");
    write(s.spec, spec + "episodes:\n  trial_a: {target: 1}\n");  // the same object in both places is fine
    const auto r = s.run();
    INFO(r.err);
    REQUIRE(r.status == 0);
    CHECK(data::read_dataset(s.out).episodes[0].target == 1);
  }
  SECTION("an existing output survives a failed import") {
    write(s.out, "precious");
    replace_line(s.b, 4, "0.05,abc,0.2,0.1,0,0.1,0,0.2");
    const auto r = s.run();
    CHECK(r.status == 3);
    CHECK(testutil::read_file(s.out) == "precious");
  }
}

TEST_CASE("import refuses --out naming one of its inputs, which stays as it was", "[import]") {
  Small s;
  const std::string before = testutil::read_file(s.b);
  const auto r = run_cli("import csv --spec " + s.spec + " " + s.a + " " + s.b + " --out " + s.b);
  CHECK(r.status == 2);
  CHECK_THAT(r.err, Catch::Contains("--out " + s.b + " is the input"));
  CHECK(testutil::read_file(s.b) == before);
  const auto spec_before = testutil::read_file(s.spec);
  CHECK(run_cli("import csv --spec " + s.spec + " " + s.a + " --out " + s.spec).status == 2);
  CHECK(testutil::read_file(s.spec) == spec_before);
}

TEST_CASE("the shipped CSV spec example loads", "[import]") {
  const auto spec = data::load_csv_spec(std::string(TELEINTENT_SOURCE_DIR) + "/configs/import/csv_pick_place.yaml");
  CHECK(spec.units.length == "mm");
  CHECK(spec.scenes.scene.objects.size() == 3);
  CHECK(spec.columns.hand_velocity.empty());
}
