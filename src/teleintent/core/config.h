// Configuration: YAML as written -> validated, resolved structs.
//
// Every config struct declares its fields once, in a `visit` member template:
//
//   struct ReachConfig {
//     double gain = 2.0;
//     template <class V> void visit(V& v) {
//       v("gain", gain, 0.1, 20.0, "gripper velocity per hand velocity");
//     }
//   };
//
// The same declaration drives parsing and validation (config::Reader: unknown
// keys, wrong types and out-of-range values are errors naming the key, the
// value and what was expected) and printing (config::Writer: the resolved
// config with every default filled in, each key commented). Only resolved
// structs reach components; the YAML is saved in every run folder.
#pragma once

#include <yaml-cpp/yaml.h>

#include <array>
#include <cstdint>
#include <initializer_list>
#include <set>
#include <string>
#include <vector>

#include "teleintent/core/error.h"

namespace teleintent::config {

// Loads a YAML file; a missing file or a YAML syntax error is a ConfigError naming it.
YAML::Node load_file(const std::string& path);

// Applies one dotted override "sim.episodes=50" (value parsed as YAML) to `root`,
// creating intermediate maps. A malformed assignment is a ConfigError.
void apply_override(YAML::Node& root, const std::string& assignment);

std::string format_number(double v);

class Reader {
 public:
  Reader(YAML::Node node, std::string prefix);

  void operator()(const char* key, double& v, double lo, double hi, const char* doc);
  void operator()(const char* key, int64_t& v, int64_t lo, int64_t hi, const char* doc);
  void operator()(const char* key, int& v, int lo, int hi, const char* doc);
  void operator()(const char* key, bool& v, const char* doc);
  void operator()(const char* key, std::string& v, const char* doc);
  void choice(const char* key, std::string& v, std::initializer_list<const char*> choices,
              const char* doc);
  // The same with choices known only at run time (e.g. a registry's names).
  void choice(const char* key, std::string& v, const std::vector<std::string>& choices, const char* doc);
  // A closed interval [a, b] written as a two-element list, lo <= a <= b <= hi.
  void range(const char* key, std::array<double, 2>& v, double lo, double hi, const char* doc);
  // A list of names, each one of `choices` (empty choices: any non-empty string).
  void list(const char* key, std::vector<std::string>& v, std::initializer_list<const char*> choices, const char* doc);
  // A list of integers in [lo, hi].
  void ints(const char* key, std::vector<int64_t>& v, int64_t lo, int64_t hi, const char* doc);
  // A 3-vector [x, y, z], each in [lo, hi].
  void vec3(const char* key, std::array<double, 3>& v, double lo, double hi, const char* doc);

  template <class S>
  void section(const char* key, S& s) {
    visited_.insert(key);
    Reader sub(child(key), prefix_ + key + ".");
    s.visit(sub);
    sub.finish();
  }
  // A key that the struct's owner reads by hand (e.g. matrices): not an
  // unknown key, and listed among the expected ones.
  void read_elsewhere(const char* key) { visited_.insert(key); }
  // A key that an older version read: an error that says what replaced it
  // (`instead`), rather than the generic unknown-key one.
  void retired(const char* key, const char* instead);
  // Cross-field constraint, checked after the fields it names were read.
  void require(bool ok, const char* key, const std::string& expected);
  // Errors on keys that no field consumed.
  void finish();

 private:
  YAML::Node child(const char* key);
  std::string scalar(const char* key, const YAML::Node& n, const std::string& expected);
  [[noreturn]] void fail(const char* key, const std::string& expected, const std::string& got);
  YAML::Node node_;
  std::string prefix_;
  std::set<std::string> visited_;
};

class Writer {
 public:
  Writer();
  void operator()(const char* key, double& v, double, double, const char* doc);
  void operator()(const char* key, int64_t& v, int64_t, int64_t, const char* doc);
  void operator()(const char* key, int& v, int, int, const char* doc);
  void operator()(const char* key, bool& v, const char* doc);
  void operator()(const char* key, std::string& v, const char* doc);
  void choice(const char* key, std::string& v, std::initializer_list<const char*>, const char* doc);
  void choice(const char* key, std::string& v, const std::vector<std::string>&, const char* doc);
  void range(const char* key, std::array<double, 2>& v, double, double, const char* doc);
  void list(const char* key, std::vector<std::string>& v, std::initializer_list<const char*>, const char* doc);
  void ints(const char* key, std::vector<int64_t>& v, int64_t, int64_t, const char* doc);
  void vec3(const char* key, std::array<double, 3>& v, double, double, const char* doc);
  template <class S>
  void section(const char* key, S& s) {
    out_ << YAML::Key << key << YAML::Value << YAML::BeginMap;
    s.visit(*this);
    out_ << YAML::EndMap;
  }
  void read_elsewhere(const char*) {}
  void retired(const char*, const char*) {}
  void require(bool, const char*, const std::string&) {}
  std::string str();

 private:
  void emit(const char* key, const std::string& plain, const char* doc);
  YAML::Emitter out_;
};

template <class C>
C resolve(const YAML::Node& root) {
  C c;
  Reader r(root, "");
  c.visit(r);
  r.finish();
  return c;
}

template <class C>
std::string to_yaml(const C& c) {
  C copy = c;
  Writer w;
  copy.visit(w);
  return w.str();
}

// A resolve error of load's: "PATH: " + what when the key it names came from
// the file `path`, not from one of the overrides (which the user just typed).
std::string attribute_error(const std::string& what, const std::string& path, const std::vector<std::string>& overrides);

// Loads `path` (may be empty: all defaults), applies the overrides in order and resolves.
template <class C>
C load(const std::string& path, const std::vector<std::string>& overrides) {
  YAML::Node root = path.empty() ? YAML::Node(YAML::NodeType::Map) : load_file(path);
  for (const auto& o : overrides) apply_override(root, o);
  try {
    return resolve<C>(root);
  } catch (const ConfigError& e) {
    throw ConfigError(attribute_error(e.what(), path, overrides));
  }
}

}  // namespace teleintent::config
