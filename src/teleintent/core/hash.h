// Content hashes for cache keys (the encoder-feature cache of the LSTM-MDN,
// BRIEF §6). Hand-written because none of the project's dependencies exports
// a hash; FNV-1a over 64-bit words is fast enough to key 650 MB of depth
// frames in well under a second. Not for security.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>

namespace teleintent {

class Hasher {
 public:
  Hasher& add(const void* data, size_t bytes);
  Hasher& add(const std::string& s);
  template <class T>
  Hasher& add_value(const T& v) {
    return add(&v, sizeof v);
  }
  uint64_t value() const { return h_; }
  std::string hex() const;  // 16 lowercase hex digits

 private:
  uint64_t h_ = 14695981039346656037ull;
};

// Hash of a file's bytes; throws IoError naming the file when unreadable.
uint64_t file_hash(const std::string& path);
std::string hex64(uint64_t v);

}  // namespace teleintent
