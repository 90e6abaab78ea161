// The episode reader (data/h5_store.h), structure-aware: byte flips inside
// libhdf5 1.10's own structures crash the library itself (docs/safety.md), so
// this target changes a valid file only through the HDF5 API. It starts from
// a committed good fixture (the first input byte picks which) and applies up
// to 8 operations the input encodes, each naming an object of the file:
// delete it, overwrite its values (NaN, Inf, huge, negative, zero, fuzzed
// numbers), replace it by a dataset of fuzzed rank, shape and type, by a soft
// link (dangling, a loop, another object), a hard link or an external link,
// write or delete an attribute. Then read_dataset() must answer with a
// teleintent::Error or a dataset, nothing else.
#include <hdf5.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "fuzz_util.h"
#include "teleintent/data/h5_store.h"

namespace {

struct Bytes {
  const uint8_t* p;
  size_t n, i = 0;
  uint8_t next() { return i < n ? p[i++] : 0; }
  bool empty() const { return i >= n; }
  double number() {  // special values first, then a fuzzed double
    switch (next() % 12) {
      case 0: return std::nan("");
      case 1: return std::numeric_limits<double>::infinity();
      case 2: return -std::numeric_limits<double>::infinity();
      case 3: return 1e300;
      case 4: return -1.0;
      case 5: return 0.0;
      case 6: return 1e6 + 1;
      case 7: return 0.5;
      case 8: return static_cast<double>(next()) - 128;
      default: {
        uint64_t bits = 0;
        for (int k = 0; k < 8; ++k) bits = bits << 8 | next();
        double d;
        std::memcpy(&d, &bits, 8);
        return d;
      }
    }
  }
};

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

std::vector<std::string> g_paths;
herr_t collect(hid_t, const char* name, const H5O_info_t*, void*) {
  if (std::strcmp(name, ".") != 0) g_paths.push_back(std::string("/") + name);
  return 0;
}

hid_t fuzz_type(Bytes& b) {
  switch (b.next() % 7) {
    case 0: return H5Tcopy(H5T_NATIVE_INT8);
    case 1: return H5Tcopy(H5T_NATIVE_INT32);
    case 2: return H5Tcopy(H5T_NATIVE_INT64);
    case 3: return H5Tcopy(H5T_NATIVE_FLOAT);
    case 4: return H5Tcopy(H5T_NATIVE_UINT16);
    case 5: {
      hid_t t = H5Tcopy(H5T_C_S1);
      H5Tset_size(t, 1 + b.next() % 16);
      return t;
    }
    default: return H5Tcopy(H5T_NATIVE_DOUBLE);
  }
}

// Writes `n` values of type `t` from the input (numbers converted by HDF5).
void fill(hid_t obj, hid_t t, hsize_t n, Bytes& b, bool attribute) {
  if (n > 4096) return;
  if (H5Tget_class(t) == H5T_STRING) {
    const size_t w = H5Tget_size(t);
    std::vector<char> s(n * w);
    for (auto& c : s) c = static_cast<char>(b.next());
    attribute ? H5Awrite(obj, t, s.data()) : H5Dwrite(obj, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, s.data());
    return;
  }
  std::vector<double> v(n);
  for (auto& x : v) x = b.number();
  // out-of-range conversions are clipped by the library (its exception callback is not set)
  attribute ? H5Awrite(obj, H5T_NATIVE_DOUBLE, v.data())
            : H5Dwrite(obj, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
}

void new_dataset(hid_t f, const std::string& path, Bytes& b) {
  const int rank = b.next() % 4;
  hsize_t dims[3] = {1, 1, 1}, n = 1;
  for (int k = 0; k < rank; ++k) n *= (dims[k] = b.next() % 18);
  hid_t space = rank == 0 ? H5Screate(H5S_SCALAR) : H5Screate_simple(rank, dims, nullptr);
  hid_t t = fuzz_type(b);
  H5Ldelete(f, path.c_str(), H5P_DEFAULT);
  hid_t lcpl = H5Pcreate(H5P_LINK_CREATE);
  H5Pset_create_intermediate_group(lcpl, 1);
  hid_t d = H5Dcreate2(f, path.c_str(), t, space, lcpl, H5P_DEFAULT, H5P_DEFAULT);
  if (d >= 0) fill(d, t, n, b, false), H5Dclose(d);
  H5Pclose(lcpl);
  H5Tclose(t);
  H5Sclose(space);
}

void overwrite(hid_t f, const std::string& path, Bytes& b) {
  hid_t d = H5Dopen2(f, path.c_str(), H5P_DEFAULT);
  if (d < 0) return;
  hid_t space = H5Dget_space(d), t = H5Dget_type(d);
  const hssize_t n = H5Sget_simple_extent_npoints(space);
  if (n > 0 && H5Tget_class(t) != H5T_STRING) fill(d, t, static_cast<hsize_t>(n), b, false);
  H5Tclose(t);
  H5Sclose(space);
  H5Dclose(d);
}

const char* kAttrNames[] = {"schema_version", "scenario", "generator", "rate_hz", "num_samples", "target",
                            "group", "operator_style", "width", "height", "units", "frame"};

void attribute(hid_t f, const std::string& path, Bytes& b) {
  hid_t o = H5Oopen(f, path.c_str(), H5P_DEFAULT);
  if (o < 0) return;
  const char* name = kAttrNames[b.next() % (sizeof kAttrNames / sizeof *kAttrNames)];
  if (H5Aexists(o, name) > 0) H5Adelete(o, name);
  if (b.next() % 4 != 0) {
    const hsize_t n = b.next() % 3;
    hid_t space = n == 0 ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr);
    hid_t t = fuzz_type(b);
    hid_t a = H5Acreate2(o, name, t, space, H5P_DEFAULT, H5P_DEFAULT);
    if (a >= 0) fill(a, t, n == 0 ? 1 : n, b, true), H5Aclose(a);
    H5Tclose(t);
    H5Sclose(space);
  }
  H5Oclose(o);
}

void mutate(hid_t f, Bytes& b) {
  g_paths.clear();
  H5Ovisit(f, H5_INDEX_NAME, H5_ITER_NATIVE, collect, nullptr);
  if (g_paths.empty()) return;
  const std::string& path = g_paths[b.next() % g_paths.size()];
  const std::string& other = g_paths[b.next() % g_paths.size()];
  switch (b.next() % 8) {
    case 0: H5Ldelete(f, path.c_str(), H5P_DEFAULT); break;
    case 1: overwrite(f, path, b); break;
    case 2: new_dataset(f, path, b); break;
    case 3:  // soft link: to another object, to nothing, or to itself (a loop)
      H5Ldelete(f, path.c_str(), H5P_DEFAULT);
      H5Lcreate_soft(b.next() % 3 == 0 ? "/nowhere" : b.next() % 2 ? path.c_str() : other.c_str(), f, path.c_str(),
                     H5P_DEFAULT, H5P_DEFAULT);
      break;
    case 4:
      if (path != other && other.rfind(path + "/", 0) != 0) {
        H5Ldelete(f, path.c_str(), H5P_DEFAULT);
        H5Lcreate_hard(f, other.c_str(), f, path.c_str(), H5P_DEFAULT, H5P_DEFAULT);
      }
      break;
    case 5:
      H5Ldelete(f, path.c_str(), H5P_DEFAULT);
      H5Lcreate_external("/nonexistent/teleintent-fuzz.h5", "/x", f, path.c_str(), H5P_DEFAULT, H5P_DEFAULT);
      break;
    default: attribute(f, path, b); break;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const char* kFixtures[] = {"pp_vlen_float32.h5", "pp_fixed_float64_extra.h5", "grasp_small.h5"};
  static std::vector<std::string> images = [] {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // the library's error stack print: noise here
    std::vector<std::string> v;
    for (const char* f : kFixtures) v.push_back(read_file(std::string(TELEINTENT_FIXTURES) + "/h5/good/" + f));
    return v;
  }();
  Bytes b{data, size};
  const std::string& image = images[b.next() % images.size()];
  const std::string path = teleintent::fuzz::as_file(reinterpret_cast<const uint8_t*>(image.data()), image.size(), ".h5");
  hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  if (f < 0) std::abort();  // a committed fixture that does not open: the harness is broken
  for (int k = 0; k < 8 && !b.empty(); ++k) mutate(f, b);
  if (H5Fclose(f) < 0) std::abort();
  teleintent::fuzz::expect_clean([&] { (void)teleintent::data::read_dataset(path, true); });
  return 0;
}
