#include "teleintent/data/import_spec.h"

#include <cmath>
#include <filesystem>
#include <algorithm>
#include <set>

#include "teleintent/core/config.h"
#include "teleintent/core/error.h"
#include "teleintent/core/text.h"

namespace fs = std::filesystem;

namespace teleintent::data {

namespace {

// ---- spec: the scene blocks (matrices the config Reader has no type for) ----

std::string describe(const YAML::Node& n) {
  if (!n.IsDefined() || n.IsNull()) return "nothing";
  if (n.IsScalar()) return "'" + clip_value(n.Scalar()) + "'";
  return n.IsSequence() ? "a list of " + std::to_string(n.size()) : "a mapping";
}

std::vector<double> numbers(const YAML::Node& n, size_t count, const std::string& where, const std::string& key,
                            const std::string& what) {
  const std::string expected = std::to_string(count) + " numbers (" + what + ")";
  if (!n.IsSequence() || n.size() != count)
    throw ConfigError(where + ": key '" + key + "': expected " + expected + ", got " + describe(n));
  std::vector<double> v;
  for (size_t i = 0; i < count; ++i) {
    double x = 0;
    // |x| <= 1e6 m, the bound an episode file's coordinates have (data/episode.cpp)
    if (!n[i].IsScalar() || !YAML::convert<double>::decode(n[i], x) || !std::isfinite(x) || std::abs(x) > 1e6)
      throw ConfigError(where + ": key '" + key + "[" + std::to_string(i) + "]': expected a finite number with |v| <= 1e6, got " +
                        describe(n[i]));
    v.push_back(x);
  }
  return v;
}

std::vector<Cylinder> cylinders(const YAML::Node& n, const std::string& where, const std::string& key, bool allow_empty) {
  if (!n.IsDefined() || n.IsNull()) {
    if (allow_empty) return {};
    throw ConfigError(where + ": key '" + key + "': missing (a list of [x, y, z_base, radius, height])");
  }
  if (!n.IsSequence() || (!allow_empty && n.size() == 0))
    throw ConfigError(where + ": key '" + key + "': expected a list of [x, y, z_base, radius, height], got " + describe(n));
  std::vector<Cylinder> out;
  for (size_t i = 0; i < n.size(); ++i) {
    const auto v = numbers(n[i], 5, where, key + "[" + std::to_string(i) + "]", "x, y, z_base, radius, height");
    if (v[3] <= 0 || v[4] <= 0 || v[3] > 100 || v[4] > 100)
      throw ConfigError(where + ": key '" + key + "[" + std::to_string(i) + "]': expected a radius and height in (0, 100] m");
    out.push_back({float(v[0]), float(v[1]), float(v[2]), float(v[3]), float(v[4])});
  }
  return out;
}

Vec3 vec3(const YAML::Node& n, const std::string& where, const std::string& key) {
  if (!n.IsDefined()) throw ConfigError(where + ": key '" + key + "': missing (x, y, z in metres)");
  const auto v = numbers(n, 3, where, key, "x, y, z in metres");
  return {float(v[0]), float(v[1]), float(v[2])};
}

const std::set<std::string> kSceneKeys = {"objects", "obstacles", "start", "goal", "line", "target", "group"};

// A scene block; `target` and `group` are read into the outputs when present.
Scene parse_scene(const YAML::Node& n, const std::string& where, const std::string& key, int64_t* target, bool* has_target,
                  std::string* group, bool* has_group) {
  if (!n.IsMap()) throw ConfigError(where + ": key '" + key + "': expected a mapping, got " + describe(n));
  for (const auto& kv : n) {
    const std::string k = kv.first.as<std::string>();
    if (!kSceneKeys.count(k))
      throw ConfigError(where + ": key '" + key + "." + k +
                        "': unknown (expected objects, obstacles, start, goal, line, target, group)");
  }
  Scene s;
  s.objects = cylinders(n["objects"], where, key + ".objects", false);
  if (const auto same = coincident_objects(s.objects); !same.empty())
    throw ConfigError(where + ": key '" + key + ".objects': " + same);
  s.obstacles = cylinders(n["obstacles"], where, key + ".obstacles", true);
  s.start = vec3(n["start"], where, key + ".start");
  s.goal = vec3(n["goal"], where, key + ".goal");
  s.has_line = true;
  if (n["line"]) {
    if (!n["line"].IsSequence() || n["line"].size() != 2)
      throw ConfigError(where + ": key '" + key + ".line': expected two points [[x, y, z], [x, y, z]], got " +
                        describe(n["line"]));
    s.line[0] = vec3(n["line"][0], where, key + ".line[0]");
    s.line[1] = vec3(n["line"][1], where, key + ".line[1]");
  } else {
    // The objects' line, extended half a spacing past the outer objects (BRIEF §2).
    const auto& a = s.objects.front();
    const auto& b = s.objects.back();
    const double dx = b.x - a.x, dy = b.y - a.y, len = std::hypot(dx, dy);
    if (s.objects.size() < 2 || len < 1e-6)
      throw ConfigError(where + ": key '" + key + ".line': needed when the objects do not span a line");
    const double half = 0.5 * len / double(s.objects.size() - 1);
    const double ux = dx / len, uy = dy / len;
    s.line[0] = {float(a.x - half * ux), float(a.y - half * uy), a.z_base};
    s.line[1] = {float(b.x + half * ux), float(b.y + half * uy), b.z_base};
  }
  if (n["target"]) {
    int64_t t = 0;
    if (!n["target"].IsScalar() || !YAML::convert<int64_t>::decode(n["target"], t) || t < 0 ||
        t >= int64_t(s.objects.size()))
      throw ConfigError(where + ": key '" + key + ".target': expected an object index in [0, " +
                        std::to_string(s.objects.size() - 1) + "], got " + describe(n["target"]));
    if (target) *target = t, *has_target = true;
  }
  if (n["group"]) {
    if (!n["group"].IsScalar() || n["group"].Scalar().empty())
      throw ConfigError(where + ": key '" + key + ".group': expected a name, got " + describe(n["group"]));
    if (group) *group = n["group"].Scalar(), *has_group = true;
  }
  return s;
}

void read_scene_blocks(YAML::Node root, const std::string& where, SceneSpec& spec) {
  if (root["scene"]) {
    bool ht = false, hg = false;
    spec.scene = parse_scene(root["scene"], where, "scene", &spec.target, &ht, &spec.group, &hg);
    spec.has_scene = true;
  }
  if (root["episodes"]) {
    const YAML::Node eps = root["episodes"];
    if (!eps.IsMap()) throw ConfigError(where + ": key 'episodes': expected a mapping of episode name -> scene keys");
    for (const auto& kv : eps) {
      SceneSpec::EpisodeOverride o;
      o.name = kv.first.as<std::string>();
      o.origin = where;
      const std::string key = "episodes." + o.name;
      const YAML::Node e = kv.second;
      if (!e.IsMap()) throw ConfigError(where + ": key '" + key + "': expected a mapping, got " + describe(e));
      if (e["objects"]) {
        o.scene = parse_scene(e, where, key, &o.target, &o.has_target, &o.group, &o.has_group);
        o.has_scene = true;
      } else {
        // only target and/or group
        for (const auto& k : e)
          if (k.first.as<std::string>() != "target" && k.first.as<std::string>() != "group")
            throw ConfigError(where + ": key '" + key + "." + k.first.as<std::string>() +
                              "': unknown without 'objects' (expected target, group, or a whole scene)");
        int64_t t = 0;
        if (e["target"]) {
          if (!e["target"].IsScalar() || !YAML::convert<int64_t>::decode(e["target"], t) || t < 0)
            throw ConfigError(where + ": key '" + key + ".target': expected an object index, got " + describe(e["target"]));
          o.target = t, o.has_target = true;
        }
        if (e["group"]) o.group = e["group"].Scalar(), o.has_group = true;
      }
      spec.episodes.push_back(o);
    }
  }
}


}  // namespace

std::array<double, 9> rotation_rpy_deg(const std::array<double, 3>& rpy_deg) {
  const double r = rpy_deg[0] * M_PI / 180, p = rpy_deg[1] * M_PI / 180, y = rpy_deg[2] * M_PI / 180;
  const double cr = std::cos(r), sr = std::sin(r), cp = std::cos(p), sp = std::sin(p), cy = std::cos(y), sy = std::sin(y);
  return {cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
          sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
          -sp,     cp * sr,                cp * cr};
}

Vec3 HandFrameSpec::to_sensor(const std::array<double, 3>& v, bool translate) const {
  if (frame != "world") return {float(v[0]), float(v[1]), float(v[2])};
  const auto R = rotation_rpy_deg(rpy_deg);
  Vec3 o;
  for (int i = 0; i < 3; ++i)
    o[i] = float(R[3 * i] * v[0] + R[3 * i + 1] * v[1] + R[3 * i + 2] * v[2] + (translate ? translation[i] : 0.0));
  return o;
}

std::array<double, 3> HandFrameSpec::to_world(const Vec3& v, bool translate) const {
  const auto R = rotation_rpy_deg(rpy_deg);
  double d[3];
  for (int i = 0; i < 3; ++i) d[i] = v[i] - (translate ? translation[i] : 0.0);
  return {R[0] * d[0] + R[3] * d[1] + R[6] * d[2], R[1] * d[0] + R[4] * d[1] + R[7] * d[2],
          R[2] * d[0] + R[5] * d[1] + R[8] * d[2]};
}

void SceneSpec::load(const YAML::Node& root, const std::string& path, const std::string& scene_file) {
  read_scene_blocks(root, path, *this);
  if (!scene_file.empty()) {
    fs::path side = scene_file;
    if (side.is_relative()) side = fs::path(path).parent_path() / side;
    const YAML::Node s = [&] {
      try {
        return config::load_file(side.string());
      } catch (const Error& e) {  // a missing or unreadable side file keeps its exit status
        throw Error(path + ": key 'scene_file': " + e.what(), e.exit_code());
      }
    }();
    for (const auto& kv : s)
      if (kv.first.as<std::string>() != "scene" && kv.first.as<std::string>() != "episodes")
        throw ConfigError(side.string() + ": key '" + kv.first.as<std::string>() + "': unknown (expected scene, episodes)");
    read_scene_blocks(s, side.string(), *this);
  }
  bool every_episode_has_scene = !episodes.empty();
  for (const auto& e : episodes) every_episode_has_scene &= e.has_scene;
  if (!has_scene && !every_episode_has_scene)
    throw ConfigError(path + ": key 'scene': missing (the scene: objects, obstacles, start, goal; in the spec or scene_file)");
  // an episode's own target on the shared scene: checked here, in the spec's words, not at the episode's first row
  for (const auto& o : episodes)
    if (o.has_target && !o.has_scene && has_scene && o.target >= int64_t(scene.objects.size()))
      throw ConfigError(o.origin + ": key 'episodes." + o.name + ".target': expected an object index of the spec's scene in [0, " +
                        std::to_string(scene.objects.size() - 1) + "], got " + std::to_string(o.target));
}

const SceneSpec::EpisodeOverride* SceneSpec::override_of(const std::string& name) const {
  const EpisodeOverride* o = nullptr;
  for (const auto& x : episodes)
    if (x.name == name) o = &x;
  return o;
}

void SceneSpec::assign(Episode& e, const std::string& where) const {
  const EpisodeOverride* o = override_of(e.name);
  if (o && o->has_scene) e.scene = o->scene;
  else if (has_scene) e.scene = scene;
  else throw DataError(where + ": no scene (the spec has no 'scene' and 'episodes' has no entry for it)");
  e.target = target;
  e.group = group;
  if (o && o->has_target) e.target = o->target;
  if (o && o->has_group) e.group = o->group;
}

void SceneSpec::check_used(const std::vector<std::string>& names, const std::string& command) const {
  for (const auto& o : episodes)
    if (std::find(names.begin(), names.end(), o.name) == names.end())
      throw ConfigError(o.origin + ": key 'episodes." + o.name + "': no such episode in the input files of " + command);
}

void fill_central_velocity(Episode& e) {
  const size_t T = e.time.size();
  e.hand_velocity.assign(T, {});
  for (size_t k = 0; k < T; ++k) {
    const size_t a = k == 0 ? 0 : k - 1, b = k + 1 == T ? T - 1 : k + 1;
    const double dt = e.time[b] - e.time[a];
    for (int j = 0; j < 3; ++j) e.hand_velocity[k][j] = float((e.hand_position[b][j] - e.hand_position[a][j]) / dt);
  }
}

}  // namespace teleintent::data
