#include "teleintent/ros/bag_import.h"

#include <rosbag/bag.h>
#include <rosbag/view.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <set>

#include "teleintent/core/error.h"
#include "teleintent/ros/fields.h"

namespace fs = std::filesystem;

namespace teleintent::ros1 {

namespace {

// One field's messages in time order.
struct Series {
  std::vector<double> time;
  std::vector<FieldValue> value;
};

data::Episode read_bag(const RosSpec& spec, const std::string& file, BagImportStats& st) {
  rosbag::Bag bag;
  try {
    bag.open(file, rosbag::bagmode::Read);
  } catch (const rosbag::BagException& e) {
    throw DataError(file + ": not a readable ROS 1 bag (" + e.what() + ")");
  }
  std::set<std::string> topics;
  for (int i = 0; i < kNumFields; ++i)
    if (!spec_field(spec, FieldId(i)).empty()) topics.insert(spec_field(spec, FieldId(i)).topic);

  std::array<Series, kNumFields> series;
  std::map<std::string, TopicDecoder> decoders;  // datatype + md5 + topic -> decoder
  std::array<FieldValue, kNumFields> scratch{};
  std::vector<uint8_t> buf;
  try {
    rosbag::View view(bag, rosbag::TopicQuery(std::vector<std::string>(topics.begin(), topics.end())));
    std::set<std::string> seen;
    for (const rosbag::MessageInstance& m : view) {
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
        throw DataError(file + ": topic '" + m.getTopic() + "' message at " + std::to_string(m.getTime().toSec()) +
                        " s: " + e.what());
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
                        (have.empty() ? "no topics" : have) + ")");
      }
  } catch (const rosbag::BagException& e) {
    throw DataError(file + ": damaged ROS 1 bag (" + e.what() + ")");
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

  data::Episode e;
  e.name = fs::path(file).stem().string();
  st.episode = e.name;
  const Series& ref = series[kHandPosition];
  st.reference_messages = int64_t(ref.time.size());
  std::array<size_t, kNumFields> cursor{};
  std::array<int64_t, kNumFields> stale_by{};
  std::array<FieldValue, kNumFields> latest{};
  double last_time = -1e300;
  for (size_t r = 0; r < ref.time.size(); ++r) {
    const double t = ref.time[r];
    if (t <= last_time) {
      ++st.dropped_duplicate;
      continue;
    }
    latest[kHandPosition] = ref.value[r];
    bool fresh = true;
    for (int i = 0; i < kNumFields; ++i) {
      if (i == kHandPosition || spec_field(spec, FieldId(i)).empty()) continue;
      const Series& s = series[i];
      size_t& c = cursor[size_t(i)];
      while (c < s.time.size() && s.time[c] <= t) ++c;  // latest at or before t: no look-ahead
      if (c == 0 || t - s.time[c - 1] > spec.max_age) {
        fresh = false;
        ++stale_by[size_t(i)];
        continue;
      }
      latest[size_t(i)] = s.value[c - 1];
    }
    if (!fresh) {
      ++st.dropped_stale;
      continue;
    }
    last_time = t;
    const runtime::HandSample h = assemble(spec, latest, t);
    const std::string where = file + ": sample at " + std::to_string(t) + " s";
    if (h.grab < 0 || h.grab > 1)
      throw DataError(where + ": hand.grab is " + std::to_string(h.grab) + ", expected a grab strength in [0, 1]");
    e.time.push_back(t);
    e.hand_position.push_back(h.position);
    e.hand_velocity.push_back(h.velocity);
    e.hand_palm_normal.push_back(h.palm_normal);
    e.hand_yaw.push_back(h.yaw);
    e.hand_grab.push_back(h.grab);
    e.hand_tracked.push_back(h.tracked ? 1 : 0);
    e.effector_position.push_back({float(h.effector[0]), float(h.effector[1]), float(h.effector[2])});
    e.effector_yaw.push_back(float(effector_yaw(spec, latest)));
  }
  st.samples = e.num_samples();
  int64_t worst = 0;
  for (int i = 0; i < kNumFields; ++i)
    if (stale_by[size_t(i)] > worst) worst = stale_by[size_t(i)], st.stalest_field = field_name(FieldId(i));
  if (e.num_samples() < 2)
    throw DataError(file + ": " + std::to_string(e.num_samples()) + " usable samples of " +
                    std::to_string(st.reference_messages) + " on '" + spec.hand.position.topic + "' (" +
                    std::to_string(st.dropped_stale) + " dropped as stale" +
                    (st.stalest_field.empty() ? "" : ", most for " + st.stalest_field) + "; max_age " +
                    std::to_string(spec.max_age) + " s); expected at least 2");
  const double t0 = e.time[0];
  for (auto& t : e.time) t -= t0;
  if (spec.hand.velocity.empty()) data::fill_central_velocity(e);
  return e;
}

}  // namespace

data::Dataset import_rosbag(const RosSpec& spec, const std::vector<std::string>& bags, std::vector<BagImportStats>* stats) {
  if (bags.empty()) throw ConfigError("import rosbag: no input bags");
  data::Dataset ds;
  ds.info.scenario = data::Scenario::kPickPlace;
  ds.info.rate_hz = spec.rate_hz;
  ds.info.generator = spec.generator;
  std::vector<std::string> names;
  for (const auto& file : bags) {
    BagImportStats st;
    data::Episode e = read_bag(spec, file, st);
    if (std::find(names.begin(), names.end(), e.name) != names.end())
      throw DataError(file + ": a second bag named '" + e.name + "' (episodes are named after the bag files)");
    const std::string where = file + ": episode '" + e.name + "'";
    spec.scenes.assign(e, where);
    if (e.target >= int64_t(e.scene.objects.size()))
      throw DataError(where + ": target " + std::to_string(e.target) + " is not an object index of its scene (" +
                      std::to_string(e.scene.objects.size()) + " objects)");
    data::derive_grab_labels(e);
    data::validate_shapes(e, data::Scenario::kPickPlace, where);
    data::validate_episode(e, data::Scenario::kPickPlace, where);
    names.push_back(e.name);
    ds.episodes.push_back(std::move(e));
    if (stats) stats->push_back(st);
  }
  spec.scenes.check_used(names, "import rosbag");
  ds.splits = spec.splits;
  data::validate_splits(ds.splits, names, "import rosbag: spec key 'splits'");
  return ds;
}

}  // namespace teleintent::ros1
