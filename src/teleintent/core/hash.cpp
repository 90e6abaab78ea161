#include "teleintent/core/hash.h"

#include <cstdio>
#include <cstring>
#include <fstream>
#include <vector>

#include "teleintent/core/error.h"

namespace teleintent {

namespace {
constexpr uint64_t kPrime = 1099511628211ull;
}

Hasher& Hasher::add(const void* data, size_t n) {
  const auto* p = static_cast<const unsigned char*>(data);
  size_t i = 0;
  for (; i + 8 <= n; i += 8) {  // one multiply per word: ~8x faster than per byte
    uint64_t w;
    std::memcpy(&w, p + i, 8);
    h_ = (h_ ^ w) * kPrime;
    h_ ^= h_ >> 32;  // the multiply only carries upwards: fold the high half back so every bit reaches every bit
  }
  for (; i < n; ++i) h_ = (h_ ^ p[i]) * kPrime;
  h_ = (h_ ^ n) * kPrime;  // length, so "ab"+"c" differs from "a"+"bc"
  return *this;
}

Hasher& Hasher::add(const std::string& s) { return add(s.data(), s.size()); }

std::string Hasher::hex() const { return hex64(h_); }

std::string hex64(uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

uint64_t file_hash(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path + ": cannot open for hashing");
  Hasher h;
  std::vector<char> buf(1 << 20);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    if (in.gcount() > 0) h.add(buf.data(), static_cast<size_t>(in.gcount()));
  }
  if (in.bad()) throw IoError(path + ": read error while hashing");
  return h.value();
}

}  // namespace teleintent
