#include "teleintent/data/episode_codec.h"

#include <cstring>
#include <type_traits>

#include "teleintent/core/error.h"

namespace teleintent::data {

namespace {

class Writer {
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

class Reader {
 public:
  explicit Reader(std::string_view in) : in_(in) {}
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
  [[noreturn]] static void bad() { throw Error("isolated reader: the child process handed back a malformed episode"); }
  std::string_view in_;
  size_t pos_ = 0;
};

// One list of fields for both directions, so that the two cannot disagree.
template <class IO, class G>
void grasp_fields(IO& io, G& g) {
  io.pod(g.height), io.pod(g.width);
  io.vec(g.depth), io.vec(g.mask);
  io.pod(g.K), io.pod(g.T_world_cam);
  io.vec(g.hand_direction);
  io.pod(g.contact_point), io.pod(g.contact_pixel), io.pod(g.contact_palm_normal);
  io.pod(g.segment), io.pod(g.contact_step);
  io.str(g.grasp_type);
  io.pod(g.has_images);
}

template <class IO, class E>
void episode_fields(IO& io, E& ep) {
  io.str(ep.name);
  io.pod(ep.target);
  io.str(ep.group);
  io.pod(ep.initial_target), io.pod(ep.switch_step);
  io.str(ep.operator_style);
  io.pod(ep.complete);
  io.vec(ep.time);
  io.vec(ep.hand_position), io.vec(ep.hand_velocity), io.vec(ep.hand_palm_normal);
  io.vec(ep.hand_yaw), io.vec(ep.hand_grab), io.vec(ep.hand_tracked);
  io.vec(ep.effector_position), io.vec(ep.effector_yaw);
  io.vec(ep.scene.objects), io.vec(ep.scene.obstacles);
  io.pod(ep.scene.start), io.pod(ep.scene.goal), io.pod(ep.scene.has_line), io.pod(ep.scene.line);
  io.pod(ep.grab_step), io.pod(ep.release_step), io.pod(ep.labels_stored);
  grasp_fields(io, ep.grasp);
}

template <class IO, class I, class S>
void header_fields(IO& io, I& info, S& splits) {
  io.str(info.schema);
  io.pod(info.version), io.pod(info.minor), io.pod(info.scenario), io.pod(info.rate_hz);
  io.str(info.generator);
  io.strs(splits.train), io.strs(splits.val), io.strs(splits.test);
}

}  // namespace

std::string encode_header(const FileInfo& info, const Splits& splits) {
  Writer w;
  header_fields(w, info, splits);
  return w.take();
}

void decode_header(std::string_view bytes, FileInfo& info, Splits& splits) {
  Reader r(bytes);
  header_fields(r, info, splits);
  r.finish();
}

std::string encode_episode(const Episode& ep) {
  Writer w;
  episode_fields(w, ep);
  return w.take();
}

Episode decode_episode(std::string_view bytes) {
  Reader r(bytes);
  Episode ep;
  episode_fields(r, ep);
  r.finish();
  return ep;
}

}  // namespace teleintent::data
