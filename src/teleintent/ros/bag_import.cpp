#include "teleintent/ros/bag_import.h"

#include <console_bridge/console.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <map>
#include <set>
#include <tuple>

#include "teleintent/baselines/grasp_ray.h"
#include "teleintent/core/byte_codec.h"
#include "teleintent/core/error.h"
#include "teleintent/core/text.h"
#include "teleintent/data/episode_codec.h"
#include "teleintent/data/isolated_read.h"
#include "teleintent/ros/fields.h"

namespace fs = std::filesystem;

namespace teleintent::ros1 {

namespace {

// Called once per message read, so that the isolated reader sees progress.
using Progress = std::function<void()>;

// One field's messages in time order.
struct Series {
  std::vector<double> time;
  std::vector<FieldValue> value;
};

// The grasp scenario's camera stream: stored frames in time order.
struct DepthSeries {
  std::vector<double> time;
  std::vector<std::vector<uint16_t>> frame;
  bool has_info = false;
  std::array<float, 9> K{};  // of the stored image
};

DepthSeries read_depth(const RosSpec& spec, rosbag::Bag& bag, const std::string& file, const Progress& progress) {
  DepthSeries d;
  const auto& dt = spec.depth;
  const size_t px = size_t(dt.image_size) * size_t(dt.image_size);
  int width = -1, height = -1;
  std::vector<std::string> topics{dt.image};
  if (!dt.camera_info.empty()) topics.push_back(dt.camera_info);
  std::vector<std::pair<double, size_t>> order;
  std::vector<std::vector<uint16_t>> frames;
  for (const rosbag::MessageInstance& m : rosbag::View(bag, rosbag::TopicQuery(topics))) {
    progress();
    const std::string where =
        file + ": topic '" + printable(m.getTopic()) + "' message at " + std::to_string(m.getTime().toSec()) + " s";
    if (m.getTopic() == dt.camera_info) {
      const auto info = m.instantiate<sensor_msgs::CameraInfo>();
      if (!info)
        throw DataError(where + ": expected sensor_msgs/CameraInfo (spec key depth.camera_info), got " +
                        printable(m.getDataType()));
      if (!d.has_info) {
        std::array<double, 9> K{};
        for (int i = 0; i < 9; ++i) K[size_t(i)] = info->K[size_t(i)];
        if (!(K[0] > 0 && K[4] > 0)) throw DataError(where + ": camera info without focal lengths (K[0], K[4] <= 0)");
        d.K = stored_intrinsics(K, int(info->width), int(info->height), dt);
        d.has_info = true;
      }
      continue;
    }
    const auto img = m.instantiate<sensor_msgs::Image>();
    if (!img)
      throw DataError(where + ": expected sensor_msgs/Image (spec key depth.image), got " + printable(m.getDataType()));
    if (width < 0) width = int(img->width), height = int(img->height);
    if (int(img->width) != width || int(img->height) != height)
      throw DataError(where + ": " + std::to_string(img->width) + "x" + std::to_string(img->height) +
                      " image, earlier ones were " + std::to_string(width) + "x" + std::to_string(height));
    std::vector<uint16_t> f(px);
    const std::string err = depth_to_stored(img->encoding, img->is_bigendian != 0, int(img->width), int(img->height),
                                            img->step, img->data.data(), img->data.size(), dt, f.data());
    if (!err.empty()) throw DataError(where + ": " + err + " (spec key depth.image)");
    const double t = spec.stamp == "header" && !img->header.stamp.isZero() ? img->header.stamp.toSec() : m.getTime().toSec();
    order.emplace_back(t, frames.size());
    frames.push_back(std::move(f));
  }
  if (frames.empty()) throw DataError(file + ": no messages on topic '" + dt.image + "' (spec key depth.image)");
  if (!d.has_info) {
    if (!dt.camera_info.empty() && !spec.has_camera_K)
      throw DataError(file + ": no messages on topic '" + dt.camera_info + "' (spec key depth.camera_info) and no camera.K");
    std::array<double, 9> K{};
    for (int i = 0; i < 9; ++i) K[size_t(i)] = spec.K[size_t(i)];
    d.K = stored_intrinsics(K, width, height, dt);
  }
  std::stable_sort(order.begin(), order.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  for (const auto& [t, i] : order) d.time.push_back(t), d.frame.push_back(std::move(frames[i]));
  return d;
}

// Grasp labels from the hand at contact (the first sample with grab >= the
// threshold): the palm ray - position along the palm normal, world frame -
// hits the contact point and segment; the mask marks the stored pixels whose
// camera ray hits an object.
void derive_grasp_labels(const RosSpec& spec, data::Episode& e, const std::string& where) {
  auto& g = e.grasp;
  g.contact_step = -1;
  for (int64_t k = 0; k < e.num_samples(); ++k)
    if (e.hand_grab[size_t(k)] >= spec.contact.grab_threshold && e.hand_tracked[size_t(k)]) {
      g.contact_step = k;
      break;
    }
  if (g.contact_step < 0)
    throw DataError(where + ": no tracked sample with grab >= " + std::to_string(spec.contact.grab_threshold) +
                    " (spec key contact.grab_threshold): the recording has no grasp");
  const size_t k = size_t(g.contact_step);
  const auto palm = spec.hand_frame.to_world(e.hand_position[k], true);
  auto n = spec.hand_frame.to_world(e.hand_palm_normal[k], false);
  const double len = std::hypot(n[0], n[1], n[2]);
  if (!(len > 1e-6)) throw DataError(where + ": zero palm normal at contact (sample " + std::to_string(k) + ")");
  for (auto& x : n) x /= len;
  const auto hit = baselines::ray_cylinders(palm, n, e.scene.objects);
  if (hit.segment < 0)
    throw DataError(where + ": the palm ray at contact (sample " + std::to_string(k) +
                    ") hits no object of the scene (check the scene and hand_frame)");
  const std::array<double, 3> c{palm[0] + hit.t * n[0], palm[1] + hit.t * n[1], palm[2] + hit.t * n[2]};
  g.contact_point = {float(c[0]), float(c[1]), float(c[2])};
  g.contact_palm_normal = {float(n[0]), float(n[1]), float(n[2])};
  g.segment = hit.segment;
  g.grasp_type = hit.segment % 2 == 0 ? "top" : "side";
  e.target = hit.segment / 2;
  // world -> camera (T_world_cam^-1) -> stored pixels
  const auto& T = g.T_world_cam;
  double pc[3];
  for (int i = 0; i < 3; ++i)
    pc[i] = T[0 + i] * (c[0] - T[3]) + T[4 + i] * (c[1] - T[7]) + T[8 + i] * (c[2] - T[11]);
  if (!(pc[2] > 0)) throw DataError(where + ": the contact point is behind the camera (check camera.T_world_cam)");
  g.contact_pixel = {float(g.K[0] * pc[0] / pc[2] + g.K[2]), float(g.K[4] * pc[1] / pc[2] + g.K[5])};
  const int64_t N = g.height;
  std::vector<uint8_t> mask(size_t(N * N));
  for (int64_t i = 0; i < N; ++i)
    for (int64_t j = 0; j < N; ++j)
      mask[size_t(i * N + j)] = baselines::segment_from_pixel(e, double(j) + 0.5, double(i) + 0.5) >= 0 ? 1 : 0;
  g.mask.clear();
  for (int64_t t = 0; t < e.num_samples(); ++t) g.mask.insert(g.mask.end(), mask.begin(), mask.end());
}

using FieldSeries = std::array<Series, kNumFields>;

// Every message on the spec's topics, decoded into per-field time series; a
// topic without messages is an error naming the spec keys and the bag's topics.
FieldSeries read_series(const RosSpec& spec, rosbag::Bag& bag, const std::string& file, const Progress& progress) {
  std::set<std::string> topics;
  for (int i = 0; i < kNumFields; ++i)
    if (!spec_field(spec, FieldId(i)).empty()) topics.insert(spec_field(spec, FieldId(i)).topic);
  FieldSeries series;
  std::map<std::string, TopicDecoder> decoders;  // datatype + md5 + topic -> decoder
  std::array<FieldValue, kNumFields> scratch{};
  std::vector<uint8_t> buf;
  rosbag::View view(bag, rosbag::TopicQuery(std::vector<std::string>(topics.begin(), topics.end())));
  std::set<std::string> seen;
  for (const rosbag::MessageInstance& m : view) {
    progress();
    const std::string key = m.getTopic() + "|" + m.getDataType() + "|" + m.getMD5Sum();
    auto it = decoders.find(key);
    if (it == decoders.end())
      it = decoders.emplace(key, TopicDecoder(spec, m.getTopic(), m.getDataType(), m.getMessageDefinition(), file)).first;
    seen.insert(m.getTopic());
    buf.resize(m.size());
    ::ros::serialization::OStream out(buf.data(), uint32_t(buf.size()));
    m.write(out);
    double t = 0;
    try {
      t = it->second.decode(buf.data(), buf.size(), m.getTime().toSec(), scratch);
    } catch (const DecodeError& e) {
      throw DataError(file + ": topic '" + printable(m.getTopic()) + "' message at " + std::to_string(m.getTime().toSec()) +
                      " s: " + printable(e.what()));
    }
    for (FieldId id : it->second.fields()) {
      series[id].time.push_back(t);
      series[id].value.push_back(scratch[id]);
    }
  }
  for (const auto& t : topics)
    if (!seen.count(t)) {
      std::string have;
      for (const auto* c : rosbag::View(bag).getConnections())
        if (have.find(c->topic + " ") == std::string::npos) have += c->topic + " (" + c->datatype + ") ";
      std::string key;
      for (int i = 0; i < kNumFields; ++i)
        if (spec_field(spec, FieldId(i)).topic == t) key += (key.empty() ? "" : ", ") + std::string(field_name(FieldId(i))) + ".topic";
      throw DataError(file + ": no messages on topic '" + t + "' (spec key " + key + "; the bag has: " +
                      (have.empty() ? "no topics" : printable(have)) + ")");
    }
  // Each field's messages in time order (header stamps may arrive out of order).
  for (auto& s : series) {
    std::vector<size_t> idx(s.time.size());
    for (size_t i = 0; i < idx.size(); ++i) idx[i] = i;
    std::stable_sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return s.time[a] < s.time[b]; });
    Series o;
    for (size_t i : idx) o.time.push_back(s.time[i]), o.value.push_back(s.value[i]);
    s = std::move(o);
  }
  return series;
}

// Samples the fields at each hand.position message: every other field takes
// its latest message at or before the sample time (no look-ahead); a sample
// whose latest companion is older than max_age, or a repeated time, is dropped.
class BagSampler {
 public:
  BagSampler(const RosSpec& spec, const FieldSeries& series, const DepthSeries& depth)
      : spec_(spec), series_(series), depth_(depth) {}
  void run(const std::string& file, data::Episode& e, BagImportStats& st);

 private:
  bool fresh_at(double t, std::array<FieldValue, kNumFields>& latest);
  void append(const std::string& file, double t, const std::array<FieldValue, kNumFields>& latest, data::Episode& e);

  const RosSpec& spec_;
  const FieldSeries& series_;
  const DepthSeries& depth_;
  std::array<size_t, kNumFields> cursor_{};
  std::array<int64_t, kNumFields> stale_by_{};
  size_t depth_cursor_ = 0;
  int64_t depth_stale_ = 0;
};

void BagSampler::run(const std::string& file, data::Episode& e, BagImportStats& st) {
  const Series& ref = series_[kHandPosition];
  st.reference_messages = int64_t(ref.time.size());
  std::array<FieldValue, kNumFields> latest{};
  double last_time = -1e300;
  for (size_t r = 0; r < ref.time.size(); ++r) {
    const double t = ref.time[r];
    if (t <= last_time) {
      ++st.dropped_duplicate;
      continue;
    }
    latest[kHandPosition] = ref.value[r];
    if (!fresh_at(t, latest)) {
      ++st.dropped_stale;
      continue;
    }
    last_time = t;
    append(file, t, latest, e);
  }
  st.samples = e.num_samples();
  int64_t worst = 0;
  for (int i = 0; i < kNumFields; ++i)
    if (stale_by_[size_t(i)] > worst) worst = stale_by_[size_t(i)], st.stalest_field = field_name(FieldId(i));
  if (depth_stale_ > worst) st.stalest_field = "depth.image";
}

// Moves every field's cursor to its latest message at or before t; false
// when one of them (or the depth image) is missing or older than max_age.
bool BagSampler::fresh_at(double t, std::array<FieldValue, kNumFields>& latest) {
  bool fresh = true;
  for (int i = 0; i < kNumFields; ++i) {
    if (i == kHandPosition || spec_field(spec_, FieldId(i)).empty()) continue;
    const Series& s = series_[i];
    size_t& c = cursor_[size_t(i)];
    while (c < s.time.size() && s.time[c] <= t) ++c;  // latest at or before t: no look-ahead
    if (c == 0 || t - s.time[c - 1] > spec_.max_age) {
      fresh = false;
      ++stale_by_[size_t(i)];
      continue;
    }
    latest[size_t(i)] = s.value[c - 1];
  }
  if (spec_.grasp()) {
    while (depth_cursor_ < depth_.time.size() && depth_.time[depth_cursor_] <= t) ++depth_cursor_;
    if (depth_cursor_ == 0 || t - depth_.time[depth_cursor_ - 1] > spec_.max_age) fresh = false, ++depth_stale_;
  }
  return fresh;
}

void BagSampler::append(const std::string& file, double t, const std::array<FieldValue, kNumFields>& latest,
                        data::Episode& e) {
  if (spec_.grasp()) {
    const auto& f = depth_.frame[depth_cursor_ - 1];
    e.grasp.depth.insert(e.grasp.depth.end(), f.begin(), f.end());
  }
  const runtime::HandSample h = assemble(spec_, latest, t);
  const std::string where = file + ": sample at " + std::to_string(t) + " s";
  if (h.grab < 0 || h.grab > 1)
    throw DataError(where + ": hand.grab is " + std::to_string(h.grab) + ", expected a grab strength in [0, 1]");
  // a flag, as the CSV importer and the data contract take it (0.2 read as tracked before)
  if (const double v = latest[kHandTracked].v[0]; !spec_.hand.tracked.empty() && v != 0 && v != 1)
    throw DataError(where + ": hand.tracked is " + std::to_string(v) + ", expected a tracking flag 0 or 1");
  // named at the sample: the episode's check would see an Inf at the episode's start
  const data::Vec3 effector{float(h.effector[0]), float(h.effector[1]), float(h.effector[2])};
  const float effector_yaw_f = float(effector_yaw(spec_, latest));
  for (const auto& [name, v, n] : std::initializer_list<std::tuple<const char*, const float*, int>>{
           {"hand.position", h.position.data(), 3}, {"hand.velocity", h.velocity.data(), 3},
           {"hand.palm_normal", h.palm_normal.data(), 3}, {"hand.yaw", &h.yaw, 1},
           {"effector.position", effector.data(), 3}, {"effector.yaw", &effector_yaw_f, 1}})
    for (int i = 0; i < n; ++i)
      if (!std::isfinite(v[i]))
        throw DataError(where + ": " + name + " is not finite in the schema's float32 (NaN, Inf, or beyond 3.4e38 " +
                        "after unit scaling)");
  e.time.push_back(t);
  e.hand_position.push_back(h.position);
  e.hand_velocity.push_back(h.velocity);
  e.hand_palm_normal.push_back(h.palm_normal);
  e.hand_yaw.push_back(h.yaw);
  e.hand_grab.push_back(h.grab);
  e.hand_tracked.push_back(h.tracked ? 1 : 0);
  e.effector_position.push_back(effector);
  e.effector_yaw.push_back(effector_yaw_f);
}

data::Episode read_bag(const RosSpec& spec, const std::string& file, BagImportStats& st, const Progress& progress) {
  rosbag::Bag bag;
  if (const auto why = file_read_problem(file); !why.empty())  // unreadable: a file problem, not a foreign file
    throw IoError(file + ": cannot be read: " + why);
  try {
    bag.open(file, rosbag::bagmode::Read);
  } catch (const rosbag::BagException& e) {
    throw DataError(file + ": not a readable ROS 1 bag (" + printable(e.what()) + ")");
  }
  FieldSeries series;
  DepthSeries depth;
  try {
    series = read_series(spec, bag, file, progress);
    if (spec.grasp()) depth = read_depth(spec, bag, file, progress);
  } catch (const rosbag::BagException& e) {
    throw DataError(file + ": damaged ROS 1 bag (" + printable(e.what()) + ")");
  }
  data::Episode e;
  e.name = fs::path(file).stem().string();
  st.episode = e.name;
  BagSampler(spec, series, depth).run(file, e, st);
  if (e.num_samples() < 2)
    throw DataError(file + ": " + std::to_string(e.num_samples()) + " usable samples of " +
                    std::to_string(st.reference_messages) + " on '" + spec.hand.position.topic + "' (" +
                    std::to_string(st.dropped_stale) + " dropped as stale" +
                    (st.stalest_field.empty() ? "" : ", most for " + st.stalest_field) + "; max_age " +
                    std::to_string(spec.max_age) + " s); expected at least 2");
  const double t0 = e.time[0];
  for (auto& t : e.time) t -= t0;
  if (spec.hand.velocity.empty()) data::fill_central_velocity(e);
  if (spec.grasp()) {
    auto& g = e.grasp;
    g.height = g.width = spec.depth.image_size;
    g.K = depth.K;
    g.T_world_cam = spec.T_world_cam;
    g.has_images = true;
  }
  return e;
}

template <class IO, class S>
void stats_fields(IO& io, S& st) {
  io.str(st.episode);
  io.pod(st.reference_messages), io.pod(st.samples), io.pod(st.dropped_stale), io.pod(st.dropped_duplicate);
  io.str(st.stalest_field);
}

// rosbag and cpp_common report a damaged record on the console (console_bridge)
// before throwing ("Error: Received an invalid TCPROS header ... at line 103
// in ./cpp_common/src/header.cpp"): two lines on stderr before the one-line
// error that names the bag. They go to the debug log instead.
class DebugLog : public console_bridge::OutputHandler {
 public:
  void log(const std::string& text, console_bridge::LogLevel, const char* file, int line) override {
    spdlog::debug("rosbag: {} ({}:{})", printable(text), file ? file : "?", line);
  }
};

void quiet_console() {
  static DebugLog handler;
  console_bridge::useOutputHandler(&handler);
}

using AddBag = std::function<void(data::Episode&&, const BagImportStats&, const std::string& file)>;

// librosbag_storage can segfault on a damaged bag (an index entry past its
// chunk: Bag::readHeaderFromBuffer), so the bags are read in one forked child
// (data/isolated_read.h) that hands back each bag's episode and statistics;
// a crash or a hang of the child is one error line naming the bag it was
// reading. One child for all the bags: a fork of this process and rosbag's
// plugin loading cost about 60 ms each time.
void read_bags(const RosSpec& spec, const std::vector<std::string>& bags, const AddBag& add) {
  quiet_console();
  size_t done = 0;
  data::Episode e;
  bool have_episode = false;
  const bool isolated = data::read_in_child(
      [&] { return bags[std::min(done, bags.size() - 1)]; }, "the rosbag library",
      [&](const auto& send) {
        int64_t messages = 0;
        const Progress progress = [&] {
          if (++messages % 256 == 0) send({});  // progress alone
        };
        for (const auto& file : bags) {
          BagImportStats st;
          send(data::encode_episode(read_bag(spec, file, st, progress)));
          ByteWriter w;
          stats_fields(w, st);
          send(w.take());
        }
      },
      [&](std::string&& part) {
        if (part.empty()) return;
        if (!have_episode) {
          e = data::decode_episode(part);
          have_episode = true;
          return;
        }
        BagImportStats st;
        ByteReader r(part);
        stats_fields(r, st);
        r.finish();
        have_episode = false;
        add(std::move(e), st, bags[done]);
        ++done;
      });
  if (isolated) return;
  for (const auto& file : bags) {
    BagImportStats st;
    data::Episode read = read_bag(spec, file, st, [] {});
    add(std::move(read), st, file);
  }
}

}  // namespace

data::Dataset import_rosbag(const RosSpec& spec, const std::vector<std::string>& bags, std::vector<BagImportStats>* stats) {
  if (bags.empty()) throw ConfigError("import rosbag: no input bags");
  data::Dataset ds;
  const auto scenario = spec.grasp() ? data::Scenario::kGrasp : data::Scenario::kPickPlace;
  ds.info.scenario = scenario;
  ds.info.rate_hz = spec.rate_hz;
  ds.info.generator = spec.generator;
  std::vector<std::string> names;
  read_bags(spec, bags, [&](data::Episode&& e, const BagImportStats& st, const std::string& file) {
    if (std::find(names.begin(), names.end(), e.name) != names.end())
      throw DataError(file + ": a second bag named '" + e.name + "' (episodes are named after the bag files)");
    const std::string where = file + ": episode '" + e.name + "'";
    spec.scenes.assign(e, where);
    if (e.target >= int64_t(e.scene.objects.size()))
      throw DataError(where + ": target " + std::to_string(e.target) + " is not an object index of its scene (" +
                      std::to_string(e.scene.objects.size()) + " objects)");
    if (spec.grasp()) {
      e.scene.has_line = false;  // no object line in the grasp scenario
      derive_grasp_labels(spec, e, where);
    }
    data::derive_grab_labels(e);
    data::validate_shapes(e, scenario, where);
    data::validate_episode(e, scenario, where);
    names.push_back(e.name);
    ds.episodes.push_back(std::move(e));
    if (stats) stats->push_back(st);
  });
  spec.scenes.check_used(names, "import rosbag");
  // the spec's splits name the bags given (their file names without .bag): a spec error, as episodes.NAME
  std::set<std::string> seen;
  for (const auto& [split, list] : {std::pair{"train", &spec.splits.train}, {"val", &spec.splits.val}, {"test", &spec.splits.test}})
    for (const auto& n : *list) {
      if (std::find(names.begin(), names.end(), n) == names.end())
        throw ConfigError(std::string("import rosbag: spec key 'splits.") + split + "': '" + clip_value(n) +
                          "' is not among the bags given (an episode is named by its bag's file name without .bag)");
      if (!seen.insert(n).second)
        throw ConfigError(std::string("import rosbag: spec key 'splits.") + split + "': episode '" + n +
                          "' is in more than one split");
    }
  ds.splits = spec.splits;  // checked above, as validate_splits would check them
  return ds;
}

}  // namespace teleintent::ros1
