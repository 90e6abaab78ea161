#include <catch2/catch.hpp>

#include <cstdio>
#include <fstream>

#include "teleintent/core/config.h"
#include "teleintent/sim/pick_place_config.h"
#include "test_util.h"

using namespace teleintent;

namespace {
struct Inner {
  double gain = 2.0;
  std::array<double, 2> span{0.1, 0.2};
  template <class V>
  void visit(V& v) {
    v("gain", gain, 0.1, 10.0, "gain");
    v.range("span", span, 0.0, 1.0, "a range");
  }
};
struct Outer {
  int64_t episodes = 467;
  int threads = 1;
  bool flag = false;
  std::string mode = "fast";
  std::string name = "run";
  Inner inner;
  template <class V>
  void visit(V& v) {
    v("episodes", episodes, 1, 1000, "episodes");
    v("threads", threads, 1, 8, "threads");
    v("flag", flag, "a flag");
    v.choice("mode", mode, {"fast", "slow"}, "mode");
    v("name", name, "name");
    v.section("inner", inner);
  }
};

std::string error_of(const YAML::Node& n) {
  try {
    config::resolve<Outer>(n);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}
YAML::Node yaml(const char* s) { return YAML::Load(s); }
}  // namespace

TEST_CASE("a folder or device given as a config file is one error naming it", "[config]") {
  CHECK_THROWS_WITH(config::load_file("configs"), "configs: expected a config file, got a folder or special file");
  CHECK_THROWS_WITH(config::load_file("/dev/null"), "/dev/null: expected a config file, got a folder or special file");
}

TEST_CASE("an empty config resolves to every default", "[config]") {
  const auto c = config::resolve<Outer>(YAML::Node(YAML::NodeType::Map));
  CHECK(c.episodes == 467);
  CHECK(c.inner.gain == 2.0);
  CHECK(c.mode == "fast");
}

TEST_CASE("dotted overrides create and replace nested keys with typed values", "[config]") {
  YAML::Node n = yaml("episodes: 10\ninner: {gain: 3}");
  config::apply_override(n, "inner.gain=4.5");
  config::apply_override(n, "episodes=50");
  config::apply_override(n, "inner.span=[0.3, 0.4]");
  config::apply_override(n, "flag=true");
  const auto c = config::resolve<Outer>(n);
  CHECK(c.episodes == 50);
  CHECK(c.inner.gain == 4.5);
  CHECK(c.inner.span[0] == 0.3);
  CHECK(c.inner.span[1] == 0.4);
  CHECK(c.flag);
}

TEST_CASE("malformed overrides are errors naming the assignment", "[config]") {
  YAML::Node n = yaml("{}");
  CHECK_THROWS_WITH(config::apply_override(n, "episodes"), Catch::Contains("expected KEY=VALUE"));
  CHECK_THROWS_WITH(config::apply_override(n, "a..b=1"), Catch::Contains("empty component"));
  // no escapes (the old --help example `set.train\.epochs` made a key 'train\')
  CHECK_THROWS_WITH(config::apply_override(n, "set.train\\.epochs=5"),
                    "override 'set.train\\.epochs=5': a '\\' in the key (write nested keys as a.b.c)");
  YAML::Node m = yaml("episodes: 3");
  CHECK_THROWS_WITH(config::apply_override(m, "episodes.x=1"), Catch::Contains("'episodes' is not a section"));
}

TEST_CASE("unknown keys, wrong types and out-of-range values name key, value and expectation", "[config]") {
  CHECK_THAT(error_of(yaml("episdes: 5")), Catch::Contains("unknown config key 'episdes'") && Catch::Contains("episodes"));
  CHECK_THAT(error_of(yaml("inner: {gian: 1}")), Catch::Contains("unknown config key 'inner.gian'"));
  CHECK(error_of(yaml("episodes: abc")) == "config key 'episodes': expected an integer in [1, 1000], got 'abc'");
  CHECK(error_of(yaml("episodes: 2.5")) == "config key 'episodes': expected an integer in [1, 1000], got '2.5'");
  CHECK(error_of(yaml("episodes: 0")) == "config key 'episodes': expected an integer in [1, 1000], got '0'");
  CHECK(error_of(yaml("inner: {gain: 20}")) == "config key 'inner.gain': expected a number in [0.1, 10], got '20'");
  CHECK(error_of(yaml("inner: {gain: .nan}")) == "config key 'inner.gain': expected a number in [0.1, 10], got '.nan'");
  CHECK(error_of(yaml("inner: {gain: 0x4}")) == "config key 'inner.gain': expected a number in [0.1, 10], got '0x4'");
  CHECK(error_of(yaml("flag: maybe")) == "config key 'flag': expected true or false, got 'maybe'");
  CHECK(error_of(yaml("mode: medium")) == "config key 'mode': expected one of fast|slow, got 'medium'");
  CHECK_THAT(error_of(yaml("inner: {span: [0.5, 0.2]}")), Catch::Contains("config key 'inner.span'") &&
                                                              Catch::Contains("min <= max") && Catch::Contains("[0.5, 0.2]"));
  CHECK_THAT(error_of(yaml("inner: {span: 3}")), Catch::Contains("config key 'inner.span'") && Catch::Contains("got '3'"));
  CHECK_THAT(error_of(yaml("inner: 5")), Catch::Contains("config key 'inner': expected a mapping"));
  CHECK_THAT(error_of(yaml("episodes: [1, 2]")), Catch::Contains("got 'a list'"));
  CHECK_THAT(error_of(yaml("episodes:")), Catch::Contains("got 'null'"));
  // a huge value or key is quoted back cut, with its length
  const std::string huge(100000, '9');
  CHECK(error_of(yaml(("episodes: " + huge).c_str())) ==
        "config key 'episodes': expected an integer in [1, 1000], got '" + huge.substr(0, 80) + "... (100000 bytes)'");
  CHECK(error_of(yaml((std::string(1000, 'k') + ": 1").c_str())).size() < 400);
}

TEST_CASE("the printed resolved config parses back to the same config", "[config]") {
  YAML::Node n = yaml("episodes: 12\ninner: {gain: 0.3, span: [0.125, 0.7]}\nname: 'a b: c'");
  const auto c = config::resolve<Outer>(n);
  const std::string text = config::to_yaml(c);
  const auto back = config::resolve<Outer>(YAML::Load(text));
  CHECK(config::to_yaml(back) == text);
  CHECK(back.inner.gain == 0.3);
  CHECK(back.name == "a b: c");
  CHECK_THAT(text, Catch::Contains("# gain"));
}

TEST_CASE("format_number prints the shortest text that reads back exactly", "[config]") {
  CHECK(config::format_number(0.1) == "0.1");
  CHECK(config::format_number(467) == "467");
  CHECK(std::stod(config::format_number(1.0 / 3.0)) == 1.0 / 3.0);
}

TEST_CASE("the pick-and-place config validates cross-field constraints", "[config]") {
  YAML::Node n = yaml("scene: {obstacles_min: 3, obstacles_max: 1}");
  CHECK_THROWS_WITH(config::resolve<sim::PickPlaceConfig>(n),
                    "config key 'scene.obstacles_max': expected >= obstacles_min");
  CHECK(config::resolve<sim::PickPlaceConfig>(yaml("{}")).episodes == 467);
}

TEST_CASE("a bad value from the config file names the file; one from an override does not need to", "[config]") {
  const std::string f = "/tmp/teleintent-test-attribution.yaml";
  {
    std::ofstream out(f);
    out << "episodes: 5000\ninner: {gain: 20}\nmisspelt: 1\n";
  }
  const auto error = [&](const std::vector<std::string>& sets) {
    try {
      config::load<Outer>(f, sets);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  CHECK(error({}) == f + ": config key 'episodes': expected an integer in [1, 1000], got '5000'");
  // the override replaces the file's value: its own error is as typed
  CHECK(error({"episodes=abc"}) == "config key 'episodes': expected an integer in [1, 1000], got 'abc'");
  CHECK(error({"episodes=5"}) == f + ": config key 'inner.gain': expected a number in [0.1, 10], got '20'");
  CHECK(error({"episodes=5", "inner={gain: 30}"}) == "config key 'inner.gain': expected a number in [0.1, 10], got '30'");
  CHECK_THAT(error({"episodes=5", "inner.gain=2"}), Catch::StartsWith(f + ": unknown config key 'misspelt'"));
  std::remove(f.c_str());
}

TEST_CASE("a missing or malformed config file is an error naming it", "[config]") {
  CHECK_THROWS_WITH(config::load_file("/nonexistent/x.yaml"), Catch::Contains("/nonexistent/x.yaml: cannot open"));
  testutil::TempDir t;
  const std::string f = t / "two.yaml";
  // a second document is refused, not dropped with the unknown key it holds
  testutil::write_file(f, "sim: {episodes: 3}\nrun_folder: false\n---\nsim: {episodes: 4}\nnot_a_key: 1\n");
  CHECK_THROWS_WITH(config::load_file(f),
                    f + ": holds 2 YAML documents (the second from line 4, after a '---'); expected one");
  testutil::write_file(f, "---\nsim: {episodes: 3}\n");  // a document marker alone is one document
  CHECK(config::load_file(f)["sim"]["episodes"].as<int>() == 3);
  testutil::write_file(f, "");
  CHECK(config::load_file(f).IsMap());
}

TEST_CASE("a YAML complex key (not a name) is refused in files and overrides, naming the line", "[config]") {
  const std::string f = "/tmp/teleintent-test-complex-key.yaml";
  {
    std::ofstream out(f);
    out << "seed: 1\nsim:\n  episodes: 5\n  ? [a, b]\n  : 3\n";
  }
  CHECK_THROWS_WITH(config::load_file(f), Catch::Contains(f + ": line 4: a key under 'sim.' that is not a name"));
  std::remove(f.c_str());
  YAML::Node root(YAML::NodeType::Map);
  CHECK_THROWS_WITH(config::apply_override(root, "sim={? {x: 1}: 2}"),
                    Catch::Contains("override 'sim={? {x: 1}: 2}'") && Catch::Contains("that is not a name"));
  CHECK_NOTHROW(config::apply_override(root, "sim={episodes: 2}"));
}

TEST_CASE("an error is attributed to the file or to --set by the keys it names", "[config]") {
  using teleintent::config::attribute_error;
  const std::string f = "configs/sim/pick_place.yaml";
  const std::string cross = "config key 'sim.scene.obstacles_max': expected >= obstacles_min";
  // from the file alone: the file is named
  CHECK(attribute_error(cross, f, {}) == f + ": " + cross);
  CHECK(attribute_error(cross, f, {"sim.episodes=5"}) == f + ": " + cross);
  // the key itself, or its section, came from --set: named as typed
  CHECK(attribute_error(cross, f, {"sim.scene.obstacles_max=0"}) == cross);
  CHECK(attribute_error(cross, f, {"sim.scene={obstacles_max: 0}"}) == cross);
  // the other key of the constraint came from --set: not blamed on the file (which may not set the first)
  CHECK(attribute_error(cross, f, {"sim.scene.obstacles_min=3"}) == cross);
  const std::string nested = "config key 'sim.episodes_per_scene': expected at most 2 x scene.num_objects (each object once)";
  CHECK(attribute_error(nested, f, {"sim.scene.num_objects=2"}) == nested);
  const std::string lr = "config key 'train.min_lr': expected at most train.lr (0.000001)";
  CHECK(attribute_error(lr, f, {"train.lr=1e-6"}) == lr);
  // a key of that section whose name is only part of a word in the message is not the other key
  CHECK(attribute_error(cross, f, {"sim.scene.obstacles=3"}) == f + ": " + cross);
  CHECK(attribute_error(cross, f, {"sim.scene.min=3"}) == f + ": " + cross);
  // a value error quotes the value: a word in it is no other key
  const std::string value = "config key 'train.schedule': expected one of constant|cosine, got 'lr'";
  CHECK(attribute_error(value, f, {"train.lr=0.01"}) == f + ": " + value);
  // a list item of a key that --set gave
  const std::string item = "sweep key 'axes[0]': expected a map with key and values";
  CHECK(attribute_error(item, f, {"axes=[{key: a}]"}) == item);
}
