// A flat byte form of plain structs, for handing what a child process read
// back to its parent (data/isolated_read.h) between two copies of the same
// binary: trivially copyable values as their bytes, strings and vectors with
// a uint64 length first. No versioning, no portability: hand-written because
// it needs neither, and no Debian library does only this. A struct's codec
// lists its fields once in a template over the writer or the reader, so that
// the two directions cannot disagree (data/episode_codec.cpp).
#pragma once
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "teleintent/core/error.h"

namespace teleintent {

class ByteWriter {
 public:
  template <class T>
  void pod(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    out_.append(reinterpret_cast<const char*>(&v), sizeof v);
  }
  void str(const std::string& s) {
    pod(uint64_t(s.size()));
    out_.append(s);
  }
  template <class T>
  void vec(const std::vector<T>& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    pod(uint64_t(v.size()));
    out_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  void strs(const std::vector<std::string>& v) {
    pod(uint64_t(v.size()));
    for (const auto& s : v) str(s);
  }
  std::string take() { return std::move(out_); }

 private:
  std::string out_;
};

class ByteReader {
 public:
  explicit ByteReader(std::string_view in) : in_(in) {}
  template <class T>
  void pod(T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    std::memcpy(&v, take(sizeof v), sizeof v);
  }
  void str(std::string& s) {
    const uint64_t n = count(1);
    s.assign(take(n), n);
  }
  template <class T>
  void vec(std::vector<T>& v) {
    const uint64_t n = count(sizeof(T));
    v.resize(n);
    if (n) std::memcpy(v.data(), take(n * sizeof(T)), n * sizeof(T));
  }
  void strs(std::vector<std::string>& v) {
    v.resize(count(sizeof(uint64_t)));
    for (auto& s : v) str(s);
  }
  void finish() const {
    if (pos_ != in_.size()) bad();
  }

 private:
  // A length that the rest of the bytes can hold, elements of `size` bytes.
  uint64_t count(size_t size) {
    uint64_t n = 0;
    pod(n);
    if (n > (in_.size() - pos_) / size) bad();
    return n;
  }
  const char* take(size_t n) {
    if (n > in_.size() - pos_) bad();
    const char* p = in_.data() + pos_;
    pos_ += n;
    return p;
  }
  [[noreturn]] static void bad() {
    throw Error("isolated reader: the child process handed back malformed bytes (truncated, or more than one whole part)");
  }
  std::string_view in_;
  size_t pos_ = 0;
};

}  // namespace teleintent
