#include "teleintent/sweep/sweep.h"

#include <fcntl.h>
#include <spawn.h>
#include <spdlog/spdlog.h>
#include <sys/wait.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>

#include "teleintent/sweep/override_errors.h"
#include "teleintent/core/config.h"
#include "teleintent/core/error.h"
#include "teleintent/core/hash.h"
#include "teleintent/core/json.h"
#include "teleintent/core/signals.h"
#include "teleintent/core/run_config.h"
#include "teleintent/core/run_dir.h"
#include "teleintent/core/table.h"
#include "teleintent/core/text.h"

extern char** environ;
namespace fs = std::filesystem;

namespace teleintent::sweep {

namespace {

std::string flow(const YAML::Node& n) {
  YAML::Emitter e;
  e << YAML::Flow << n;
  return e.c_str();
}

std::string sanitize(const std::string& s) {
  std::string o;
  for (char c : s) o += std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-' ? c : '_';
  return o.substr(0, 60);
}

[[noreturn]] void bad(const std::string& file, const std::string& key, const std::string& what) {
  throw ConfigError(file + ": sweep key '" + key + "': " + what);
}

std::string read_text(const std::string& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

std::string Point::dir() const {
  char b[16];
  std::snprintf(b, sizeof b, "p%03d-", index);
  return std::string("points/") + b + sanitize(label);
}

Shard parse_shard(const std::string& s) {
  Shard sh;
  char slash = 0;
  std::istringstream in(s);
  if (!(in >> sh.index >> slash >> sh.count) || slash != '/' || sh.count < 1 || sh.index < 0 || sh.index >= sh.count ||
      !in.eof())
    throw ConfigError("--shard: expected i/N with 0 <= i < N, e.g. 0/4, got '" + s + "'");
  return sh;
}

std::vector<std::string> flatten_overrides(const YAML::Node& n, const std::string& prefix) {
  std::vector<std::string> v;
  if (!n || !n.IsMap()) return v;
  for (const auto& e : n) {
    const std::string k = prefix + e.first.as<std::string>();
    if (e.second.IsMap()) {
      auto sub = flatten_overrides(e.second, k + ".");
      v.insert(v.end(), sub.begin(), sub.end());
    } else {
      v.push_back(k + "=" + (e.second.IsScalar() ? e.second.Scalar() : flow(e.second)));
    }
  }
  return v;
}

namespace {
// A mapping's keys outside `known` are refused: a misspelt `sett:` would run the point without its settings.
void only_keys(const std::string& path, const YAML::Node& n, const std::string& where,
               std::initializer_list<const char*> known) {
  std::string list;
  for (const char* k : known) list += (list.empty() ? "" : ", ") + std::string(k);
  for (const auto& kv : n) {
    const std::string k = kv.first.as<std::string>();
    if (std::none_of(known.begin(), known.end(), [&](const char* x) { return k == x; }))
      bad(path, where + "." + clip_value(k), "unknown key (expected " + list + ")");
  }
}

std::string scalar_at(const std::string& path, const YAML::Node& n, const std::string& where, const char* what) {
  if (!n.IsScalar() || n.Scalar().empty()) bad(path, where, std::string("expected ") + what);
  return n.Scalar();
}

// One grid axis: (label, KEY=VALUE) per value.
std::vector<std::pair<std::string, std::string>> parse_axis(const std::string& path, const YAML::Node& a,
                                                            const std::string& where) {
  if (!a.IsMap() || !a["key"] || !a["values"] || !a["values"].IsSequence() || a["values"].size() == 0)
    bad(path, where, "expected {key: dotted.key, values: [v1, v2, ...]}");
  only_keys(path, a, where, {"key", "values", "labels"});
  const std::string key = scalar_at(path, a["key"], where + ".key", "a dotted config key");
  if (a["labels"] && (!a["labels"].IsSequence() || a["labels"].size() != a["values"].size()))
    bad(path, where + ".labels", "expected one label per value (" + std::to_string(a["values"].size()) + ")");
  std::vector<std::pair<std::string, std::string>> vals;
  for (size_t j = 0; j < a["values"].size(); ++j) {
    const YAML::Node& v = a["values"][j];
    const std::string text = v.IsScalar() ? v.Scalar() : flow(v);
    std::string label = key.substr(key.rfind('.') + 1) + "=" + text;
    if (a["labels"]) label = scalar_at(path, a["labels"][j], where + ".labels[" + std::to_string(j) + "]", "a label");
    vals.emplace_back(label, key + "=" + text);
  }
  return vals;
}

// A key that a point's own settings and its axes (or two axes) both set: the last would win unseen.
void refuse_repeated_keys(const std::string& path, const Point& p, size_t from) {
  std::vector<std::string> keys;
  for (size_t i = from; i < p.overrides.size(); ++i) {
    const std::string k = p.overrides[i].substr(0, p.overrides[i].find('='));
    if (std::find(keys.begin(), keys.end(), k) != keys.end())
      bad(path, "points", "point '" + p.label + "' sets '" + k + "' twice (by the point and an axis, or by two axes)");
    keys.push_back(k);
  }
}

// reference: {point label: number}, each label a point's.
std::vector<std::pair<std::string, std::string>> parse_reference(const std::string& path, const YAML::Node& n,
                                                                 const std::vector<Point>& points) {
  if (!n.IsMap()) bad(path, "reference", "expected {point label: value}");
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& e : n) {
    const std::string label = e.first.as<std::string>();
    if (std::none_of(points.begin(), points.end(), [&](const Point& p) { return p.label == label; }))
      bad(path, "reference." + clip_value(label), "no point has this label");
    char* end = nullptr;
    const std::string v = e.second.IsScalar() ? e.second.Scalar() : "";
    const double x = std::strtod(v.c_str(), &end);
    if (v.empty() || *end != '\0' || !std::isfinite(x))
      bad(path, "reference." + clip_value(label), "expected a number (the published value), got '" + clip_value(v) + "'");
    out.emplace_back(label, v);
  }
  return out;
}
}  // namespace

bool usable_out_folder(const std::string& out) {
  const fs::path n = fs::path(out).lexically_normal();
  return !out.empty() && n != "." && n != "./" && n != n.root_path();
}

namespace {
Spec load_spec(const std::string& path, const std::vector<std::string>& overrides) {
  YAML::Node root = config::load_file(path);
  for (const auto& o : overrides) config::apply_override(root, o);
  const YAML::Node& r = root;
  Spec s;
  s.file = path;
  static const std::vector<std::string> known{"name", "command", "base", "out", "set", "axes", "points", "metrics",
                                              "reference", "reference_title"};
  for (const auto& kv : r) {
    const auto k = kv.first.as<std::string>();
    if (std::find(known.begin(), known.end(), k) == known.end())
      bad(path, k, "unknown key (expected one of: name, command, base, out, set, axes, points, metrics, reference, reference_title)");
  }
  auto str = [&](const char* k, const std::string& def) {
    if (!r[k]) return def;
    if (!r[k].IsScalar()) bad(path, k, "expected a string");
    return r[k].Scalar();
  };
  s.name = str("name", fs::path(path).stem().string());
  if (!valid_run_name(s.name))
    bad(path, "name", std::string("expected a name of ") + kRunNameRule + ", got '" +
                          clip_value(s.name) + "'");
  s.command = str("command", "train");
  if (s.command != "train") bad(path, "command", "expected train, got '" + s.command + "'");
  s.base = str("base", "");
  if (s.base.empty()) bad(path, "base", "missing: the config every point starts from");
  if (!fs::exists(s.base)) bad(path, "base", "no such config file '" + s.base + "'");
  s.out = str("out", "experiments/sweeps/" + s.name);
  if (!usable_out_folder(s.out))
    bad(path, "out", "expected a folder for the sweep (not empty, '.' or '/'), got '" + clip_value(s.out) + "'");
  s.reference_title = str("reference_title", "Thesis");
  auto kv_list = [&](const YAML::Node& n, const std::string& where) {
    if (n && !n.IsMap()) bad(path, where, "expected a mapping of dotted keys to values");
    return flatten_overrides(n);
  };
  s.set = kv_list(r["set"], "set");
  // grid axes
  std::vector<std::vector<std::pair<std::string, std::string>>> axes;  // per axis: (label, override)
  if (r["axes"]) {
    if (!r["axes"].IsSequence()) bad(path, "axes", "expected a list of {key, values}");
    for (size_t i = 0; i < r["axes"].size(); ++i)
      axes.push_back(parse_axis(path, r["axes"][i], "axes[" + std::to_string(i) + "]"));
  }
  // explicit points
  std::vector<std::pair<std::string, std::vector<std::string>>> explicit_points;
  if (r["points"]) {
    if (!r["points"].IsSequence()) bad(path, "points", "expected a list of {label, set}");
    for (size_t i = 0; i < r["points"].size(); ++i) {
      const YAML::Node& p = r["points"][i];
      const std::string where = "points[" + std::to_string(i) + "]";
      if (!p.IsMap() || !p["label"]) bad(path, where, "expected {label: ..., set: {dotted.key: value}}");
      only_keys(path, p, where, {"label", "set"});
      explicit_points.emplace_back(scalar_at(path, p["label"], where + ".label", "a label"), kv_list(p["set"], where + ".set"));
    }
  }
  if (axes.empty() && explicit_points.empty()) bad(path, "axes", "a sweep needs axes or points");
  if (explicit_points.empty()) explicit_points.push_back({"", {}});
  std::vector<std::pair<std::string, std::vector<std::string>>> grid{{"", {}}};
  for (const auto& axis : axes) {
    std::vector<std::pair<std::string, std::vector<std::string>>> next;
    for (const auto& g : grid)
      for (const auto& v : axis) {
        auto o = g.second;
        o.push_back(v.second);
        next.push_back({g.first.empty() ? v.first : g.first + ", " + v.first, o});
      }
    grid = next;
  }
  for (const auto& e : explicit_points)
    for (const auto& g : grid) {
      Point p;
      p.index = static_cast<int>(s.points.size());
      p.label = e.first.empty() ? g.first : g.first.empty() ? e.first : e.first + ", " + g.first;
      p.overrides = s.set;
      p.overrides.insert(p.overrides.end(), e.second.begin(), e.second.end());
      p.overrides.insert(p.overrides.end(), g.second.begin(), g.second.end());
      refuse_repeated_keys(path, p, s.set.size());  // the common `set` is a default the point may override
      s.points.push_back(p);
    }
  for (size_t i = 0; i < s.points.size(); ++i)
    for (size_t j = 0; j < i; ++j)
      if (s.points[i].label == s.points[j].label)
        bad(path, r["points"] ? "points" : "axes", "point label '" + s.points[i].label + "' given twice (points " +
                                                       std::to_string(j) + " and " + std::to_string(i) + ")");
  if (r["metrics"]) {
    if (!r["metrics"].IsSequence()) bad(path, "metrics", "expected a list of scores.json keys");
    for (const auto& m : r["metrics"]) {
      if (m.Scalar() != "val_correct_all" && m.Scalar() != "val_correct_reach")
        bad(path, "metrics", "expected val_correct_all or val_correct_reach (scores.json rates), got '" + m.Scalar() + "'");
      s.metrics.push_back(m.Scalar());
    }
  }
  if (s.metrics.empty()) s.metrics = {"val_correct_all", "val_correct_reach"};
  if (r["reference"]) s.reference = parse_reference(path, r["reference"], s.points);
  return s;
}
}  // namespace

Spec load(const std::string& path, const std::vector<std::string>& overrides) {
  return naming_overrides(path, overrides, "sweep key '", [&] { return load_spec(path, overrides); });
}

pid_t spawn_process(const std::string& binary, const std::vector<std::string>& args, const std::string& log,
                    bool one_thread) {
  std::vector<char*> argv;
  argv.push_back(const_cast<char*>(binary.c_str()));
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  // Sweep workers are pinned to one BLAS and one intra-op thread (BRIEF §6).
  std::vector<std::string> env;
  if (one_thread) env = {"OPENBLAS_NUM_THREADS=1", "OMP_NUM_THREADS=1"};
  for (char** e = environ; *e; ++e)
    if (!one_thread || (std::strncmp(*e, "OPENBLAS_NUM_THREADS=", 21) && std::strncmp(*e, "OMP_NUM_THREADS=", 16)))
      env.emplace_back(*e);
  std::vector<char*> envp;
  for (auto& e : env) envp.push_back(e.data());
  envp.push_back(nullptr);
  // The log is opened here, not by the spawn's file actions: a log that cannot
  // be opened (a folder, no permission) is then named, not blamed on the binary.
  const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0) throw IoError(log + ": cannot open a worker's log for writing: " + std::strerror(errno));
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, fd, 1);
  posix_spawn_file_actions_adddup2(&fa, fd, 2);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, binary.c_str(), &fa, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&fa);
  close(fd);
  if (rc != 0) throw IoError(binary + ": cannot start a worker process: " + std::strerror(rc));
  register_child(pid);  // SIGINT / SIGTERM reach the workers too
  return pid;
}

namespace {
// What a point runs with: the base config's bytes and its overrides (the
// sweep's `set` included). Written beside the point's folder when it starts
// (OUT/points/p<i>-<label>.settings); a folder whose record differs or is
// missing was made with other settings and is not resumed or reused.
std::string point_settings(const Spec& spec, const Point& p) {
  std::string s = "base " + spec.base + " " + hex64(file_hash(spec.base)) + "\n";
  for (const auto& o : p.overrides) s += "set " + o + "\n";
  return s;
}
fs::path settings_file(const Spec& spec, const Point& p) { return fs::path(spec.out) / (p.dir() + ".settings"); }

// The point's recorded settings ('' when there is no record).
std::string recorded_settings(const Spec& spec, const Point& p) { return read_text(settings_file(spec, p).string()); }

// Clears the folder of a point that ran with other settings; true if it did.
bool clear_stale_point(const Spec& spec, const Point& p) {
  const fs::path dir = fs::path(spec.out) / p.dir();
  if (!fs::exists(dir)) return false;
  const std::string recorded = recorded_settings(spec, p);
  if (recorded == point_settings(spec, p)) return false;
  spdlog::info("point {} [{}]: {}; running it again", p.index, p.label,
               recorded.empty() ? "no record of the settings it ran with" : "its base config or overrides changed since it ran");
  std::error_code ec;
  fs::remove_all(dir, ec);
  if (ec) throw IoError(dir.string() + ": cannot clear the stale point: " + ec.message());
  return true;
}
}  // namespace

std::vector<PointResult> run(const Spec& spec, int jobs, Shard shard, const std::string& binary) {
  std::error_code ec;
  fs::create_directories(fs::path(spec.out) / "points", ec);
  if (ec) throw IoError(spec.out + ": cannot create the sweep folder: " + ec.message());
  std::vector<PointResult> results;
  std::vector<const Point*> todo;
  // a file where a point's run folder goes would be deleted: refused before any point starts
  for (const auto& p : spec.points)
    if (const fs::path dir = fs::path(spec.out) / p.dir(); p.index % shard.count == shard.index &&
                                                            fs::exists(fs::symlink_status(dir)) && !fs::is_directory(fs::symlink_status(dir)))
      throw IoError(dir.string() + ": exists and is not a folder (point " + std::to_string(p.index) +
                    "'s run folder goes there; move it away)");
  for (const auto& p : spec.points) {
    if (p.index % shard.count != shard.index) continue;
    const fs::path dir = fs::path(spec.out) / p.dir();
    clear_stale_point(spec, p);
    if (fs::exists(dir / "scores.json")) {
      results.push_back({p, "skipped (done)", {}, 0});
      continue;
    }
    todo.push_back(&p);
  }
  spdlog::info("sweep {}: {} points in shard {}/{}, {} to run, {} already done; {} worker(s)", spec.name,
               spec.points.size(), shard.index, shard.count, todo.size(), results.size(), jobs);
  struct Running {
    const Point* p;
    std::chrono::steady_clock::time_point t0;
  };
  std::map<pid_t, Running> running;
  size_t next = 0;
  auto launch = [&](const Point& p) {
    const fs::path dir = fs::path(spec.out) / p.dir();
    std::vector<std::string> args{"train", "-q"};
    if (fs::exists(dir / "last.pt") || fs::exists(dir / "last.prev.pt")) {
      args.insert(args.end(), {"--resume", dir.string()});  // interrupted: continue
    } else {
      fs::remove_all(dir);  // started but never checkpointed: start again
      write_file_atomic(settings_file(spec, p).string(), point_settings(spec, p));
      args.insert(args.end(), {"--config", spec.base, "--run-dir", dir.string(), "--set", "compute_threads.blas=1",
                               "--set", "compute_threads.intra_op=1"});
      for (const auto& o : p.overrides) args.insert(args.end(), {"--set", o});
    }
    const std::string log = (fs::path(spec.out) / (p.dir() + ".log")).string();
    running[spawn_process(binary, args, log, true)] = {&p, std::chrono::steady_clock::now()};
    spdlog::info("point {} [{}] started", p.index, p.label);
  };
  while (next < todo.size() || !running.empty()) {
    while (next < todo.size() && static_cast<int>(running.size()) < jobs) launch(*todo[next++]);
    int status = 0;
    const pid_t pid = ::waitpid(-1, &status, 0);
    if (pid < 0) break;
    unregister_child(pid);
    auto it = running.find(pid);
    if (it == running.end()) continue;
    const Point& p = *it->second.p;
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - it->second.t0).count();
    const int rc = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    const bool ok = rc == 0 && fs::exists(fs::path(spec.out) / p.dir() / "scores.json");
    results.push_back({p, ok ? "done" : "failed (exit " + std::to_string(rc) + ", see " + p.dir() + ".log)", {}, secs});
    if (ok) spdlog::info("point {} [{}] done in {:.0f} s", p.index, p.label, secs);
    else spdlog::error("point {} [{}] failed with exit status {} (log: {}/{}.log)", p.index, p.label, rc, spec.out, p.dir());
    running.erase(it);
  }
  std::sort(results.begin(), results.end(), [](const auto& a, const auto& b) { return a.point.index < b.point.index; });
  return results;
}

namespace {
// What is wrong with the rates of a scores.json the table would show (each
// metric and its interval ends: a number in [0, 1], or null), "" when nothing.
std::string bad_rates(const std::string& text, const std::vector<std::string>& metrics) {
  const auto j = json::Json::parse(text, nullptr, false);
  for (const auto& m : metrics)
    for (const std::string& k : {m, m + "_lo", m + "_hi"}) {
      if (!j.is_object() || !j.contains(k) || j[k].is_null()) continue;
      if (!j[k].is_number() || !(j[k].get<double>() >= 0 && j[k].get<double>() <= 1))
        return k + ": expected a rate in [0, 1] or null, got " + clip_value(j[k].dump(), 40);
    }
  return "";
}

// A collection in which no point is done, and some ran with other settings
// or none has a folder (the sweep ran other points: other axes or labels),
// is one with the wrong settings: its table would replace the results of
// the settings the sweep ran with by rows of nan.
void refuse_wrong_settings(const Spec& spec, const std::vector<PointResult>& res) {
  size_t done = 0, stale = 0, missing = 0;
  for (const auto& r : res)
    done += r.status == "done", stale += r.status.rfind("stale", 0) == 0, missing += r.status == "missing";
  if (done > 0 || (stale == 0 && missing < res.size())) return;
  const std::string why = stale > 0 ? std::to_string(stale) + " ran with other settings, recorded in points/*.settings"
                                    : "none has a folder in points/: the sweep ran other points (other axes or labels?)";
  throw ConfigError(spec.out + ": no point of these settings is done (" + std::to_string(res.size()) + " points; " + why +
                    "); results.* left as they were: collect with the settings the sweep ran with, or run it without "
                    "--collect to train these points");
}
}  // namespace

std::vector<PointResult> collect(const Spec& spec, bool only_merge) {
  std::vector<PointResult> res;
  for (const auto& p : spec.points) {
    PointResult r{p, "missing", {}, 0};
    const fs::path scores = fs::path(spec.out) / p.dir() / "scores.json";
    if (fs::exists(scores) && recorded_settings(spec, p) != point_settings(spec, p)) {
      r.status = "stale (run with other settings)";  // `sweep` without --collect runs it again
    } else if (fs::exists(scores)) {
      const std::string text = read_text(scores.string());
      r.status = "done";
      std::string why;
      try {
        r.values = json::top_level_numbers(text, scores.string());
      } catch (const DataError&) {
        why = "not a JSON object";  // listed like the other damage, not the end of the collection
      }
      for (const auto& [k, v] : r.values)
        if (k == "train_seconds") r.seconds = v;
      if (why.empty()) why = bad_rates(text, spec.metrics);
      if (!why.empty()) {
        r.status = "damaged scores.json (" + why + ")";  // shown as such, its numbers left out
        r.values.clear();
      }
    } else if (fs::exists(fs::path(spec.out) / p.dir())) {
      r.status = "incomplete";
    }
    res.push_back(r);
  }
  if (only_merge) refuse_wrong_settings(spec, res);
  auto value = [](const PointResult& r, const std::string& k) {
    for (const auto& [kk, v] : r.values)
      if (kk == k) return v;
    return static_cast<double>(NAN);
  };
  const std::string key = spec.metrics[0];
  std::stable_sort(res.begin(), res.end(), [&](const PointResult& a, const PointResult& b) {
    const double x = value(a, key), y = value(b, key);
    if (std::isnan(x) != std::isnan(y)) return !std::isnan(x);
    return x > y;
  });
  tables::Table t;
  t.title = "Sweep " + spec.name + " (sorted by " + key + ")";
  t.header = {"Point", "Label"};
  for (const auto& m : spec.metrics) t.header.insert(t.header.end(), {m + " (%)", "95% CI"});
  if (!spec.reference.empty()) t.header.push_back(spec.reference_title);
  t.header.insert(t.header.end(), {"Train s", "Status", "Overrides"});
  for (const auto& r : res) {
    std::vector<std::string> row{std::to_string(r.point.index), r.point.label};
    for (const auto& m : spec.metrics) {
      row.push_back(tables::pct(value(r, m)));
      const double lo = value(r, m + "_lo"), hi = value(r, m + "_hi");
      row.push_back(std::isnan(lo) ? "" : "[" + tables::pct(lo) + ", " + tables::pct(hi) + "]");
    }
    if (!spec.reference.empty()) {
      std::string ref;
      for (const auto& [l, v] : spec.reference)
        if (l == r.point.label) ref = v;
      row.push_back(ref);
    }
    std::string ov;
    for (const auto& o : r.point.overrides) ov += (ov.empty() ? "" : " ") + o;
    row.insert(row.end(), {tables::fmt(r.seconds, 0), r.status, ov});
    t.rows.push_back(row);
  }
  t.note = "Each point: `teleintent train --config " + spec.base + "` plus its overrides, in " + spec.out +
           "/points/; metrics from each run's scores.json (validation split; 95 % bootstrap over episodes). "
           "Sweep file " + spec.file + "; collected at commit " + git_commit() + ".";
  t.write(spec.out, "results");
  return res;
}

}  // namespace teleintent::sweep
