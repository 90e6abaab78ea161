#include "teleintent/data/csv_import.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "teleintent/core/config.h"
#include "teleintent/core/error.h"
#include "teleintent/core/text.h"

namespace fs = std::filesystem;

namespace teleintent::data {

namespace {

// ---- CSV ----

struct Table {
  std::string file;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::vector<int64_t> line;  // 1-based line number of each row
};

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r");
  if (a == std::string::npos) return "";
  const auto b = s.find_last_not_of(" \t\r");
  return s.substr(a, b - a + 1);
}

// Splits one line; double-quoted fields may hold the delimiter ("" is a quote).
std::vector<std::string> split_line(const std::string& line, char delim, const std::string& where) {
  std::vector<std::string> out;
  std::string cur;
  bool quoted = false, was_quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') cur += '"', ++i;
      else if (c == '"') quoted = false;
      else cur += c;
    } else if (c == '"' && trim(cur).empty()) {
      quoted = was_quoted = true;
      cur.clear();
    } else if (c == delim) {
      out.push_back(was_quoted ? cur : trim(cur));
      cur.clear();
      was_quoted = false;
    } else {
      cur += c;
    }
  }
  if (quoted) throw DataError(where + ": unterminated quoted field");
  out.push_back(was_quoted ? cur : trim(cur));
  return out;
}

Table read_table(const std::string& file, char delim) {
  if (const auto why = file_read_problem(file); !why.empty()) throw IoError(file + ": cannot open CSV file: " + why);
  std::ifstream in(file, std::ios::binary);
  if (!in) throw IoError(file + ": cannot open CSV file: " + std::strerror(errno));
  Table t;
  t.file = file;
  std::string line;
  int64_t n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (n == 1 && line.size() >= 3 && line.compare(0, 3, "\xEF\xBB\xBF") == 0) line.erase(0, 3);  // UTF-8 BOM
    if (trim(line).empty() || trim(line)[0] == '#') continue;
    if (line.find('\0') != std::string::npos) throw DataError(file + ":" + std::to_string(n) + ": not a text CSV file (NUL byte)");
    auto fields = split_line(line, delim, file + ":" + std::to_string(n));
    if (t.header.empty()) {
      t.header = fields;
      for (size_t i = 0; i < fields.size(); ++i) {
        if (fields[i].empty())
          throw DataError(file + ":" + std::to_string(n) + ": header column " + std::to_string(i + 1) + " has no name");
        const auto first = std::find(fields.begin(), fields.begin() + long(i), fields[i]);
        if (first != fields.begin() + long(i))
          throw DataError(file + ":" + std::to_string(n) + ": header column " + std::to_string(i + 1) + " '" + fields[i] +
                          "' repeats column " + std::to_string(first - fields.begin() + 1) + " (column names must be unique)");
      }
      continue;
    }
    if (fields.size() != t.header.size())
      throw DataError(file + ":" + std::to_string(n) + ": " + std::to_string(fields.size()) + " fields, the header has " +
                      std::to_string(t.header.size()));
    t.rows.push_back(std::move(fields));
    t.line.push_back(n);
  }
  if (t.header.empty()) throw DataError(file + ": empty CSV file (expected a header line and rows)");
  if (t.rows.empty()) throw DataError(file + ": no data rows after the header");
  return t;
}

struct Cols {
  int time = -1, yaw = -1, grab = -1, tracked = -1, eyaw = -1, episode = -1, target = -1, group = -1, split = -1;
  std::array<int, 3> pos{-1, -1, -1}, vel{-1, -1, -1}, normal{-1, -1, -1}, effector{-1, -1, -1};
};

int find_column(const Table& t, const std::string& name, const std::string& key) {
  if (name.empty()) return -1;
  const auto it = std::find(t.header.begin(), t.header.end(), name);
  if (it == t.header.end()) {
    std::string have;
    for (const auto& h : t.header) have += (have.empty() ? "" : ", ") + h;
    throw DataError(t.file + ":1: no column '" + name + "' (spec key 'columns." + key + "'; the header has: " + have + ")");
  }
  return int(it - t.header.begin());
}

std::array<int, 3> find3(const Table& t, const std::vector<std::string>& names, const std::string& key) {
  std::array<int, 3> c{-1, -1, -1};
  if (names.empty()) return c;
  for (int i = 0; i < 3; ++i) c[i] = find_column(t, names[i], key);
  return c;
}

// One numeric cell. Empty or NaN is returned as NaN when `allow_missing`.
double cell(const Table& t, size_t r, int c, bool allow_missing = false) {
  const std::string& s = t.rows[r][c];
  auto where = [&] {
    return t.file + ":" + std::to_string(t.line[r]) + ": column '" + t.header[c] + "' (column " + std::to_string(c + 1) + ")";
  };
  if (s.empty()) {
    if (allow_missing) return NAN;
    throw DataError(where() + ": expected a number, got an empty field");
  }
  // decimal only: strtod also reads hexadecimal ("0x10" = 16), which no recorder writes
  const bool decimal = s.find_first_not_of("0123456789+-.eE") == std::string::npos;
  const bool nan_word = s == "nan" || s == "NaN" || s == "NAN";
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s.c_str(), &end);
  if ((!decimal && !nan_word) || end == s.c_str() || *end != '\0')
    throw DataError(where() + ": expected a decimal number, got '" + clip_value(s) + "'");
  if (!std::isfinite(v)) {
    if (allow_missing && std::isnan(v)) return NAN;
    throw DataError(where() + ": expected a finite number, got '" + clip_value(s) + "'");
  }
  return v;
}

std::string at(const Table& t, size_t r, int c) {
  return t.file + ":" + std::to_string(t.line[r]) + ": column '" + t.header[c] + "' (column " + std::to_string(c + 1) + ")";
}

// Cell c of row r in the spec's units scaled to SI by `scale`, as the float32
// the file stores: a value beyond the schema's |x| <= 1e6 (data/episode.cpp)
// is named on its own line (the episode's check would name only the
// episode and an element index).
float f32(const Table& t, size_t r, int c, double scaled) {
  if (std::isfinite(scaled) && std::abs(scaled) > 1e6)
    throw DataError(at(t, r, c) + ": value '" + clip_value(t.rows[r][c]) +
                    "' is beyond the schema's |x| <= 1e6 (m, m/s, rad) after unit scaling");
  return static_cast<float>(scaled);
}

}  // namespace

CsvImportSpec load_csv_spec(const std::string& path) {
  YAML::Node root = config::load_file(path);
  CsvImportSpec spec;
  try {
    spec = config::resolve<CsvImportSpec>(root);  // scene and episodes: read_elsewhere, loaded below
  } catch (const ConfigError& e) {
    throw ConfigError(path + ": " + e.what());
  }
  auto fail = [&](const std::string& key, const std::string& what) { throw ConfigError(path + ": key '" + key + "': " + what); };
  if (spec.delimiter == "\\t") spec.delimiter = "\t";
  if (spec.delimiter.size() != 1 || spec.delimiter == "\"" || spec.delimiter == "\n")
    fail("delimiter", "expected one character other than a quote or newline, got '" + spec.delimiter + "'");
  const auto& c = spec.columns;
  for (const auto& [key, v] : std::vector<std::pair<std::string, const std::vector<std::string>*>>{
           {"columns.hand_position", &c.hand_position}, {"columns.effector_position", &c.effector_position}})
    if (v->size() != 3) fail(key, "expected 3 column names (x, y, z), got " + std::to_string(v->size()));
  for (const auto& [key, v] : std::vector<std::pair<std::string, const std::vector<std::string>*>>{
           {"columns.hand_velocity", &c.hand_velocity}, {"columns.hand_palm_normal", &c.hand_palm_normal}})
    if (!v->empty() && v->size() != 3) fail(key, "expected [] or 3 column names (x, y, z), got " + std::to_string(v->size()));
  if (c.time.empty()) fail("columns.time", "expected a column name");
  if (c.hand_grab.empty()) fail("columns.hand_grab", "expected a column name");
  spec.scenes.load(root, path, spec.scene_file);
  return spec;
}

namespace {

Cols find_columns(const Table& t, const CsvColumns& cn) {
  Cols c;
  c.time = find_column(t, cn.time, "time");
  c.pos = find3(t, cn.hand_position, "hand_position");
  c.vel = find3(t, cn.hand_velocity, "hand_velocity");
  c.normal = find3(t, cn.hand_palm_normal, "hand_palm_normal");
  c.yaw = find_column(t, cn.hand_yaw, "hand_yaw");
  c.grab = find_column(t, cn.hand_grab, "hand_grab");
  c.tracked = find_column(t, cn.hand_tracked, "hand_tracked");
  c.effector = find3(t, cn.effector_position, "effector_position");
  c.eyaw = find_column(t, cn.effector_yaw, "effector_yaw");
  c.episode = find_column(t, cn.episode, "episode");
  c.target = find_column(t, cn.target, "target");
  c.group = find_column(t, cn.group, "group");
  c.split = find_column(t, cn.split, "split");
  return c;
}

// The import's state across files: episodes in first-row order, where each
// starts, and the per-episode text columns checked to be constant.
class CsvImporter {
 public:
  explicit CsvImporter(const CsvImportSpec& spec) : spec_(spec) {
    const auto& u = spec.units;
    ts_ = u.time == "s" ? 1 : u.time == "ms" ? 1e-3 : u.time == "us" ? 1e-6 : 1e-9;
    ls_ = u.length == "m" ? 1 : u.length == "cm" ? 1e-2 : 1e-3;
    as_ = u.angle == "rad" ? 1 : M_PI / 180;
    ds_.info.scenario = Scenario::kPickPlace;
    ds_.info.rate_hz = spec.rate_hz;
    ds_.info.generator = spec.generator;
  }
  void add_file(const std::string& file) {
    const Table t = read_table(file, spec_.delimiter[0]);
    const Cols c = find_columns(t, spec_.columns);
    const std::string stem = fs::path(file).stem().string();
    std::string last_name;
    for (size_t r = 0; r < t.rows.size(); ++r) add_row(file, t, c, r, stem, last_name);
  }
  Dataset finish();

 private:
  struct Row {
    const Table& t;
    size_t r;
    bool tracked;
  };
  Episode& episode_of(const std::string& file, const Table& t, const Cols& c, size_t r, const std::string& stem,
                      std::string& last_name);
  void add_row(const std::string& file, const Table& t, const Cols& c, size_t r, const std::string& stem,
               std::string& last_name);
  // `unit`: a direction (the palm normal), refused when zero
  void hand3(const Row& w, const std::array<int, 3>& cols, double scale, std::vector<Vec3>& out, const Vec3& fallback,
             bool transform, bool translate, bool unit = false) const;
  void hand1(const Row& w, int col, double scale, std::vector<float>& out, float fallback) const;
  void constant(const Row& w, int col, std::string& seen, const char* what, const std::string& name) const;
  void split_column(const Row& w, int col, const std::string& name);
  void finish_episode(size_t i);

  struct Extra {
    std::string target_text, group_text;
  };
  const CsvImportSpec& spec_;
  double ts_ = 1, ls_ = 1, as_ = 1;  // unit scales
  Dataset ds_;
  std::map<std::string, size_t> index_;        // episode name -> position in ds_.episodes
  std::map<std::string, std::string> origin_;  // episode name -> "file:line" of its first row
  std::map<std::string, std::string> split_of_;
  std::vector<Extra> extra_;
};

// The episode row r belongs to (a new one on its first row); its rows must be contiguous.
Episode& CsvImporter::episode_of(const std::string& file, const Table& t, const Cols& c, size_t r,
                                 const std::string& stem, std::string& last_name) {
  const std::string name = c.episode >= 0 ? t.rows[r][c.episode] : stem;
  if (name.empty()) throw DataError(at(t, r, c.episode) + ": empty episode name");
  auto it = index_.find(name);
  if (it == index_.end()) {
    it = index_.emplace(name, ds_.episodes.size()).first;
    Episode e;
    e.name = name;
    ds_.episodes.push_back(std::move(e));
    extra_.push_back({});
    origin_[name] = file + ":" + std::to_string(t.line[r]);
  } else if (c.episode < 0 && last_name.empty()) {  // a file's first row, its episode named after the file
    throw DataError(file + ": a second file named '" + name + "' (it also is " +
                    origin_[name].substr(0, origin_[name].rfind(':')) +
                    "; without an episode column, episodes are named after their files: rename one)");
  } else if (name != last_name) {
    throw DataError(file + ":" + std::to_string(t.line[r]) + ": rows of episode '" + name +
                    "' are not contiguous (it also starts at " + origin_[name] + ")");
  }
  last_name = name;
  return ds_.episodes[it->second];
}

void CsvImporter::add_row(const std::string& file, const Table& t, const Cols& c, size_t r, const std::string& stem,
                          std::string& last_name) {
  Episode& e = episode_of(file, t, c, r, stem, last_name);
  Extra& x = extra_[index_[e.name]];
  const bool tracked = c.tracked < 0 || [&] {
    const double v = cell(t, r, c.tracked);
    if (v != 0 && v != 1) throw DataError(at(t, r, c.tracked) + ": expected 0 or 1, got '" + clip_value(t.rows[r][c.tracked]) + "'");
    return v == 1;
  }();
  const Row w{t, r, tracked};
  const double time = cell(t, r, c.time) * ts_;
  if (!e.time.empty() && !(time > e.time.back()))
    throw DataError(at(t, r, c.time) + ": time " + t.rows[r][c.time] + " is not after the previous row's (episode '" +
                    e.name + "')");
  e.time.push_back(time);
  hand3(w, c.pos, ls_, e.hand_position, {}, true, true);
  hand3(w, c.vel, ls_, e.hand_velocity, {}, true, false);
  hand3(w, c.normal, 1.0, e.hand_palm_normal, {0.f, -1.f, 0.f}, true, false, true);
  hand1(w, c.yaw, as_, e.hand_yaw, 0.f);
  hand1(w, c.grab, 1.0, e.hand_grab, 0.f);
  if (e.hand_grab.back() < 0 || e.hand_grab.back() > 1)
    throw DataError(at(t, r, c.grab) + ": expected a grab strength in [0, 1], got '" + clip_value(t.rows[r][c.grab]) + "'");
  e.hand_tracked.push_back(tracked ? 1 : 0);
  Vec3 ep{};
  for (int i = 0; i < 3; ++i) ep[i] = f32(t, r, c.effector[i], cell(t, r, c.effector[i]) * ls_);
  e.effector_position.push_back(ep);
  e.effector_yaw.push_back(c.eyaw >= 0 ? f32(t, r, c.eyaw, cell(t, r, c.eyaw) * as_) : 0.f);
  constant(w, c.target, x.target_text, "target", e.name);
  constant(w, c.group, x.group_text, "group", e.name);
  split_column(w, c.split, e.name);
}

// Hand fields: a dropout row (tracked 0) may leave them empty; they repeat the last row.
void CsvImporter::hand3(const Row& w, const std::array<int, 3>& cols, double scale, std::vector<Vec3>& out,
                        const Vec3& fallback, bool transform, bool translate, bool unit) const {
  if (cols[0] < 0) return out.push_back(fallback);
  std::array<double, 3> v{};
  bool missing = false;
  for (int i = 0; i < 3; ++i) {
    v[i] = cell(w.t, w.r, cols[i], !w.tracked) * scale;
    missing |= std::isnan(v[i]);
  }
  if (missing) {
    if (out.empty()) throw DataError(at(w.t, w.r, cols[0]) + ": an untracked first row needs values (nothing to repeat yet)");
    return out.push_back(out.back());
  }
  for (int i = 0; i < 3; ++i) f32(w.t, w.r, cols[i], v[i]);
  const Vec3 o = transform ? spec_.hand.to_sensor(v, translate) : Vec3{float(v[0]), float(v[1]), float(v[2])};
  for (int i = 0; i < 3; ++i)  // the frame's rotation and shift, too
    if (!std::isfinite(o[i]))
      throw DataError(at(w.t, w.r, cols[0]) + ": in the sensor frame beyond the float32 range of the schema (|x| < 3.4e38)");
  if (unit && o[0] == 0 && o[1] == 0 && o[2] == 0) {
    // a recorder's zeros on a dropout row: repeated from the last row, as empty fields are
    if (!w.tracked) return out.push_back(out.empty() ? fallback : out.back());
    throw DataError(at(w.t, w.r, cols[0]) + ": palm normal (0, 0, 0) has no direction (expected a unit vector; on a "
                    "dropout row set the tracked column to 0 or leave the fields empty)");
  }
  out.push_back(o);
}

void CsvImporter::hand1(const Row& w, int col, double scale, std::vector<float>& out, float fallback) const {
  if (col < 0) return out.push_back(fallback);
  const double v = cell(w.t, w.r, col, !w.tracked);
  if (std::isnan(v)) {
    if (out.empty()) throw DataError(at(w.t, w.r, col) + ": an untracked first row needs values (nothing to repeat yet)");
    return out.push_back(out.back());
  }
  out.push_back(f32(w.t, w.r, col, v * scale));
}

void CsvImporter::constant(const Row& w, int col, std::string& seen, const char* what, const std::string& name) const {
  if (col < 0) return;
  const std::string& v = w.t.rows[w.r][col];
  if (seen.empty()) seen = v;
  else if (v != seen)
    throw DataError(at(w.t, w.r, col) + ": " + what + " '" + v + "' differs from '" + seen + "' on earlier rows of episode '" +
                    name + "' (expected one value per episode)");
}

void CsvImporter::split_column(const Row& w, int col, const std::string& name) {
  if (col < 0) return;
  const std::string& v = w.t.rows[w.r][col];
  if (v != "train" && v != "val" && v != "test")
    throw DataError(at(w.t, w.r, col) + ": expected train, val or test, got '" + clip_value(v) + "'");
  auto [sit, fresh] = split_of_.emplace(name, v);
  if (!fresh && sit->second != v)
    throw DataError(at(w.t, w.r, col) + ": split '" + v + "' differs from '" + sit->second +
                    "' on earlier rows of episode '" + name + "'");
}

// Times from 0, the scene, target and group, velocity and labels, validation.
void CsvImporter::finish_episode(size_t i) {
  Episode& e = ds_.episodes[i];
  const std::string where = origin_[e.name] + ": episode '" + e.name + "'";
  if (e.time.size() < 2) throw DataError(where + ": needs at least 2 rows, has " + std::to_string(e.time.size()));
  const double t0 = e.time[0];
  for (auto& t : e.time) t -= t0;
  spec_.scenes.assign(e, where);
  // a column and the spec's own entry for this episode must not disagree: one of them would be ignored
  const auto* o = spec_.scenes.override_of(e.name);
  const auto conflict = [&](const std::string& column, const std::string& got, const char* key, const std::string& spec) {
    throw DataError(where + ": column '" + column + "' gives " + got + ", spec key 'episodes." + e.name + "." + key +
                    "' gives " + spec + " (give it in one place)");
  };
  if (!extra_[i].target_text.empty()) {
    char* end = nullptr;
    const long v = std::strtol(extra_[i].target_text.c_str(), &end, 10);
    if (*end != '\0' || v < 0 || v >= long(e.scene.objects.size()))
      throw DataError(where + ": column '" + spec_.columns.target + "': expected an object index in [0, " +
                      std::to_string(e.scene.objects.size() - 1) + "], got '" + clip_value(extra_[i].target_text) + "'");
    if (o && o->has_target && o->target != v)
      conflict(spec_.columns.target, std::to_string(v), "target", std::to_string(o->target));
    e.target = v;
  }
  if (!extra_[i].group_text.empty()) {
    if (o && o->has_group && o->group != extra_[i].group_text)
      conflict(spec_.columns.group, "'" + extra_[i].group_text + "'", "group", "'" + o->group + "'");
    e.group = extra_[i].group_text;
  }
  if (e.target >= int64_t(e.scene.objects.size()))
    throw DataError(where + ": target " + std::to_string(e.target) + " is not an object index of its scene (" +
                    std::to_string(e.scene.objects.size()) + " objects)");
  if (spec_.columns.hand_velocity.empty()) fill_central_velocity(e);
  derive_grab_labels(e);
  validate_shapes(e, Scenario::kPickPlace, where);
  validate_episode(e, Scenario::kPickPlace, where);
}

Dataset CsvImporter::finish() {
  for (size_t i = 0; i < ds_.episodes.size(); ++i) finish_episode(i);
  for (const auto& [name, split] : split_of_) {
    auto& v = split == "train" ? ds_.splits.train : split == "val" ? ds_.splits.val : ds_.splits.test;
    v.push_back(name);
  }
  // keep file order inside each split
  for (auto* v : {&ds_.splits.train, &ds_.splits.val, &ds_.splits.test})
    std::sort(v->begin(), v->end(), [&](const std::string& a, const std::string& b) { return index_[a] < index_[b]; });
  std::vector<std::string> names;
  for (const auto& e : ds_.episodes) names.push_back(e.name);
  spec_.scenes.check_used(names, "import csv");
  return std::move(ds_);
}

}  // namespace

Dataset import_csv(const CsvImportSpec& spec, const std::vector<std::string>& files) {
  if (files.empty()) throw ConfigError("import csv: no input files");
  CsvImporter importer(spec);
  for (const auto& file : files) importer.add_file(file);
  return importer.finish();
}

}  // namespace teleintent::data
