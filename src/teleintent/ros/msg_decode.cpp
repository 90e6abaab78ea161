#include "teleintent/ros/msg_decode.h"

#include <cstring>
#include <functional>
#include <sstream>

namespace teleintent::ros1 {

namespace {

// An array length or index: decimal digits only, at most 2^24 (no ROS message
// of a hand tracker comes near; a larger one is a damaged or hostile
// definition). std::stoi would accept "-3" or " 7x" and throw
// std::invalid_argument or std::out_of_range on others (found by fuzz_ros_decode).
int parse_count(const std::string& digits, const std::string& what) {
  constexpr int kMax = 1 << 24;
  if (digits.empty() || digits.size() > 8 || digits.find_first_not_of("0123456789") != std::string::npos)
    throw DecodeError(what + ": expected a count of 0 to " + std::to_string(kMax) + ", got '" + digits + "'");
  const int v = std::stoi(digits);
  if (v > kMax) throw DecodeError(what + ": expected a count of 0 to " + std::to_string(kMax) + ", got '" + digits + "'");
  return v;
}

// The largest fixed message size accepted: 2^32 bytes, more than a ROS 1
// message (its length is a uint32) can hold. It bounds the products of
// nested array counts (each up to 2^24) that the decoder adds to positions.
constexpr int64_t kMaxFixedSize = int64_t{1} << 32;

// Size of a primitive in bytes; 0 for string; -1 when `t` is not a primitive.
int primitive_size(const std::string& t) {
  if (t == "bool" || t == "int8" || t == "uint8" || t == "byte" || t == "char") return 1;
  if (t == "int16" || t == "uint16") return 2;
  if (t == "int32" || t == "uint32" || t == "float32") return 4;
  if (t == "int64" || t == "uint64" || t == "float64" || t == "time" || t == "duration") return 8;
  if (t == "string") return 0;
  return -1;
}

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r");
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(" \t\r") - a + 1);
}

std::string package_of(const std::string& type) {
  const auto slash = type.find('/');
  return slash == std::string::npos ? "" : type.substr(0, slash);
}

std::string short_name(const std::string& type) {
  const auto slash = type.find('/');
  return slash == std::string::npos ? type : type.substr(slash + 1);
}

template <class T>
T load(const uint8_t* d, size_t size, size_t pos) {
  if (pos + sizeof(T) > size)
    throw DecodeError("message too short: needs " + std::to_string(pos + sizeof(T)) + " bytes, has " + std::to_string(size));
  T v;
  std::memcpy(&v, d + pos, sizeof(T));  // ROS 1 serializes little-endian, as x86 and ARM run
  return v;
}

double primitive_value(const std::string& t, const uint8_t* d, size_t size, size_t pos) {
  if (t == "float64") return load<double>(d, size, pos);
  if (t == "float32") return load<float>(d, size, pos);
  if (t == "int8") return load<int8_t>(d, size, pos);
  if (t == "uint8" || t == "byte" || t == "char" || t == "bool") return load<uint8_t>(d, size, pos);
  if (t == "int16") return load<int16_t>(d, size, pos);
  if (t == "uint16") return load<uint16_t>(d, size, pos);
  if (t == "int32") return load<int32_t>(d, size, pos);
  if (t == "uint32") return load<uint32_t>(d, size, pos);
  if (t == "int64") return double(load<int64_t>(d, size, pos));
  if (t == "uint64") return double(load<uint64_t>(d, size, pos));
  if (t == "time") return load<uint32_t>(d, size, pos) + 1e-9 * load<uint32_t>(d, size, pos + 4);
  if (t == "duration") return load<int32_t>(d, size, pos) + 1e-9 * load<int32_t>(d, size, pos + 4);
  throw DecodeError("type " + t + " is not numeric");
}

// pos += bytes, refused when that would pass the message's end: counts and
// element sizes come from the data and the definition, and their product must
// not wrap pos around to pass the bounds check of load().
void advance(size_t& pos, uint64_t bytes, size_t size) {
  if (pos > size || bytes > size - pos)
    throw DecodeError("message too short: a field of " + std::to_string(bytes) + " bytes at byte " + std::to_string(pos) +
                      " runs past its " + std::to_string(size));
  pos += size_t(bytes);
}

bool numeric(const MsgField& f) { return f.msg == nullptr && f.prim_size > 0; }

uint32_t array_length(const MsgField& f, const uint8_t* d, size_t size, size_t& pos) {
  if (f.array >= 0) return uint32_t(f.array);
  const uint32_t n = load<uint32_t>(d, size, pos);
  pos += 4;
  return n;
}

void skip_message(const MsgType& t, const uint8_t* d, size_t size, size_t& pos);

void skip_element(const MsgField& f, const uint8_t* d, size_t size, size_t& pos) {
  if (f.msg) return skip_message(*f.msg, d, size, pos);
  if (f.prim_size == 0) advance(pos, 4 + uint64_t(load<uint32_t>(d, size, pos)), size);
  else advance(pos, uint64_t(f.prim_size), size);
}

int64_t element_fixed_size(const MsgField& f) {
  if (f.msg) return f.msg->fixed_size;
  return f.prim_size > 0 ? f.prim_size : -1;
}

void skip_field(const MsgField& f, const uint8_t* d, size_t size, size_t& pos) {
  if (f.array == -2) return skip_element(f, d, size, pos);
  const uint32_t n = array_length(f, d, size, pos);
  const int64_t es = element_fixed_size(f);
  if (es >= 0) {
    advance(pos, uint64_t(es) * n, size);  // es <= kMaxFixedSize = 2^32, n < 2^32: no wrap
    return;
  }
  for (uint32_t i = 0; i < n; ++i) skip_element(f, d, size, pos);
}

void skip_message(const MsgType& t, const uint8_t* d, size_t size, size_t& pos) {
  if (t.fixed_size >= 0) {
    advance(pos, uint64_t(t.fixed_size), size);
    return;
  }
  for (const auto& f : t.fields) skip_field(f, d, size, pos);
}

std::string field_list(const MsgType& t) {
  std::string s;
  for (const auto& f : t.fields) s += (s.empty() ? "" : ", ") + f.name;
  return s;
}

}  // namespace

MsgSchema::MsgSchema(const std::string& datatype, const std::string& definition) : root_(datatype) {
  // Split into sections: the root's, then "MSG: pkg/Type" blocks after ==== lines.
  std::map<std::string, std::vector<std::string>> text;
  std::string current = datatype;
  std::istringstream in(definition);
  std::string line;
  while (std::getline(in, line)) {
    const std::string l = trim(line);
    if (l.rfind("====", 0) == 0) continue;
    if (l.rfind("MSG:", 0) == 0) {
      current = trim(l.substr(4));
      text[current];
      continue;
    }
    text[current].push_back(l);
  }
  text[datatype];
  std::function<const MsgType*(const std::string&)> build = [&](const std::string& name) -> const MsgType* {
    if (auto it = types_.find(name); it != types_.end()) {
      if (!it->second) throw DecodeError("message type " + name + " includes itself");
      return it->second.get();
    }
    types_[name] = nullptr;  // in progress
    auto t = std::make_unique<MsgType>();
    t->name = name;
    for (const auto& raw : text.at(name)) {
      std::string l = raw;
      if (l.empty() || l[0] == '#') continue;
      std::istringstream ls(l);
      std::string type, fname;
      ls >> type;
      std::string rest;
      std::getline(ls, rest);
      const auto eq = rest.find('='), hash = rest.find('#');
      if (eq != std::string::npos && (hash == std::string::npos || eq < hash)) continue;  // a constant
      if (hash != std::string::npos) rest = rest.substr(0, hash);
      fname = trim(rest);
      if (fname.empty() || fname.find_first_of(" \t") != std::string::npos)
        throw DecodeError("message type " + name + ": cannot parse the definition line '" + l + "'");
      MsgField f;
      f.name = fname;
      if (const auto br = type.find('['); br != std::string::npos) {
        const std::string n = type.substr(br + 1, type.size() - br - 2);
        if (type.back() != ']') throw DecodeError("message type " + name + ": bad array type '" + type + "'");
        f.array = n.empty() ? -1 : parse_count(n, "message type " + name + ": array type '" + type + "'");
        type = type.substr(0, br);
      }
      f.prim_size = primitive_size(type);
      if (f.prim_size < 0) {
        std::string full = type;
        if (type == "Header") full = "std_msgs/Header";
        else if (type.find('/') == std::string::npos) {
          full = package_of(name) + "/" + type;
          if (!text.count(full))
            for (const auto& [k, v] : text)
              if (short_name(k) == type) full = k;
        }
        if (!text.count(full))
          throw DecodeError("message type " + name + ": field '" + fname + "' has type " + type +
                            ", whose definition the message does not carry");
        f.msg = build(full);
      }
      f.type = f.msg ? f.msg->name : type;
      t->fields.push_back(std::move(f));
    }
    int64_t fixed = 0;
    for (const auto& f : t->fields) {
      const int64_t es = element_fixed_size(f);
      if (es < 0 || f.array == -1) {
        fixed = -1;
        break;
      }
      const int64_t count = f.array >= 0 ? f.array : 1;
      if (es > 0 && count > (kMaxFixedSize - fixed) / es)
        throw DecodeError("message type " + name + ": a fixed size of more than 2^32 bytes (field '" + f.name +
                          "'; a damaged or hostile definition)");
      fixed += es * count;
    }
    t->fixed_size = fixed;
    const MsgType* p = t.get();
    types_[name] = std::move(t);
    return p;
  };
  build(datatype);
}

FieldReader::FieldReader(const MsgSchema& schema, const std::string& path) {
  const MsgType* t = &schema.root();
  const MsgField* leaf = nullptr;
  int leaf_index = -1;
  std::string seen = schema.datatype();
  if (trim(path).empty()) {
    root_leaf_ = t;
  } else {
    std::istringstream in(path);
    std::string part;
    while (std::getline(in, part, '.')) {
      if (!t)
        throw DecodeError(schema.datatype() + ": field path '" + path + "': " + seen + " is a " + leaf->type +
                          ", which has no fields");
      int index = -1;
      std::string name = part;
      if (const auto br = part.find('['); br != std::string::npos) {
        if (part.back() != ']') throw DecodeError(schema.datatype() + ": field path '" + path + "': bad index in '" + part + "'");
        index = parse_count(part.substr(br + 1, part.size() - br - 2),
                            schema.datatype() + ": field path '" + path + "': index in '" + part + "'");
        name = part.substr(0, br);
      }
      int fi = -1;
      for (size_t i = 0; i < t->fields.size(); ++i)
        if (t->fields[i].name == name) fi = int(i);
      if (fi < 0)
        throw DecodeError(schema.datatype() + ": field path '" + path + "': " + t->name + " has no field '" + name +
                          "' (it has: " + field_list(*t) + ")");
      const MsgField& f = t->fields[size_t(fi)];
      if (index >= 0 && f.array == -2)
        throw DecodeError(schema.datatype() + ": field path '" + path + "': '" + name + "' is not an array");
      if (index >= 0 && f.array >= 0 && index >= f.array)
        throw DecodeError(schema.datatype() + ": field path '" + path + "': index " + std::to_string(index) + " past '" +
                          name + "[" + std::to_string(f.array) + "]'");
      steps_.push_back({t, fi, index});
      seen += "." + part;
      leaf = &f;
      leaf_index = index;
      t = (f.array == -2 || index >= 0) ? f.msg : nullptr;
      if (f.array != -2 && index < 0) t = nullptr;  // a whole array: must be the leaf
    }
  }
  // What the leaf gives.
  const MsgType* leaf_msg = root_leaf_ ? root_leaf_ : (leaf && leaf->msg && (leaf->array == -2 || leaf_index >= 0)) ? leaf->msg : nullptr;
  if (leaf_msg) {
    for (const auto& f : leaf_msg->fields)
      if (!numeric(f) || f.array != -2)
        throw DecodeError(schema.datatype() + ": field path '" + path + "': leaf " + leaf_msg->name +
                          " is not a message of numbers only (field '" + f.name + "' is " + f.type +
                          (f.array != -2 ? "[]" : "") + "); name one of its fields");
    count_ = int(leaf_msg->fields.size());
    leaf_type_ = leaf_msg->name;
  } else {
    if (!numeric(*leaf))
      throw DecodeError(schema.datatype() + ": field path '" + path + "': '" + leaf->name + "' is " + leaf->type +
                        (leaf->array != -2 ? "[]" : "") + ", not a number");
    count_ = (leaf->array == -2 || leaf_index >= 0) ? 1 : leaf->array;
    leaf_type_ = leaf->type + (leaf->array != -2 && leaf_index < 0 ? "[]" : "");
  }
}

void FieldReader::read(const uint8_t* d, size_t size, std::vector<double>& out) const {
  out.clear();
  size_t pos = 0;
  const MsgType* leaf_msg = root_leaf_;
  const MsgField* leaf = nullptr;
  for (size_t s = 0; s < steps_.size(); ++s) {
    const Step& st = steps_[s];
    for (int i = 0; i < st.field; ++i) skip_field(st.type->fields[size_t(i)], d, size, pos);
    const MsgField& f = st.type->fields[size_t(st.field)];
    leaf = &f;
    leaf_msg = nullptr;
    if (st.index >= 0) {
      const uint32_t n = array_length(f, d, size, pos);
      if (uint32_t(st.index) >= n)
        throw DecodeError("field '" + f.name + "' has " + std::to_string(n) + " elements, index " + std::to_string(st.index) +
                          " asked for");
      const int64_t es = element_fixed_size(f);
      if (es >= 0) advance(pos, uint64_t(es) * uint64_t(st.index), size);
      else
        for (int i = 0; i < st.index; ++i) skip_element(f, d, size, pos);
      if (f.msg) leaf_msg = f.msg;
    } else if (f.array == -2 && f.msg) {
      leaf_msg = f.msg;
    }
  }
  if (leaf_msg) {
    for (const auto& f : leaf_msg->fields) {
      out.push_back(primitive_value(f.type, d, size, pos));
      pos += size_t(f.prim_size);
    }
    return;
  }
  const bool whole_array = leaf->array != -2 && steps_.back().index < 0;
  const uint32_t n = whole_array ? array_length(*leaf, d, size, pos) : 1;
  for (uint32_t i = 0; i < n; ++i) {
    out.push_back(primitive_value(leaf->type, d, size, pos));
    pos += size_t(leaf->prim_size);
  }
}

bool has_header_stamp(const MsgSchema& schema) {
  const auto& f = schema.root().fields;
  return !f.empty() && f[0].name == "header" && f[0].type == "std_msgs/Header" && f[0].array == -2;
}

}  // namespace teleintent::ros1
