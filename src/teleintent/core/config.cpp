#include "teleintent/core/config.h"

#include <cctype>
#include <cerrno>
#include <cstring>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "teleintent/core/text.h"

namespace teleintent::config {

namespace {
// yaml-cpp keeps both entries of a key written twice and finds the first, so
// a later value would be silently ignored: refuse it, naming the line. A key
// that is not a scalar (a YAML complex key, `? [a, b]: 1`) names nothing, and
// every reader takes keys as strings: refuse it too (found by fuzz_config).
void refuse_bad_keys(const YAML::Node& n, const std::string& path, const std::string& prefix) {
  if (n.IsSequence())
    for (size_t i = 0; i < n.size(); ++i) refuse_bad_keys(n[i], path, prefix + "[" + std::to_string(i) + "]");
  if (!n.IsMap()) return;
  std::set<std::string> seen;
  for (const auto& kv : n) {
    if (!kv.first.IsScalar())
      throw ConfigError(path + ": line " + std::to_string(kv.first.Mark().line + 1) + ": a key under '" + prefix +
                        "' that is not a name (a YAML complex key); expected NAME: VALUE");
    const std::string key = kv.first.Scalar();
    if (!seen.insert(key).second)
      throw ConfigError(path + ": key '" + prefix + key + "' given twice (again at line " +
                        std::to_string(kv.first.Mark().line + 1) + ")");
    refuse_bad_keys(kv.second, path, prefix + key + ".");
  }
}
}  // namespace

YAML::Node load_file(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::exists(path, ec) && !std::filesystem::is_regular_file(path, ec))
    throw ConfigError(path + ": expected a config file, got a folder or special file");
  std::ifstream in(path);
  if (!in && std::filesystem::exists(path, ec))  // there, but not readable: a file problem, with its reason
    throw IoError(path + ": cannot read config file: " + std::strerror(errno));
  if (!in) throw ConfigError(path + ": cannot open config file (no such file)");
  try {
    // LoadAll, not Load: Load reads the first document and drops the rest,
    // with whatever unknown keys or values they hold, unchecked
    const auto docs = YAML::LoadAll(in);
    if (docs.size() > 1) {
      const int line = docs[1].Mark().line;  // -1 for an empty document
      throw ConfigError(path + ": holds " + std::to_string(docs.size()) + " YAML documents (the second " +
                        (line >= 0 ? "from line " + std::to_string(line + 1) + ", " : "") + "after a '---'); expected one");
    }
    YAML::Node n = docs.empty() ? YAML::Node() : docs[0];
    if (n.IsNull()) return YAML::Node(YAML::NodeType::Map);
    if (!n.IsMap()) throw ConfigError(path + ": expected a YAML mapping at the top level");
    refuse_bad_keys(n, path, "");
    return n;
  } catch (const YAML::Exception& e) {
    // yaml-cpp quotes the offending character raw: a binary file's byte would reach the terminal
    throw ConfigError(path + ": YAML syntax error at line " + std::to_string(e.mark.line + 1) + ": " + printable(e.msg));
  }
}

namespace {
// Whether `name` occurs in `text` from `from` on as a whole word (letters,
// digits and '_' around it do not count; dots do, so "lr" is in "train.lr").
bool has_word(const std::string& text, const std::string& name, size_t from) {
  const auto word = [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; };
  for (auto at = text.find(name, from); !name.empty() && at != std::string::npos; at = text.find(name, at + 1)) {
    const size_t end = at + name.size();
    if ((at == 0 || !word(text[at - 1])) && (end == text.size() || !word(text[end]))) return true;
  }
  return false;
}

// A constraint between keys (`Reader::require`: "config key 'KEY': expected
// ... OTHER ...", no value quoted) whose OTHER, named relative to KEY's
// section, is the key `k` of an override.
bool constraint_names(const std::string& what, size_t close, const std::string& key, const std::string& k) {
  if (what.compare(close, 11, "': expected") != 0 || what.find(", got '", close) != std::string::npos) return false;
  const std::string section = key.substr(0, key.rfind('.') + 1);
  if (k.size() <= section.size() || k.compare(0, section.size(), section) != 0) return false;
  return has_word(what, k.substr(section.size()), close);
}
}  // namespace

std::string attribute_error(const std::string& what, const std::string& path, const std::vector<std::string>& overrides) {
  const auto open = what.find("key '");
  const auto close = open == std::string::npos ? open : what.find('\'', open + 5);
  if (path.empty() || close == std::string::npos || what.rfind(path, 0) == 0) return what;
  const std::string key = what.substr(open + 5, close - open - 5);
  for (const auto& o : overrides) {
    const std::string k = o.substr(0, o.find('='));
    // the override set this key, a section or list around it, or a key inside it
    if (k == key || key.rfind(k + ".", 0) == 0 || key.rfind(k + "[", 0) == 0 || k.rfind(key + ".", 0) == 0) return what;
    // or the other key of a constraint on it ("obstacles_max: expected >= obstacles_min")
    if (constraint_names(what, close, key, k)) return what;
  }
  return path + ": " + what;
}

void apply_override(YAML::Node& root, const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw ConfigError("override '" + assignment + "': expected KEY=VALUE, e.g. sim.episodes=50");
  const std::string key = assignment.substr(0, eq);
  const std::string value = assignment.substr(eq + 1);
  if (key.find('\\') != std::string::npos)  // no escapes: a nested key is its sections joined by dots
    throw ConfigError("override '" + clip_value(assignment) + "': a '\\' in the key (write nested keys as a.b.c)");
  std::vector<std::string> parts;
  std::stringstream ss(key);
  for (std::string p; std::getline(ss, p, '.');) {
    if (p.empty()) throw ConfigError("override '" + assignment + "': empty component in key '" + key + "'");
    parts.push_back(p);
  }
  YAML::Node parsed;
  try {
    parsed = YAML::Load(value);
  } catch (const YAML::Exception& e) {
    throw ConfigError("override '" + assignment + "': value is not valid YAML: " + e.msg);
  }
  refuse_bad_keys(parsed, "override '" + assignment + "'", key + ".");
  // Walk with explicit copies: yaml-cpp nodes are handles, assignment through
  // operator[] on a temporary would rebind instead of writing into the tree.
  std::vector<YAML::Node> chain{root};
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    YAML::Node cur = chain.back();
    YAML::Node next = cur[parts[i]];
    if (!next.IsDefined() || next.IsNull()) {
      cur[parts[i]] = YAML::Node(YAML::NodeType::Map);
      next = cur[parts[i]];
    } else if (!next.IsMap()) {
      throw ConfigError("override '" + assignment + "': '" + parts[i] + "' is not a section");
    }
    chain.push_back(next);
  }
  chain.back()[parts.back()] = parsed;
}

std::string format_number(double v) {
  char buf[64];
  for (int prec = 6; prec <= 17; ++prec) {
    std::snprintf(buf, sizeof buf, "%.*g", prec, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

// ---------------------------------------------------------------------------
Reader::Reader(YAML::Node node, std::string prefix) : node_(node), prefix_(std::move(prefix)) {
  if (node_.IsDefined() && !node_.IsNull() && !node_.IsMap()) {
    const std::string where = prefix_.empty() ? std::string("<root>") : prefix_.substr(0, prefix_.size() - 1);
    throw ConfigError("config key '" + where + "': expected a mapping of keys, got a " +
                      (node_.IsSequence() ? "list" : "scalar"));
  }
}

YAML::Node Reader::child(const char* key) {
  if (!node_.IsDefined() || !node_.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
  const YAML::Node& cn = node_;  // const access: a missing key stays undefined
  return cn[key];
}

void Reader::fail(const char* key, const std::string& expected, const std::string& got) {
  throw ConfigError("config key '" + prefix_ + key + "': expected " + expected + ", got '" + clip_value(got) + "'");
}

std::string Reader::scalar(const char* key, const YAML::Node& n, const std::string& expected) {
  if (n.IsScalar()) return n.Scalar();
  fail(key, expected, n.IsSequence() ? "a list" : n.IsMap() ? "a mapping" : "null");
}

static bool parse_double(const std::string& s, double& out) {
  // decimal (or .inf / .nan words, which the range check then refuses); not hexadecimal
  if (s.empty() || s.find_first_of("xXpP") != std::string::npos) return false;
  const char* b = s.c_str();
  char* e = nullptr;
  errno = 0;
  out = std::strtod(b, &e);
  return e == b + s.size() && errno == 0;
}
static bool parse_int(const std::string& s, int64_t& out) {
  if (s.empty()) return false;
  const char* b = s.c_str();
  char* e = nullptr;
  errno = 0;
  long long v = std::strtoll(b, &e, 10);
  if (e != b + s.size() || errno != 0) return false;
  out = v;
  return true;
}

void Reader::operator()(const char* key, double& v, double lo, double hi, const char* doc) {
  visited_.insert(key);
  YAML::Node n = child(key);
  const std::string expected = "a number in [" + format_number(lo) + ", " + format_number(hi) + "]";
  if (n.IsDefined()) {
    const std::string s = scalar(key, n, expected);
    double x;
    if (!parse_double(s, x) || !std::isfinite(x)) fail(key, expected, s);
    v = x;
  }
  if (!(v >= lo && v <= hi)) fail(key, expected, format_number(v));
}

void Reader::operator()(const char* key, int64_t& v, int64_t lo, int64_t hi, const char* doc) {
  visited_.insert(key);
  YAML::Node n = child(key);
  const std::string expected = "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  if (n.IsDefined()) {
    const std::string s = scalar(key, n, expected);
    int64_t x;
    if (!parse_int(s, x)) fail(key, expected, s);
    v = x;
  }
  if (v < lo || v > hi) fail(key, expected, std::to_string(v));
}

void Reader::operator()(const char* key, int& v, int lo, int hi, const char* doc) {
  int64_t x = v;
  (*this)(key, x, static_cast<int64_t>(lo), static_cast<int64_t>(hi), doc);
  v = static_cast<int>(x);
}

void Reader::operator()(const char* key, bool& v, const char* doc) {
  visited_.insert(key);
  YAML::Node n = child(key);
  if (!n.IsDefined()) return;
  const std::string s = scalar(key, n, "true or false");
  if (s == "true" || s == "True" || s == "yes" || s == "on") v = true;
  else if (s == "false" || s == "False" || s == "no" || s == "off") v = false;
  else fail(key, "true or false", s);
}

void Reader::operator()(const char* key, std::string& v, const char* doc) {
  visited_.insert(key);
  YAML::Node n = child(key);
  if (!n.IsDefined()) return;
  v = scalar(key, n, "a string");
}

void Reader::choice(const char* key, std::string& v, std::initializer_list<const char*> choices,
                    const char* doc) {
  (*this)(key, v, doc);
  std::string list;
  for (const char* c : choices) {
    if (v == c) return;
    list += (list.empty() ? "" : "|") + std::string(c);
  }
  fail(key, "one of " + list, v);
}

void Reader::choice(const char* key, std::string& v, const std::vector<std::string>& choices, const char* doc) {
  (*this)(key, v, doc);
  std::string list;
  for (const auto& c : choices) {
    if (v == c) return;
    list += (list.empty() ? "" : "|") + c;
  }
  fail(key, "one of " + list, v);
}

void Reader::range(const char* key, std::array<double, 2>& v, double lo, double hi, const char* doc) {
  visited_.insert(key);
  YAML::Node n = child(key);
  const std::string expected = "a list [min, max] with " + format_number(lo) + " <= min <= max <= " +
                               format_number(hi);
  if (n.IsDefined()) {
    if (!n.IsSequence() || n.size() != 2) {
      fail(key, expected, n.IsScalar() ? n.Scalar() : n.IsSequence() ? "a list of " + std::to_string(n.size()) : "a mapping");
    }
    for (size_t i = 0; i < 2; ++i) {
      const std::string s = scalar(key, n[i], expected);
      if (!parse_double(s, v[i]) || !std::isfinite(v[i])) fail(key, expected, s);
    }
  }
  if (!(v[0] >= lo && v[0] <= v[1] && v[1] <= hi))
    fail(key, expected, "[" + format_number(v[0]) + ", " + format_number(v[1]) + "]");
}

void Reader::list(const char* key, std::vector<std::string>& v, std::initializer_list<const char*> choices,
                  const char* doc) {
  visited_.insert(key);
  YAML::Node n = child(key);
  std::string allowed;
  for (const char* c : choices) allowed += (allowed.empty() ? "" : "|") + std::string(c);
  const std::string expected = choices.size() ? "a list of " + allowed : "a list of names";
  if (n.IsDefined()) {
    if (!n.IsSequence()) fail(key, expected, n.IsScalar() ? n.Scalar() : "a mapping");
    v.clear();
    for (size_t i = 0; i < n.size(); ++i) v.push_back(scalar(key, n[i], expected));
  }
  for (const auto& x : v) {
    bool ok = choices.size() == 0 ? !x.empty() : false;
    for (const char* c : choices) ok |= x == c;
    if (!ok) fail(key, expected, x);
  }
}

void Reader::ints(const char* key, std::vector<int64_t>& v, int64_t lo, int64_t hi, const char* doc) {
  visited_.insert(key);
  YAML::Node n = child(key);
  const std::string expected = "a list of integers in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  if (n.IsDefined()) {
    if (!n.IsSequence()) fail(key, expected, n.IsScalar() ? n.Scalar() : "a mapping");
    v.clear();
    for (size_t i = 0; i < n.size(); ++i) {
      const std::string s = scalar(key, n[i], expected);
      int64_t x;
      if (!parse_int(s, x)) fail(key, expected, s);
      v.push_back(x);
    }
  }
  for (int64_t x : v)
    if (x < lo || x > hi) fail(key, expected, std::to_string(x));
}

void Reader::vec3(const char* key, std::array<double, 3>& v, double lo, double hi, const char* doc) {
  visited_.insert(key);
  YAML::Node n = child(key);
  const std::string expected = "a list [x, y, z] of numbers in [" + format_number(lo) + ", " + format_number(hi) + "]";
  if (n.IsDefined()) {
    if (!n.IsSequence() || n.size() != 3) fail(key, expected, n.IsScalar() ? n.Scalar() : "a list or mapping of another size");
    for (size_t i = 0; i < 3; ++i) {
      const std::string s = scalar(key, n[i], expected);
      if (!parse_double(s, v[i]) || !std::isfinite(v[i])) fail(key, expected, s);
    }
  }
  for (double x : v)
    if (!(x >= lo && x <= hi)) fail(key, expected, format_number(x));
}

void Reader::retired(const char* key, const char* instead) {
  if (child(key).IsDefined())
    throw ConfigError("config key '" + prefix_ + key + "' no longer exists: " + instead);
}

void Reader::require(bool ok, const char* key, const std::string& expected) {
  if (!ok) throw ConfigError("config key '" + prefix_ + key + "': expected " + expected);
}

void Reader::finish() {
  if (!node_.IsDefined() || !node_.IsMap()) return;
  for (const auto& kv : node_) {
    const std::string k = kv.first.as<std::string>();
    if (visited_.count(k)) continue;
    std::string known;
    for (const auto& s : visited_) known += (known.empty() ? "" : ", ") + s;
    throw ConfigError("unknown config key '" + prefix_ + clip_value(k) + "' (expected one of: " + known + ")");
  }
}

// ---------------------------------------------------------------------------
Writer::Writer() { out_ << YAML::BeginMap; }

void Writer::emit(const char* key, const std::string& plain, const char* doc) {
  out_ << YAML::Key << key << YAML::Value << plain;
  if (doc && *doc) out_ << YAML::Comment(doc);
}
void Writer::operator()(const char* key, double& v, double, double, const char* doc) {
  emit(key, format_number(v), doc);
}
void Writer::operator()(const char* key, int64_t& v, int64_t, int64_t, const char* doc) {
  emit(key, std::to_string(v), doc);
}
void Writer::operator()(const char* key, int& v, int, int, const char* doc) {
  emit(key, std::to_string(v), doc);
}
void Writer::operator()(const char* key, bool& v, const char* doc) { emit(key, v ? "true" : "false", doc); }
void Writer::operator()(const char* key, std::string& v, const char* doc) {
  out_ << YAML::Key << key << YAML::Value << YAML::DoubleQuoted << v;
  if (doc && *doc) out_ << YAML::Comment(doc);
}
void Writer::choice(const char* key, std::string& v, std::initializer_list<const char*>, const char* doc) {
  emit(key, v, doc);
}
void Writer::choice(const char* key, std::string& v, const std::vector<std::string>&, const char* doc) { emit(key, v, doc); }
void Writer::range(const char* key, std::array<double, 2>& v, double, double, const char* doc) {
  out_ << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginSeq << format_number(v[0])
       << format_number(v[1]) << YAML::EndSeq;
  if (doc && *doc) out_ << YAML::Comment(doc);
}
void Writer::list(const char* key, std::vector<std::string>& v, std::initializer_list<const char*>, const char* doc) {
  out_ << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (const auto& x : v) out_ << x;
  out_ << YAML::EndSeq;
  if (doc && *doc) out_ << YAML::Comment(doc);
}
void Writer::ints(const char* key, std::vector<int64_t>& v, int64_t, int64_t, const char* doc) {
  out_ << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (auto x : v) out_ << x;
  out_ << YAML::EndSeq;
  if (doc && *doc) out_ << YAML::Comment(doc);
}
void Writer::vec3(const char* key, std::array<double, 3>& v, double, double, const char* doc) {
  out_ << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginSeq << format_number(v[0]) << format_number(v[1])
       << format_number(v[2]) << YAML::EndSeq;
  if (doc && *doc) out_ << YAML::Comment(doc);
}
std::string Writer::str() {
  out_ << YAML::EndMap;
  return std::string(out_.c_str()) + "\n";
}

}  // namespace teleintent::config
