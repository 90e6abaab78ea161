#include "teleintent/runtime/stdin_protocol.h"

#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <set>

#include "teleintent/core/error.h"
#include "teleintent/core/json.h"
#include "teleintent/core/text.h"

namespace teleintent::runtime::protocol {

namespace {

constexpr double kMaxAbs = 1e6;  // the HDF5 path's bound on times; also on coordinates here

std::string dump(const Json& v) { return v.dump(-1, ' ', false, Json::error_handler_t::replace); }

[[noreturn]] void bad(const std::string& field, const std::string& expected, const Json& got) {
  std::string g = dump(got);
  if (g.size() > 80) g = g.substr(0, 77) + "...";
  throw DataError("'" + field + "': expected " + expected + ", got " + g);
}

std::string range(double lo, double hi) {
  const auto f = [](double v) { return std::abs(v) == kMaxAbs ? std::string(v < 0 ? "-1e6" : "1e6") : dump(Json(v)); };
  return "a number in [" + f(lo) + ", " + f(hi) + "]";
}

double number(const Json& v, const std::string& field, double lo, double hi) {
  if (!v.is_number()) bad(field, range(lo, hi), v);
  const double x = v.get<double>();
  if (!std::isfinite(x) || x < lo || x > hi) bad(field, range(lo, hi), v);
  return x;
}

// A list of `n` numbers (n_max > n: up to n_max), each in [lo, hi].
std::vector<double> numbers(const Json& v, const std::string& field, size_t n, size_t n_max, double lo, double hi,
                            const std::string& shape) {
  if (!v.is_array() || v.size() < n || v.size() > n_max) bad(field, shape, v);
  std::vector<double> out;
  for (size_t i = 0; i < v.size(); ++i) out.push_back(number(v[i], field + "[" + std::to_string(i) + "]", lo, hi));
  return out;
}

const Json* field(const Json& m, const char* key) {
  const auto it = m.find(key);
  return it == m.end() || it->is_null() ? nullptr : &*it;  // null = absent
}

data::Vec3 vec3(const Json& m, const char* key) {
  const Json* v = field(m, key);
  if (!v) return {NAN, NAN, NAN};
  const auto x = numbers(*v, key, 3, 3, -kMaxAbs, kMaxAbs, "[x, y, z] of finite numbers");
  return {float(x[0]), float(x[1]), float(x[2])};
}

float optional(const Json& m, const char* key, double lo, double hi) {
  const Json* v = field(m, key);
  return v ? static_cast<float>(number(*v, key, lo, hi)) : NAN;
}

std::vector<data::Cylinder> cylinders(const Json& m, const char* key, bool required) {
  std::vector<data::Cylinder> out;
  const Json* v = field(m, key);
  if (!v) {
    if (required) throw DataError(std::string("scene: '") + key + "' missing");
    return out;
  }
  const std::string shape = "[x, y, radius] with radius in (0, 100]";
  if (!v->is_array()) bad(std::string("scene.") + key, "a list of " + shape, *v);
  for (size_t i = 0; i < v->size(); ++i) {
    const std::string f = std::string("scene.") + key + "[" + std::to_string(i) + "]";
    const auto x = numbers((*v)[i], f, 3, 3, -kMaxAbs, kMaxAbs, shape);
    if (!(x[2] > 0 && x[2] <= 100)) bad(f, shape, (*v)[i]);
    data::Cylinder c;
    c.x = float(x[0]), c.y = float(x[1]), c.radius = float(x[2]);
    out.push_back(c);
  }
  return out;
}

// Refuses a key given twice in one object (the parser would keep the last silently).
struct DuplicateKeys {
  std::vector<std::set<std::string>> open;
  bool operator()(int, Json::parse_event_t event, Json& parsed) {
    if (event == Json::parse_event_t::object_start) open.emplace_back();
    else if (event == Json::parse_event_t::object_end) open.pop_back();
    else if (event == Json::parse_event_t::key && !open.empty() && !open.back().insert(parsed.get<std::string>()).second)
      throw DataError("not a JSON object: key \"" + parsed.get<std::string>() + "\" given twice");
    return true;
  }
};

}  // namespace

Json parse_message(const std::string& line, std::initializer_list<const char*> types) {
  Json m;
  // the parser stops at a NUL byte and would accept the line up to it
  if (const auto nul = line.find('\0'); nul != std::string::npos)
    throw DataError("not a JSON object: a NUL byte at column " + std::to_string(nul + 1));
  try {
    DuplicateKeys dup;
    m = Json::parse(line, std::ref(dup));
  } catch (const Json::exception& e) {
    throw DataError("not a JSON object: " + json::error_text(e));
  }
  std::string list;
  for (const char* t : types) list += (list.empty() ? "" : " | ") + std::string(t);
  if (!m.is_object() || !m.contains("type")) throw DataError("expected a JSON object with \"type\": " + list);
  const Json& t = m["type"];
  bool ok = false;
  for (const char* x : types) ok |= t.is_string() && t.get<std::string>() == x;
  if (!ok) bad("type", list, t);
  return m;
}

const std::string& message_type(const Json& m) { return m.at("type").get_ref<const std::string&>(); }

void check_fields(const Json& m, std::initializer_list<const char*> fields) {
  for (const auto& item : m.items()) {
    if (item.key() == "type") continue;
    bool known = false;
    for (const char* f : fields) known |= item.key() == f;
    if (known) continue;
    std::string list;
    for (const char* f : fields) list += (list.empty() ? "" : ", ") + std::string(f);
    throw DataError(message_type(m) + ": unknown field " + dump(Json(clip_value(item.key(), 40))) + " (expected " +
                    (list.empty() ? "none" : list) + ")");
  }
}

void check_target_fields(const Json& m, bool assist) {
  const std::string& type = message_type(m);
  if (type == "scene") check_fields(m, {"objects", "obstacles", "line", "start"});
  else if (type == "sample" && assist)
    check_fields(m, {"time", "grab", "velocity", "position", "palm_normal", "yaw", "tracked", "effector", "command"});
  else if (type == "sample")  // "command" is the operator's command for the arbitration: with --assist only
    check_fields(m, {"time", "grab", "velocity", "position", "palm_normal", "yaw", "tracked", "effector"});
  else if (type == "missing") check_fields(m, {"time"});
  else check_fields(m, {});  // reset
}

void check_grasp_fields(const Json& m) {
  const std::string& type = message_type(m);
  if (type == "scene") check_fields(m, {"objects", "K", "T_world_cam"});
  else if (type == "sample")
    check_fields(m, {"time", "grab", "velocity", "position", "palm_normal", "yaw", "tracked", "effector", "height", "width",
                     "depth"});
  else if (type == "missing") check_fields(m, {"time"});
  else check_fields(m, {});
}

void SampleTimes::reset() { have_ = false; }

double SampleTimes::next(const Json& m) {
  const double t = time_of(m);
  if (have_ && !(t > last_))
    throw DataError("'time': expected more than the previous sample's " + dump(Json(last_)) + " (times increase within a scene; "
                    "send a reset to start again), got " + dump(Json(t)));
  last_ = t;
  have_ = true;
  return t;
}

double time_of(const Json& m) {
  const Json* v = field(m, "time");
  if (!v) throw DataError(message_type(m) + ": 'time' missing");
  return number(*v, "time", -kMaxAbs, kMaxAbs);
}

data::FeatureSample hand_sample(const Json& m, double time) {
  data::FeatureSample s;
  s.time = time;
  s.grab = optional(m, "grab", 0, 1);
  s.yaw = optional(m, "yaw", -kMaxAbs, kMaxAbs);
  s.velocity = vec3(m, "velocity");
  s.position = vec3(m, "position");
  s.palm_normal = vec3(m, "palm_normal");
  if (const Json* tr = field(m, "tracked")) {
    if (tr->is_boolean()) s.tracked = tr->get<bool>();
    else if (tr->is_number_integer() && (*tr == 0 || *tr == 1)) s.tracked = *tr == 1;
    else bad("tracked", "true, false, 1 or 0", *tr);
  }
  const auto e = vec3(m, "effector");
  s.effector = {e[0], e[1], e[2]};
  return s;
}

bool operator_command(const Json& m, std::array<double, 2>& out) {
  const Json* v = field(m, "command");
  if (!v) return false;
  const auto x = numbers(*v, "command", 2, 2, -kMaxAbs, kMaxAbs, "[ux, uy] (m/s, world)");
  out = {x[0], x[1]};
  return true;
}

data::Scene target_scene(const Json& m) {
  data::Scene s;
  s.objects = cylinders(m, "objects", true);
  if (s.objects.empty()) throw DataError("scene: 'objects': needs at least one object");
  if (const auto same = data::coincident_objects(s.objects); !same.empty()) throw DataError("scene: 'objects': " + same);
  s.obstacles = cylinders(m, "obstacles", false);
  const Json* l = field(m, "line");
  const std::string line_shape = "[[x, y], [x, y]] with two distinct ends";
  if (!l || !l->is_array() || l->size() != 2) bad("scene.line", line_shape, l ? *l : Json());
  for (int k = 0; k < 2; ++k) {
    const auto p = numbers((*l)[k], "scene.line[" + std::to_string(k) + "]", 2, 2, -kMaxAbs, kMaxAbs, line_shape);
    s.line[k] = {float(p[0]), float(p[1]), 0.f};
  }
  const double dx = s.line[1][0] - s.line[0][0], dy = s.line[1][1] - s.line[0][1];
  if (!(dx * dx + dy * dy > 1e-12)) bad("scene.line", line_shape, *l);
  s.has_line = true;
  const Json* st = field(m, "start");
  if (!st) throw DataError("scene: 'start' missing (expected [x, y])");
  const auto p = numbers(*st, "scene.start", 2, 3, -kMaxAbs, kMaxAbs, "[x, y] or [x, y, z]");
  s.start = {float(p[0]), float(p[1]), p.size() > 2 ? float(p[2]) : 0.f};
  return s;
}

data::Episode grasp_scene(const Json& m, int64_t image, bool& camera) {
  data::Episode e;
  const Json* obj = field(m, "objects");
  const std::string shape = "[x, y, z_base, radius, height] with radius and height in (0, 100]";
  if (!obj || !obj->is_array() || obj->empty()) bad("scene.objects", "a non-empty list of " + shape, obj ? *obj : Json());
  for (size_t i = 0; i < obj->size(); ++i) {
    const std::string f = "scene.objects[" + std::to_string(i) + "]";
    const auto c = numbers((*obj)[i], f, 5, 5, -kMaxAbs, kMaxAbs, shape);
    if (!(c[3] > 0 && c[3] <= 100 && c[4] > 0 && c[4] <= 100)) bad(f, shape, (*obj)[i]);
    e.scene.objects.push_back({float(c[0]), float(c[1]), float(c[2]), float(c[3]), float(c[4])});
  }
  const Json *K = field(m, "K"), *T = field(m, "T_world_cam");
  camera = K || T;
  if (!camera) return e;
  if (!K || !T) throw DataError("scene: 'K' and 'T_world_cam' go together (got only one of them)");
  const auto k = numbers(*K, "K", 9, 9, -kMaxAbs, kMaxAbs, "9 finite numbers (row-major 3x3)");
  const auto t = numbers(*T, "T_world_cam", 16, 16, -kMaxAbs, kMaxAbs, "16 finite numbers (row-major 4x4)");
  std::copy(k.begin(), k.end(), e.grasp.K.begin());
  std::copy(t.begin(), t.end(), e.grasp.T_world_cam.begin());
  e.grasp.width = e.grasp.height = image;
  data::validate_grasp_camera(e.grasp, "scene");
  return e;
}

void depth_frame(const Json& m, int64_t image, std::vector<uint8_t>& bytes, std::vector<uint16_t>& out) {
  const auto size = [&](const char* key) {
    const Json* v = field(m, key);
    if (!v) return image;
    const double x = number(*v, key, 1, 1e5);
    if (x != std::floor(x)) bad(key, "a whole number of pixels", *v);  // 100.9 is no frame size, not 100
    return static_cast<int64_t>(x);
  };
  const int64_t h = size("height"), w = size("width");
  if (h != image || w != image)
    throw DataError("sample: depth of " + std::to_string(h) + "x" + std::to_string(w) + ", the model takes " +
                    std::to_string(image) + "x" + std::to_string(image));
  const Json& d = m.at("depth");
  const std::string expected = "base64 of " + std::to_string(h * w) + " little-endian uint16 millimetres (" +
                               std::to_string(2 * out.size()) + " bytes)";
  if (!d.is_string() || !base64_decode(d.get_ref<const std::string&>(), bytes) || bytes.size() != 2 * out.size())
    throw DataError("sample: 'depth': expected " + expected);
  for (size_t i = 0; i < out.size(); ++i) out[i] = uint16_t(bytes[2 * i] | (bytes[2 * i + 1] << 8));
}

std::string error_reply(int64_t line, const std::string& message) {
  return "{\"error\": " + dump(Json("line " + std::to_string(line) + ": " + message)) + "}";
}

std::string json_string(const std::string& s) { return dump(Json(s)); }

// Hand-written: a few lines, and no Debian package the project already uses offers it.
bool base64_decode(const std::string& in, std::vector<uint8_t>& out) {
  static const auto table = [] {
    std::array<int8_t, 256> t{};
    t.fill(-1);
    const char* a = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    for (int i = 0; i < 64; ++i) t[static_cast<uint8_t>(a[i])] = static_cast<int8_t>(i);
    return t;
  }();
  out.clear();
  if (in.size() % 4 != 0) return false;
  for (size_t i = 0; i < in.size(); i += 4) {
    int v[4];
    int pad = 0;
    for (int j = 0; j < 4; ++j) {
      const char c = in[i + j];
      if (c == '=' && i + 4 == in.size() && j >= 2) {
        v[j] = 0, ++pad;
        continue;
      }
      if (pad) return false;
      v[j] = table[static_cast<uint8_t>(c)];
      if (v[j] < 0) return false;
    }
    const uint32_t x = (uint32_t(v[0]) << 18) | (uint32_t(v[1]) << 12) | (uint32_t(v[2]) << 6) | uint32_t(v[3]);
    out.push_back(uint8_t(x >> 16));
    if (pad < 2) out.push_back(uint8_t(x >> 8));
    if (pad < 1) out.push_back(uint8_t(x));
  }
  return true;
}

}  // namespace teleintent::runtime::protocol
