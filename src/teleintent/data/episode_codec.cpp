#include "teleintent/data/episode_codec.h"

#include "teleintent/core/byte_codec.h"

namespace teleintent::data {

namespace {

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
  ByteWriter w;
  header_fields(w, info, splits);
  return w.take();
}

void decode_header(std::string_view bytes, FileInfo& info, Splits& splits) {
  ByteReader r(bytes);
  header_fields(r, info, splits);
  r.finish();
}

std::string encode_episode(const Episode& ep) {
  ByteWriter w;
  episode_fields(w, ep);
  return w.take();
}

Episode decode_episode(std::string_view bytes) {
  ByteReader r(bytes);
  Episode ep;
  episode_fields(r, ep);
  r.finish();
  return ep;
}

}  // namespace teleintent::data
