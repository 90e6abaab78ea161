#include "teleintent/data/h5_store.h"

#include <H5Cpp.h>
#include <fcntl.h>
#include <zlib.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <new>
#include <set>
#include <sstream>
#include <stdexcept>

#include "teleintent/core/error.h"
#include "teleintent/core/parallel.h"
#include "teleintent/core/signals.h"
#include "teleintent/data/episode_codec.h"
#include "teleintent/data/isolated_read.h"

namespace fs = std::filesystem;

namespace teleintent::data {

namespace {

constexpr const char* kHdf5 = "the HDF5 library";  // for the isolated reader's messages
// A dataset's shape read from a damaged file (2^40 split names, say) asks
// for more memory than there is: std::bad_alloc, or std::length_error past a
// vector's max_size, which named neither the file nor the cause.
constexpr const char* kTooLarge =
    "a dataset's size in the file is beyond this machine's memory (a damaged shape, or data larger than memory)";

// HDF5 prints its own error stacks to stderr by default; our messages replace them.
struct SilenceHdf5 {
  SilenceHdf5() { H5::Exception::dontPrint(); }
} silence_hdf5;

std::string class_name(H5T_class_t c) {
  switch (c) {
    case H5T_INTEGER: return "integer";
    case H5T_FLOAT: return "float";
    case H5T_STRING: return "string";
    case H5T_COMPOUND: return "compound";
    case H5T_ENUM: return "enum";
    case H5T_ARRAY: return "array";
    case H5T_VLEN: return "vlen";
    default: return "other";
  }
}

std::string dims_str(const std::vector<hsize_t>& d) {
  std::string s = "(";
  for (size_t i = 0; i < d.size(); ++i) s += (i ? ", " : "") + std::to_string(d[i]);
  if (d.size() == 1) s += ",";
  return s + ")";
}

// Whether every component of a relative path exists below `loc`. A link that
// cannot be checked (a component that is not a group) or that points to
// nothing (a dangling soft or external link) is an error naming `where`,
// not an absent optional dataset.
bool path_exists(hid_t loc, const std::string& path, const std::string& where) {
  size_t pos = 0;
  while (true) {
    const size_t slash = path.find('/', pos);
    const std::string cur = path.substr(0, slash);
    const htri_t link = H5Lexists(loc, cur.c_str(), H5P_DEFAULT);
    if (link < 0) throw DataError(where + ": '" + cur + "': cannot follow the path (a component is not a group)");
    if (link == 0) return false;
    const htri_t object = H5Oexists_by_name(loc, cur.c_str(), H5P_DEFAULT);
    if (object <= 0) throw DataError(where + ": '" + cur + "': a link that points to nothing (dangling soft or external link)");
    if (slash == std::string::npos) return true;
    pos = slash + 1;
  }
}

[[noreturn]] void fail_ds(const std::string& where, const std::string& path, const std::string& msg) {
  throw DataError(where + ": dataset '" + path + "': " + msg);
}
[[noreturn]] void fail_attr(const std::string& where, const std::string& name, const std::string& msg) {
  throw DataError(where + ": attribute '" + name + "': " + msg);
}

struct Opened {
  H5::DataSet ds;
  std::vector<hsize_t> dims;
  H5T_class_t cls;
};

Opened open_ds(const H5::Group& g, const std::string& path, const std::string& where) {
  if (!path_exists(g.getId(), path, where)) fail_ds(where, path, "missing dataset");
  try {
    if (g.childObjType(path) != H5O_TYPE_DATASET) fail_ds(where, path, "expected a dataset, found a group");
    Opened o{g.openDataSet(path), {}, H5T_NO_CLASS};
    o.cls = o.ds.getTypeClass();
    H5::DataSpace sp = o.ds.getSpace();
    const int rank = sp.getSimpleExtentNdims();
    o.dims.resize(rank);
    if (rank > 0) sp.getSimpleExtentDims(o.dims.data());
    return o;
  } catch (const H5::Exception& e) {
    fail_ds(where, path, "cannot open (" + e.getDetailMsg() + ")");
  }
}

// expected: dims with -1 as "any". dim 0 == T is reported as a length mismatch.
void check_shape(const Opened& o, const std::vector<int64_t>& expected, const std::string& where,
                 const std::string& path, bool first_is_T) {
  bool ok = o.dims.size() == expected.size();
  for (size_t i = 0; ok && i < expected.size(); ++i)
    if (expected[i] >= 0 && static_cast<int64_t>(o.dims[i]) != expected[i]) ok = false;
  if (ok) return;
  if (first_is_T && o.dims.size() == expected.size() && !o.dims.empty()) {
    bool rest_ok = true;
    for (size_t i = 1; i < expected.size(); ++i)
      if (expected[i] >= 0 && static_cast<int64_t>(o.dims[i]) != expected[i]) rest_ok = false;
    if (rest_ok)
      fail_ds(where, path, "length " + std::to_string(o.dims[0]) + " disagrees with num_samples " +
                               std::to_string(expected[0]));
  }
  std::string e = "(";
  for (size_t i = 0; i < expected.size(); ++i) {
    e += i ? ", " : "";
    e += expected[i] >= 0 ? std::to_string(expected[i]) : std::string("*");
  }
  if (expected.size() == 1) e += ",";
  e += ")";
  fail_ds(where, path, "expected shape " + e + ", got " + dims_str(o.dims));
}

// The element count of a shape; SIZE_MAX when the product overflows (a
// damaged or hostile shape: a wrapped count would size the buffer that
// libhdf5 then writes the whole selection into).
size_t count(const std::vector<hsize_t>& d) {
  for (auto x : d)
    if (x == 0) return 0;
  size_t n = 1;
  for (auto x : d) {
    if (n > SIZE_MAX / x) return SIZE_MAX;
    n *= size_t(x);
  }
  return n;
}

// The first filter of `ds`'s pipeline that this libhdf5 cannot apply (e.g. a
// plugin compressor such as Blosc or LZF), as "HDF5 filter ID (name)"; empty
// when every one is available.
std::string missing_filter(const H5::DataSet& ds) {
  const hid_t dcpl = H5Dget_create_plist(ds.getId());
  if (dcpl < 0) return "";
  std::string missing;
  const int n = H5Pget_nfilters(dcpl);
  for (int i = 0; i < n && missing.empty(); ++i) {
    unsigned flags = 0, config = 0;
    size_t nvalues = 0;
    char name[80] = {0};
    const H5Z_filter_t id = H5Pget_filter2(dcpl, static_cast<unsigned>(i), &flags, &nvalues, nullptr, sizeof name, name, &config);
    if (id >= 0 && H5Zfilter_avail(id) <= 0)
      missing = "HDF5 filter " + std::to_string(id) + (name[0] ? std::string(" (") + name + ")" : std::string());
  }
  H5Pclose(dcpl);
  return missing;
}

// This machine's physical memory in bytes (0: unknown).
size_t physical_memory() {
  static const size_t bytes = [] {
    const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
    return pages > 0 && page > 0 ? size_t(pages) * size_t(page) : size_t{0};
  }();
  return bytes;
}

// `v` sized to n elements for dataset `path`; a shape from a damaged file that
// asks for more than this machine's memory is an error naming the dataset and
// the shape, checked before allocating: an allocator need not throw (ASan's
// aborts, and overcommit may hand out what cannot be filled).
template <class V>
void size_for(V& v, size_t n, const Opened& o, const std::string& where, const std::string& path) {
  const std::string too_large = "its shape " + dims_str(o.dims) + " is beyond this machine's memory (a damaged shape?)";
  const size_t elem = sizeof(typename V::value_type), mem = physical_memory();
  if (mem > 0 && n > mem / elem) fail_ds(where, path, too_large);
  try {
    v.resize(n);
  } catch (const std::bad_alloc&) {
    fail_ds(where, path, too_large);
  } catch (const std::length_error&) {
    fail_ds(where, path, too_large);
  }
}

template <class T>
std::vector<T> read_as(const Opened& o, const H5::PredType& mem, const std::string& where, const std::string& path) {
  std::vector<T> out;
  size_for(out, count(o.dims), o, where, path);
  if (out.empty()) return out;
  try {
    o.ds.read(out.data(), mem);
  } catch (const H5::Exception& e) {
    if (const std::string f = missing_filter(o.ds); !f.empty())
      fail_ds(where, path, "compressed with " + f + ", which this libhdf5 lacks (rewrite the file with gzip or "
                           "no compression, e.g. h5repack -f GZIP=4)");
    fail_ds(where, path, "read failed, file truncated or corrupt? (" + e.getDetailMsg() + ")");
  }
  return out;
}

template <class T>
std::vector<T> read_float(const H5::Group& g, const std::string& path, const std::vector<int64_t>& shape,
                          const std::string& where, bool first_is_T) {
  Opened o = open_ds(g, path, where);
  if (o.cls != H5T_FLOAT) fail_ds(where, path, "expected float32 or float64, got " + class_name(o.cls));
  check_shape(o, shape, where, path, first_is_T);
  return read_as<T>(o, std::is_same<T, double>::value ? H5::PredType::NATIVE_DOUBLE : H5::PredType::NATIVE_FLOAT,
                    where, path);
}

std::vector<Vec3> read_vec3(const H5::Group& g, const std::string& path, int64_t T, const std::string& where) {
  auto flat = read_float<float>(g, path, {T, 3}, where, true);
  std::vector<Vec3> v(T);
  if (T > 0) std::memcpy(v.data(), flat.data(), flat.size() * sizeof(float));
  return v;
}

template <class T>
std::vector<T> read_int(const H5::Group& g, const std::string& path, const std::vector<int64_t>& shape,
                        const std::string& where, bool first_is_T, const H5::PredType& mem) {
  Opened o = open_ds(g, path, where);
  if (o.cls != H5T_INTEGER) fail_ds(where, path, "expected an integer type, got " + class_name(o.cls));
  check_shape(o, shape, where, path, first_is_T);
  return read_as<T>(o, mem, where, path);
}

int64_t read_int_scalar(const H5::Group& g, const std::string& path, const std::string& where) {
  Opened o = open_ds(g, path, where);
  if (o.cls != H5T_INTEGER) fail_ds(where, path, "expected an integer scalar, got " + class_name(o.cls));
  if (!(o.dims.empty() || (o.dims.size() == 1 && o.dims[0] == 1)))
    fail_ds(where, path, "expected a scalar (shape ()), got " + dims_str(o.dims));
  return read_as<int64_t>(o, H5::PredType::NATIVE_INT64, where, path)[0];
}

std::vector<Cylinder> read_cylinders(const H5::Group& g, const std::string& path, const std::string& where) {
  auto flat = read_float<float>(g, path, {-1, 5}, where, false);
  std::vector<Cylinder> c(flat.size() / 5);
  for (size_t i = 0; i < c.size(); ++i) c[i] = {flat[5 * i], flat[5 * i + 1], flat[5 * i + 2], flat[5 * i + 3], flat[5 * i + 4]};
  return c;
}

Vec3 read_fixed3(const H5::Group& g, const std::string& path, const std::string& where) {
  auto f = read_float<float>(g, path, {3}, where, false);
  return {f[0], f[1], f[2]};
}

// ---- attributes -------------------------------------------------------------
H5::Attribute open_attr(const H5::H5Object& o, const std::string& name, const std::string& where) {
  if (!o.attrExists(name)) fail_attr(where, name, "missing attribute");
  try {
    H5::Attribute a = o.openAttribute(name);
    if (a.getSpace().getSimpleExtentNpoints() != 1) fail_attr(where, name, "expected a single value");
    return a;
  } catch (const H5::Exception& e) {
    fail_attr(where, name, "cannot open (" + e.getDetailMsg() + ")");
  }
}

std::string read_str_attr(const H5::H5Object& o, const std::string& name, const std::string& where) {
  H5::Attribute a = open_attr(o, name, where);
  if (a.getTypeClass() != H5T_STRING) fail_attr(where, name, "expected a string, got " + class_name(a.getTypeClass()));
  try {
    H5::StrType t = a.getStrType();
    std::string s;
    if (t.isVariableStr()) {
      a.read(t, s);
    } else {
      std::vector<char> buf(t.getSize() + 1, '\0');
      a.read(t, buf.data());
      s.assign(buf.data());  // stops at the first NUL (null-padded fixed strings)
    }
    while (!s.empty() && (s.back() == '\0' || s.back() == ' ')) s.pop_back();
    return s;
  } catch (const H5::Exception& e) {
    fail_attr(where, name, "cannot read (" + e.getDetailMsg() + ")");
  }
}

int64_t read_int_attr(const H5::H5Object& o, const std::string& name, const std::string& where) {
  H5::Attribute a = open_attr(o, name, where);
  if (a.getTypeClass() != H5T_INTEGER) fail_attr(where, name, "expected an integer, got " + class_name(a.getTypeClass()));
  int64_t v = 0;
  a.read(H5::PredType::NATIVE_INT64, &v);
  return v;
}

double read_float_attr(const H5::H5Object& o, const std::string& name, const std::string& where) {
  H5::Attribute a = open_attr(o, name, where);
  const auto c = a.getTypeClass();
  if (c != H5T_FLOAT && c != H5T_INTEGER) fail_attr(where, name, "expected a number, got " + class_name(c));
  double v = 0;
  a.read(H5::PredType::NATIVE_DOUBLE, &v);
  return v;
}

std::vector<std::string> read_string_list(const H5::Group& g, const std::string& path, const std::string& where) {
  Opened o = open_ds(g, path, where);
  if (o.cls != H5T_STRING) fail_ds(where, path, "expected strings, got " + class_name(o.cls));
  if (o.dims.size() != 1) fail_ds(where, path, "expected shape (*,), got " + dims_str(o.dims));
  const size_t n = o.dims[0];
  std::vector<std::string> out;
  if (n == 0) return out;
  try {
    H5::StrType t = o.ds.getStrType();
    if (t.isVariableStr()) {
      std::vector<char*> buf;
      size_for(buf, n, o, where, path);
      o.ds.read(buf.data(), t);
      for (char* c : buf) out.emplace_back(c ? c : "");
      H5::DataSpace sp = o.ds.getSpace();
      H5Dvlen_reclaim(t.getId(), sp.getId(), H5P_DEFAULT, buf.data());
    } else {
      const size_t len = t.getSize();
      std::vector<char> buf;
      size_for(buf, len != 0 && n > SIZE_MAX / len ? SIZE_MAX : n * len, o, where, path);
      o.ds.read(buf.data(), t);
      for (size_t i = 0; i < n; ++i) {
        std::string s(buf.data() + i * len, len);
        s = s.substr(0, s.find('\0'));
        out.push_back(s);
      }
    }
  } catch (const H5::Exception& e) {
    fail_ds(where, path, "cannot read strings (" + e.getDetailMsg() + ")");
  }
  return out;
}

}  // namespace

// =============================================================================
struct EpisodeReader::Impl {
  explicit Impl(const std::string& path) : file(path, H5F_ACC_RDONLY) {}
  H5::H5File file;
};

EpisodeReader::~EpisodeReader() = default;
EpisodeReader::EpisodeReader(EpisodeReader&&) noexcept = default;

EpisodeReader::EpisodeReader(const std::string& path) : EpisodeReader(path, true) {}

EpisodeReader::EpisodeReader(const std::string& path, bool isolate) : path_(path) {
  if (isolate) read_in_child(path, kHdf5, [&](const auto&) { EpisodeReader check(path, false); });
  std::error_code ec;
  if (!fs::exists(path, ec))  // a symlink loop or a permission problem is not "no such file"
    throw IoError(path + (ec && ec != std::errc::no_such_file_or_directory ? ": cannot open: " + ec.message() : ": no such file"));
  if (!fs::is_regular_file(path, ec)) throw IoError(path + ": not a regular file");
  if (const auto why = read_problem(path); !why.empty())  // unreadable: not 'no HDF5 signature'
    throw IoError(path + ": cannot be read: " + why);
  if (fs::file_size(path, ec) == 0) throw DataError(path + ": empty file, expected an HDF5 episode file");
  const htri_t is = H5Fis_hdf5(path.c_str());
  if (is <= 0) throw DataError(path + ": not an HDF5 file (no HDF5 signature)");
  try {
    impl_ = std::make_unique<Impl>(path);
  } catch (const H5::Exception& e) {
    throw DataError(path + ": not a readable HDF5 file, truncated or corrupt (" + e.getDetailMsg() + ")");
  }
  try {
    H5::Group root = impl_->file.openGroup("/");
    info_.schema = read_str_attr(root, "schema", path);
    if (info_.schema != kSchemaName)
      fail_attr(path, "schema", "schema '" + info_.schema + "' is not " + kSchemaName);
    info_.version = read_int_attr(root, "schema_version", path);
    if (info_.version > kSchemaVersion)
      fail_attr(path, "schema_version", "schema_version " + std::to_string(info_.version) +
                                            " is newer than this reader supports (" + std::to_string(kSchemaVersion) + ")");
    if (info_.version < 1) fail_attr(path, "schema_version", "expected >= 1, got " + std::to_string(info_.version));
    info_.minor = root.attrExists("schema_minor") ? read_int_attr(root, "schema_minor", path) : 0;
    info_.scenario = parse_scenario(read_str_attr(root, "scenario", path), path);
    info_.rate_hz = read_float_attr(root, "rate_hz", path);
    if (!(info_.rate_hz > 0 && info_.rate_hz < 1e6))
      fail_attr(path, "rate_hz", "expected a positive rate, got " + std::to_string(info_.rate_hz));
    info_.generator = root.attrExists("generator") ? read_str_attr(root, "generator", path) : "";

    if (!path_exists(root.getId(), "episodes", path) || root.childObjType("episodes") != H5O_TYPE_GROUP)
      throw DataError(path + ": missing group '/episodes'");
    H5::Group eps = root.openGroup("episodes");
    const hsize_t n = eps.getNumObjs();
    for (hsize_t i = 0; i < n; ++i) {
      const std::string name = eps.getObjnameByIdx(i);
      if (eps.childObjType(name) == H5O_TYPE_GROUP) names_.push_back(name);  // other objects: ignored
    }
    if (names_.empty()) throw DataError(path + ": group '/episodes' holds no episodes");
    if (path_exists(root.getId(), "splits", path)) {
      H5::Group sp = root.openGroup("splits");
      if (path_exists(sp.getId(), "train", path + ": splits")) splits_.train = read_string_list(sp, "train", path + ": splits");
      if (path_exists(sp.getId(), "val", path + ": splits")) splits_.val = read_string_list(sp, "val", path + ": splits");
      if (path_exists(sp.getId(), "test", path + ": splits")) splits_.test = read_string_list(sp, "test", path + ": splits");
      validate_splits(splits_, names_, path);
    }
  } catch (const H5::Exception& e) {
    throw DataError(path + ": corrupt file structure (" + e.getDetailMsg() + ")");
  } catch (const std::bad_alloc&) {
    throw DataError(path + ": " + kTooLarge);
  } catch (const std::length_error&) {
    throw DataError(path + ": " + kTooLarge);
  }
}

Episode EpisodeReader::read(const std::string& name, bool with_images) const {
  const std::string where = path_ + ": episode '" + name + "'";
  Episode ep;
  ep.name = name;
  try {
    H5::Group g = impl_->file.openGroup("/episodes/" + name);
    const int64_t T = read_int_attr(g, "num_samples", where);
    if (T < 1) fail_attr(where, "num_samples", "expected >= 1, got " + std::to_string(T));
    ep.complete = read_int_attr(g, "complete", where) == 1;
    if (!ep.complete) throw DataError(where + ": episode is incomplete (complete=0): it was not fully written");
    ep.target = read_int_attr(g, "target", where);
    ep.group = read_str_attr(g, "group", where);
    if (g.attrExists("initial_target")) ep.initial_target = read_int_attr(g, "initial_target", where);
    if (g.attrExists("switch_step")) ep.switch_step = read_int_attr(g, "switch_step", where);
    if (g.attrExists("operator_style")) ep.operator_style = read_str_attr(g, "operator_style", where);

    ep.time = read_float<double>(g, "time", {T}, where, true);
    ep.hand_position = read_vec3(g, "hand/position", T, where);
    ep.hand_velocity = read_vec3(g, "hand/velocity", T, where);
    ep.hand_palm_normal = read_vec3(g, "hand/palm_normal", T, where);
    ep.hand_yaw = read_float<float>(g, "hand/yaw", {T}, where, true);
    ep.hand_grab = read_float<float>(g, "hand/grab", {T}, where, true);
    if (path_exists(g.getId(), "hand/tracked", where))
      ep.hand_tracked = read_int<uint8_t>(g, "hand/tracked", {T}, where, true, H5::PredType::NATIVE_UINT8);
    else
      ep.hand_tracked.assign(T, 1);
    ep.effector_position = read_vec3(g, "effector/position", T, where);
    ep.effector_yaw = read_float<float>(g, "effector/yaw", {T}, where, true);
    ep.scene.objects = read_cylinders(g, "scene/objects", where);
    ep.scene.obstacles = read_cylinders(g, "scene/obstacles", where);
    ep.scene.start = read_fixed3(g, "scene/start", where);
    ep.scene.goal = read_fixed3(g, "scene/goal", where);

    if (info_.scenario == Scenario::kPickPlace) {
      auto line = read_float<float>(g, "scene/line", {2, 3}, where, false);
      ep.scene.has_line = true;
      ep.scene.line = {Vec3{line[0], line[1], line[2]}, Vec3{line[3], line[4], line[5]}};
      derive_grab_labels(ep);
      if (path_exists(g.getId(), "label/grab_step", where)) {
        ep.grab_step = read_int_scalar(g, "label/grab_step", where);
        ep.labels_stored = true;
      }
      if (path_exists(g.getId(), "label/release_step", where))
        ep.release_step = read_int_scalar(g, "label/release_step", where);
    } else {
      derive_grab_labels(ep);
      auto& gd = ep.grasp;
      gd.grasp_type = read_str_attr(g, "grasp_type", where);
      Opened d = open_ds(g, "depth", where);
      if (d.cls != H5T_INTEGER) fail_ds(where, "depth", "expected uint16, got " + class_name(d.cls));
      check_shape(d, {T, -1, -1}, where, "depth", true);
      gd.height = static_cast<int64_t>(d.dims[1]);
      gd.width = static_cast<int64_t>(d.dims[2]);
      Opened m = open_ds(g, "mask", where);
      if (m.cls != H5T_INTEGER) fail_ds(where, "mask", "expected uint8, got " + class_name(m.cls));
      check_shape(m, {T, gd.height, gd.width}, where, "mask", true);
      gd.has_images = with_images;
      if (with_images) {
        gd.depth = read_as<uint16_t>(d, H5::PredType::NATIVE_UINT16, where, "depth");
        gd.mask = read_as<uint8_t>(m, H5::PredType::NATIVE_UINT8, where, "mask");
      }
      auto K = read_float<float>(g, "camera/K", {3, 3}, where, false);
      std::copy(K.begin(), K.end(), gd.K.begin());
      auto Tw = read_float<float>(g, "camera/T_world_cam", {4, 4}, where, false);
      std::copy(Tw.begin(), Tw.end(), gd.T_world_cam.begin());
      if (path_exists(g.getId(), "hand/direction", where)) gd.hand_direction = read_vec3(g, "hand/direction", T, where);
      gd.contact_point = read_fixed3(g, "label/contact_point", where);
      auto px = read_float<float>(g, "label/contact_pixel", {2}, where, false);
      gd.contact_pixel = {px[0], px[1]};
      gd.contact_palm_normal = read_fixed3(g, "label/palm_normal", where);
      gd.segment = read_int_scalar(g, "label/segment", where);
      gd.contact_step = read_int_scalar(g, "label/contact_step", where);
    }
  } catch (const H5::Exception& e) {
    throw DataError(where + ": corrupt episode (" + e.getDetailMsg() + ")");
  } catch (const std::bad_alloc&) {
    throw DataError(where + ": " + kTooLarge);
  } catch (const std::length_error&) {
    throw DataError(where + ": " + kTooLarge);
  }
  validate_episode(ep, info_.scenario, where);
  return ep;
}

std::vector<Episode> EpisodeReader::read_all(bool with_images) const {
  std::vector<Episode> out;
  out.reserve(names_.size());
  for (const auto& n : names_) out.push_back(read(n, with_images));
  return out;
}

// The child reads the file and hands back what it read (data/episode_codec.h),
// so the file is read once, in the child.
Dataset read_dataset(const std::string& path, bool with_images) {
  Dataset ds;
  bool have_header = false;
  const bool isolated = read_in_child(
      path, kHdf5,
      [&](const auto& send) {
        const EpisodeReader r(path, false);
        send(encode_header(r.info(), r.splits()));
        for (const auto& name : r.names()) send(encode_episode(r.read(name, with_images)));
      },
      [&](std::string&& part) {
        if (have_header) {
          ds.episodes.push_back(decode_episode(part));
        } else {
          decode_header(part, ds.info, ds.splits);
          have_header = true;
        }
      });
  if (isolated) return ds;
  EpisodeReader r(path, false);
  ds.info = r.info();
  ds.splits = r.splits();
  ds.episodes = r.read_all(with_images);
  return ds;
}

// =============================================================================
// Writer
namespace {

struct PList {
  hid_t id;
  explicit PList(hid_t cls) : id(H5Pcreate(cls)) {
    // Deterministic bytes: no creation/modification times in object headers.
    H5Pset_obj_track_times(id, false);
  }
  ~PList() { H5Pclose(id); }
};

std::atomic<bool> g_write_failed{false};

H5::Group create_group(hid_t loc, const std::string& name) {
  PList gcpl(H5P_GROUP_CREATE);
  hid_t g = H5Gcreate2(loc, name.c_str(), H5P_DEFAULT, gcpl.id, H5P_DEFAULT);
  if (g < 0) throw IoError("cannot create HDF5 group '" + name + "'");
  H5::Group out(g);
  H5Gclose(g);  // H5::Group(hid_t) took its own reference
  return out;
}

void attr_str(H5::H5Object& o, const char* name, const std::string& v) {
  H5::StrType t(H5::PredType::C_S1, H5T_VARIABLE);
  t.setCset(H5T_CSET_UTF8);
  H5::Attribute a = o.createAttribute(name, t, H5::DataSpace(H5S_SCALAR));
  a.write(t, v);
}
void attr_i64(H5::H5Object& o, const char* name, int64_t v) {
  H5::Attribute a = o.createAttribute(name, H5::PredType::STD_I64LE, H5::DataSpace(H5S_SCALAR));
  a.write(H5::PredType::NATIVE_INT64, &v);
}
void attr_f64(H5::H5Object& o, const char* name, double v) {
  H5::Attribute a = o.createAttribute(name, H5::PredType::IEEE_F64LE, H5::DataSpace(H5S_SCALAR));
  a.write(H5::PredType::NATIVE_DOUBLE, &v);
}

void write_ds(H5::Group& g, const std::string& name, const H5::PredType& file_t, const H5::PredType& mem_t,
              const std::vector<hsize_t>& dims, const void* data, int gzip = -1) {
  PList dcpl(H5P_DATASET_CREATE);
  bool empty = false;
  for (auto d : dims) empty |= d == 0;
  if (gzip >= 0 && !empty && dims.size() == 3) {
    hsize_t chunk[3] = {1, dims[1], dims[2]};
    H5Pset_chunk(dcpl.id, 3, chunk);
    H5Pset_deflate(dcpl.id, gzip);
  }
  H5::DataSpace sp = dims.empty() ? H5::DataSpace(H5S_SCALAR)
                                  : H5::DataSpace(static_cast<int>(dims.size()), dims.data());
  H5::DSetCreatPropList props(dcpl.id);
  H5::DataSet ds = g.createDataSet(name, file_t, sp, props);
  if (!empty) ds.write(data, mem_t);
  ds.close();  // throws when the data cannot reach the file (a full disk), unlike the destructor
}

// One (1, H, W) chunk per frame, deflated exactly as HDF5's gzip filter does
// (zlib compress2). Compressing here lets the chunks of many episodes be
// compressed in parallel; they are then written raw (H5Dwrite_chunk).
struct Frames {
  std::vector<std::vector<Bytef>> chunks;
  std::vector<uint32_t> index;  // frame -> chunk (identical consecutive frames share one)
};
// `elem` > 1 applies HDF5's byte-shuffle filter first (all first bytes, then all second bytes ...).
Frames compress_frames(const uint8_t* data, size_t frame_bytes, size_t n, int level, size_t elem) {
  Frames f;
  std::vector<uint8_t> shuffled(frame_bytes);
  for (size_t k = 0; k < n; ++k) {
    const uint8_t* frame = data + k * frame_bytes;
    if (k > 0 && std::memcmp(frame, frame - frame_bytes, frame_bytes) == 0) {
      f.index.push_back(f.index.back());
      continue;
    }
    const uint8_t* src = frame;
    if (elem > 1) {
      const size_t m = frame_bytes / elem;
      for (size_t b = 0; b < elem; ++b)
        for (size_t e = 0; e < m; ++e) shuffled[b * m + e] = frame[e * elem + b];
      src = shuffled.data();
    }
    uLongf len = compressBound(frame_bytes);
    std::vector<Bytef> out(len);
    if (compress2(out.data(), &len, src, frame_bytes, level) != Z_OK) throw IoError("zlib: compression failed");
    out.resize(len);
    f.chunks.push_back(std::move(out));
    f.index.push_back(static_cast<uint32_t>(f.chunks.size() - 1));
  }
  return f;
}

void write_frames(H5::Group& g, const std::string& name, const H5::PredType& file_t, hsize_t T, hsize_t H, hsize_t W,
                  const Frames& frames, int gzip, bool shuffle) {
  PList dcpl(H5P_DATASET_CREATE);
  hsize_t chunk[3] = {1, H, W};
  H5Pset_chunk(dcpl.id, 3, chunk);
  if (shuffle) H5Pset_shuffle(dcpl.id);
  H5Pset_deflate(dcpl.id, gzip);
  const hsize_t dims[3] = {T, H, W};
  H5::DSetCreatPropList props(dcpl.id);
  H5::DataSet ds = g.createDataSet(name, file_t, H5::DataSpace(3, dims), props);
  for (hsize_t k = 0; k < T; ++k) {
    const auto& c = frames.chunks[frames.index[k]];
    const hsize_t offset[3] = {k, 0, 0};
    if (H5Dwrite_chunk(ds.getId(), H5P_DEFAULT, 0, offset, c.size(), c.data()) < 0)
      throw IoError("cannot write a chunk of '" + name + "'");
  }
  ds.close();
}

void write_str_list(H5::Group& g, const std::string& name, const std::vector<std::string>& v) {
  H5::StrType t(H5::PredType::C_S1, H5T_VARIABLE);
  t.setCset(H5T_CSET_UTF8);
  hsize_t n = v.size();
  PList dcpl(H5P_DATASET_CREATE);
  H5::DSetCreatPropList props(dcpl.id);
  H5::DataSet ds = g.createDataSet(name, t, H5::DataSpace(1, &n), props);
  std::vector<const char*> ptrs;
  for (const auto& s : v) ptrs.push_back(s.c_str());
  if (n) ds.write(ptrs.data(), t);
  ds.close();
}

void write_cyl(H5::Group& g, const std::string& name, const std::vector<Cylinder>& c) {
  std::vector<float> flat;
  for (const auto& x : c) flat.insert(flat.end(), {x.x, x.y, x.z_base, x.radius, x.height});
  write_ds(g, name, H5::PredType::IEEE_F32LE, H5::PredType::NATIVE_FLOAT, {c.size(), 5}, flat.data());
}

struct EpisodeImages {
  Frames depth, mask;
};

void write_episode(H5::Group& eps, const Episode& ep, Scenario sc, const WriteOptions& opt, const EpisodeImages* img) {
  H5::Group g = create_group(eps.getId(), ep.name);
  const hsize_t T = ep.num_samples();
  attr_i64(g, "num_samples", static_cast<int64_t>(T));
  attr_i64(g, "target", ep.target);
  attr_str(g, "group", ep.group);
  attr_i64(g, "initial_target", ep.initial_target >= 0 ? ep.initial_target : ep.target);
  attr_i64(g, "switch_step", ep.switch_step);
  if (!ep.operator_style.empty()) attr_str(g, "operator_style", ep.operator_style);
  if (sc == Scenario::kGrasp) attr_str(g, "grasp_type", ep.grasp.grasp_type);
  const auto F32 = H5::PredType::IEEE_F32LE;
  const auto NF = H5::PredType::NATIVE_FLOAT;
  write_ds(g, "time", H5::PredType::IEEE_F64LE, H5::PredType::NATIVE_DOUBLE, {T}, ep.time.data());
  H5::Group hand = create_group(g.getId(), "hand");
  write_ds(hand, "position", F32, NF, {T, 3}, ep.hand_position.data());
  write_ds(hand, "velocity", F32, NF, {T, 3}, ep.hand_velocity.data());
  write_ds(hand, "palm_normal", F32, NF, {T, 3}, ep.hand_palm_normal.data());
  write_ds(hand, "yaw", F32, NF, {T}, ep.hand_yaw.data());
  write_ds(hand, "grab", F32, NF, {T}, ep.hand_grab.data());
  write_ds(hand, "tracked", H5::PredType::STD_U8LE, H5::PredType::NATIVE_UINT8, {T}, ep.hand_tracked.data());
  if (sc == Scenario::kGrasp && !ep.grasp.hand_direction.empty())
    write_ds(hand, "direction", F32, NF, {T, 3}, ep.grasp.hand_direction.data());
  H5::Group eff = create_group(g.getId(), "effector");
  write_ds(eff, "position", F32, NF, {T, 3}, ep.effector_position.data());
  write_ds(eff, "yaw", F32, NF, {T}, ep.effector_yaw.data());
  H5::Group scene = create_group(g.getId(), "scene");
  write_cyl(scene, "objects", ep.scene.objects);
  write_cyl(scene, "obstacles", ep.scene.obstacles);
  write_ds(scene, "start", F32, NF, {3}, ep.scene.start.data());
  write_ds(scene, "goal", F32, NF, {3}, ep.scene.goal.data());
  H5::Group label = create_group(g.getId(), "label");
  const auto I64 = H5::PredType::STD_I64LE;
  const auto NI = H5::PredType::NATIVE_INT64;
  if (sc == Scenario::kPickPlace) {
    write_ds(scene, "line", F32, NF, {2, 3}, ep.scene.line[0].data());
    write_ds(label, "grab_step", I64, NI, {}, &ep.grab_step);
    write_ds(label, "release_step", I64, NI, {}, &ep.release_step);
  } else {
    const auto& gd = ep.grasp;
    const hsize_t H = gd.height, W = gd.width;
    write_frames(g, "depth", H5::PredType::STD_U16LE, T, H, W, img->depth, opt.gzip_level, false);
    write_frames(g, "mask", H5::PredType::STD_U8LE, T, H, W, img->mask, opt.gzip_level, false);
    H5::Group cam = create_group(g.getId(), "camera");
    write_ds(cam, "K", F32, NF, {3, 3}, gd.K.data());
    write_ds(cam, "T_world_cam", F32, NF, {4, 4}, gd.T_world_cam.data());
    write_ds(label, "contact_point", F32, NF, {3}, gd.contact_point.data());
    write_ds(label, "contact_pixel", F32, NF, {2}, gd.contact_pixel.data());
    write_ds(label, "palm_normal", F32, NF, {3}, gd.contact_palm_normal.data());
    write_ds(label, "segment", I64, NI, {}, &gd.segment);
    write_ds(label, "contact_step", I64, NI, {}, &gd.contact_step);
  }
  // Written last: a reader treats an episode without complete=1 as unfinished.
  attr_i64(g, "complete", 1);
}

}  // namespace

void write_dataset(const std::string& path, const Dataset& ds, const WriteOptions& opt) {
  // Validate everything before touching the file system.
  std::set<std::string> names;
  std::vector<std::string> order;
  for (const auto& ep : ds.episodes) {
    const std::string where = path + ": episode '" + ep.name + "'";
    if (ep.name.empty() || ep.name.find('/') != std::string::npos || ep.name == ".")
      throw DataError(where + ": invalid episode name");
    if (!names.insert(ep.name).second) throw DataError(where + ": duplicate episode name");
    if (ds.info.scenario == Scenario::kGrasp && !ep.grasp.has_images)
      throw DataError(where + ": depth/mask images were not loaded; cannot write");
    validate_episode(ep, ds.info.scenario, where);
    order.push_back(ep.name);
  }
  if (ds.episodes.empty()) throw DataError(path + ": refusing to write a file without episodes");
  validate_splits(ds.splits, order, path);

  check_output_creatable(path);
  const fs::path target(path);
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw IoError(path + ": cannot create its folder " + dir.string() + ": " + ec.message());
  const std::string tmp = (dir / ("." + target.filename().string() + temp_suffix())).string();
  const TempFileGuard guard(tmp);
  // The HDF5 C++ objects report a failed close from their destructors on
  // std::cerr (hundreds of lines on a full disk); the failure itself is thrown
  // by the explicit closes, so those lines are dropped while writing.
  std::ostringstream hdf5_noise;
  struct CerrSwap {
    std::streambuf* old;
    explicit CerrSwap(std::streambuf* b) : old(std::cerr.rdbuf(b)) {}
    ~CerrSwap() { std::cerr.rdbuf(old); }
  } swap(hdf5_noise.rdbuf());
  try {
    H5::FileCreatPropList fcpl;
    H5Pset_obj_track_times(fcpl.getId(), false);
    H5::FileAccPropList fapl;
    H5Pset_fclose_degree(fapl.getId(), H5F_CLOSE_SEMI);  // closing with objects still open is an error, not deferred
    H5::H5File f(tmp, H5F_ACC_TRUNC, fcpl, fapl);
    maybe_signal("h5_write");
    H5::Group root = f.openGroup("/");
    attr_str(root, "schema", kSchemaName);
    attr_i64(root, "schema_version", kSchemaVersion);
    attr_i64(root, "schema_minor", kSchemaMinor);
    attr_str(root, "scenario", scenario_name(ds.info.scenario));
    attr_f64(root, "rate_hz", ds.info.rate_hz);
    attr_str(root, "generator", ds.info.generator);
    H5::Group eps = create_group(root.getId(), "episodes");
    std::vector<EpisodeImages> images;
    if (ds.info.scenario == Scenario::kGrasp) {
      images.resize(ds.episodes.size());
      parallel_for(static_cast<int64_t>(ds.episodes.size()), opt.threads, [&](int64_t i) {
        const auto& g = ds.episodes[i].grasp;
        const size_t px = static_cast<size_t>(g.height * g.width), T = ds.episodes[i].num_samples();
        // (byte shuffle measured no gain: the mm noise makes the low byte incompressible)
        images[i].depth = compress_frames(reinterpret_cast<const uint8_t*>(g.depth.data()), px * 2, T, opt.gzip_level, 1);
        images[i].mask = compress_frames(g.mask.data(), px, T, opt.gzip_level, 1);
      });
    }
    for (size_t i = 0; i < ds.episodes.size(); ++i)
      write_episode(eps, ds.episodes[i], ds.info.scenario, opt, images.empty() ? nullptr : &images[i]);
    if (!ds.splits.empty()) {
      H5::Group sp = create_group(root.getId(), "splits");
      write_str_list(sp, "train", ds.splits.train);
      write_str_list(sp, "val", ds.splits.val);
      write_str_list(sp, "test", ds.splits.test);
    }
    if (H5Fflush(f.getId(), H5F_SCOPE_GLOBAL) < 0) throw IoError(path + ": HDF5 flush failed (disk full?)");
    eps.close();
    root.close();
    f.close();  // H5F_CLOSE_SEMI: throws when a failed close left an object open
  } catch (const H5::Exception& e) {
    g_write_failed = true;
    fs::remove(tmp, ec);
    throw IoError(path + ": HDF5 write failed (" + e.getDetailMsg() + ")");
  } catch (...) {
    g_write_failed = true;
    fs::remove(tmp, ec);
    throw;
  }
  try {
    fsync_file(tmp, path);  // a file whose bytes may not be on disk must not replace a good one
  } catch (...) {
    fs::remove(tmp, ec);
    throw;
  }
  fs::rename(tmp, target, ec);
  if (ec) {
    fs::remove(tmp);
    throw IoError(path + ": cannot move the finished file into place: " + ec.message());
  }
  fsync_folder(fs::path(target).parent_path().string());
}

bool hdf5_write_failed() { return g_write_failed; }

}  // namespace teleintent::data
