#include "teleintent/ros/node.h"

#include <ros/ros.h>
#include <std_msgs/Empty.h>
#include <std_msgs/Float32MultiArray.h>
#include <topic_tools/shape_shifter.h>
#include <visualization_msgs/MarkerArray.h>

#include <algorithm>
#include <cmath>
#include <deque>
#include <map>
#include <set>

#include "teleintent/core/error.h"
#include "teleintent/dist/beta.h"
#include "teleintent/ros/fields.h"

namespace teleintent::ros1 {

std::array<float, 3> probability_colour(double p) {
  p = std::clamp(p, 0.0, 1.0);
  return {float(p), float(0.2 * (1 - p)), float(1 - p)};
}

namespace {

constexpr int kHeaderValues = 8;  // sample, time, stale, reason, latency_ms, alpha, beta, choice

struct Pending {
  double stamp;  // message time of the hand sample
  ::ros::Time receipt;
  std::array<FieldValue, kNumFields> own;  // the values of the fields on the reference topic
};

class Node {
 public:
  Node(const NodeOptions& o, ::ros::NodeHandle& nh)
      : o_(o), spec_(load_ros_spec(o.spec)), predictor_(o.run_dir, o.backend) {
    if (!spec_.scenes.has_scene) throw ConfigError(o.spec + ": key 'scene': the node needs a default scene");
    scene_ = spec_.scenes.scene;
    if (int(scene_.objects.size()) != predictor_.num_objects())
      throw ConfigError(o.spec + ": key 'scene.objects': " + std::to_string(scene_.objects.size()) + " objects, the model " +
                        o.run_dir + " was trained on " + std::to_string(predictor_.num_objects()));
    predictor_.reset(scene_);
    R_ = data::rotation_rpy_deg(spec_.hand_frame.rpy_deg);
    target_pub_ = nh.advertise<std_msgs::Float32MultiArray>(o.ns + "/target", 100);
    marker_pub_ = nh.advertise<visualization_msgs::MarkerArray>(o.ns + "/markers", 10);
    std::set<std::string> topics;
    for (const auto& f : spec_.fields()) topics.insert(f.field->topic);
    for (const auto& t : topics) {
      boost::function<void(const ::ros::MessageEvent<topic_tools::ShapeShifter const>&)> cb =
          [this, t](const ::ros::MessageEvent<topic_tools::ShapeShifter const>& e) { on_message(t, e); };
      subs_.push_back(nh.subscribe<topic_tools::ShapeShifter>(t, uint32_t(o.queue), cb));
    }
    boost::function<void(const std_msgs::Empty::ConstPtr&)> reset = [this](const std_msgs::Empty::ConstPtr&) { on_reset(); };
    subs_.push_back(nh.subscribe<std_msgs::Empty>(o.ns + "/reset", 10, reset));
    timer_ = nh.createWallTimer(::ros::WallDuration(0.005), [this](const ::ros::WallTimerEvent&) { drain(); });
    ROS_INFO("teleintent_ros: run %s, %zu objects, look-back %d, %zu input topics, publishing %s/target and %s/markers",
             o.run_dir.c_str(), scene_.objects.size(), predictor_.lookback(), topics.size(), o.ns.c_str(), o.ns.c_str());
  }

  void write_stats() const {
    if (o_.stats.empty()) return;
    std::vector<double> lat = latency_us_;
    std::sort(lat.begin(), lat.end());
    auto q = [&](double f) { return lat.empty() ? 0.0 : lat[std::min(lat.size() - 1, size_t(f * double(lat.size())))]; };
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "{\"samples\": %lld, \"stale\": %lld, \"latency_us\": {\"p50\": %.1f, \"p90\": %.1f, \"p99\": %.1f, "
                  "\"max\": %.1f}}\n",
                  (long long)published_, (long long)stale_, q(0.5), q(0.9), q(0.99), lat.empty() ? 0.0 : lat.back());
    write_file_atomic(o_.stats, buf);
  }

 private:
  void on_reset() {
    predictor_.reset(scene_);
    pending_.clear();
    for (auto& h : history_) h.clear();
    t0_ = NAN;
    sample_ = 0;
    ROS_INFO("teleintent_ros: reset");
  }

  void on_message(const std::string& topic, const ::ros::MessageEvent<topic_tools::ShapeShifter const>& e) {
    const auto& m = *e.getConstMessage();
    const ::ros::Time receipt = e.getReceiptTime();
    const std::string key = topic + "|" + m.getDataType() + "|" + m.getMD5Sum();
    auto it = decoders_.find(key);
    try {
      if (it == decoders_.end())
        it = decoders_.emplace(key, TopicDecoder(spec_, topic, m.getDataType(), m.getMessageDefinition(), o_.spec)).first;
      buf_.resize(m.size());
      ::ros::serialization::OStream out(buf_.data(), uint32_t(buf_.size()));
      m.write(out);
      std::array<FieldValue, kNumFields> v{};
      const double t = it->second.decode(buf_.data(), buf_.size(), receipt.toSec(), v);
      bool reference = false;
      for (FieldId id : it->second.fields()) {
        if (id == kHandPosition) {
          reference = true;
          continue;
        }
        auto& h = history_[id];
        h.push_back(v[id]);
        // keep time order (header stamps may arrive out of order) and a bounded history
        for (size_t i = h.size() - 1; i > 0 && h[i - 1].time > h[i].time; --i) std::swap(h[i - 1], h[i]);
        while (h.size() > 256) h.pop_front();
      }
      if (reference) pending_.push_back({t, receipt, v});
    } catch (const std::exception& ex) {
      // A message the spec cannot read: report once per topic and type, keep running.
      if (warned_.insert(key).second) ROS_ERROR("teleintent_ros: topic %s (%s): %s", topic.c_str(), m.getDataType().c_str(), ex.what());
      return;
    }
    drain();
  }

  // Latest value of field `id` at or before t, or nullptr.
  const FieldValue* at_or_before(int id, double t) const {
    const auto& h = history_[id];
    for (auto it = h.rbegin(); it != h.rend(); ++it)
      if (it->time <= t) return &*it;
    return nullptr;
  }

  bool ready(const Pending& p) const {
    if (o_.sync_wait <= 0) return true;
    if ((::ros::Time::now() - p.receipt).toSec() >= o_.sync_wait) return true;
    for (int i = 0; i < kNumFields; ++i) {
      if (i == kHandPosition || spec_field(spec_, FieldId(i)).empty()) continue;
      if (spec_field(spec_, FieldId(i)).topic == spec_.hand.position.topic) continue;
      const auto& h = history_[i];
      if (h.empty() || h.back().time < p.stamp) return false;
    }
    return true;
  }

  void drain() {
    while (!pending_.empty() && ready(pending_.front())) {
      process(pending_.front());
      pending_.pop_front();
    }
  }

  void process(const Pending& p) {
    std::array<FieldValue, kNumFields> latest = p.own;
    bool fresh = true;
    for (int i = 0; i < kNumFields; ++i) {
      if (spec_field(spec_, FieldId(i)).empty()) continue;
      if (spec_field(spec_, FieldId(i)).topic == spec_.hand.position.topic) continue;
      const FieldValue* v = at_or_before(i, p.stamp);
      if (!v || p.stamp - v->time > spec_.max_age) {
        fresh = false;
        continue;
      }
      latest[size_t(i)] = *v;
    }
    if (std::isnan(t0_)) t0_ = p.stamp;
    const double t = p.stamp - t0_;  // the predictor sees time since the first sample (as a stored episode)
    const runtime::TargetPrediction* pred = nullptr;
    runtime::HandSample s;
    if (fresh) {
      s = assemble(spec_, latest, t);
      if (spec_.hand.velocity.empty()) {
        // no velocity topic: backward differences (the node cannot look ahead)
        if (has_prev_ && t > prev_.time)
          for (int j = 0; j < 3; ++j) s.velocity[j] = float((s.position[j] - prev_.position[j]) / (t - prev_.time));
        prev_ = s, has_prev_ = true;
      }
      pred = &predictor_.step(s);
    } else {
      pred = &predictor_.missing(t);
    }
    publish(*pred, p, fresh ? &s : nullptr);
  }

  void publish(const runtime::TargetPrediction& pr, const Pending& p, const runtime::HandSample* s) {
    const int K = pr.K;
    msg_.layout.dim.resize(2);
    msg_.layout.dim[0].label = "model";  // 0 Beta-LSTM, 1 goal-posterior baseline, 2 blended MLP
    msg_.layout.dim[0].size = 3;
    msg_.layout.dim[0].stride = uint32_t(3 * K);
    msg_.layout.dim[1].label = "object";
    msg_.layout.dim[1].size = uint32_t(K);
    msg_.layout.dim[1].stride = uint32_t(K);
    msg_.layout.data_offset = kHeaderValues;
    msg_.data.resize(size_t(kHeaderValues + 3 * K));
    for (int k = 0; k < K; ++k) {
      msg_.data[size_t(kHeaderValues + k)] = float(pr.lstm_p[size_t(k)]);
      msg_.data[size_t(kHeaderValues + K + k)] = float(pr.baseline_p[size_t(k)]);
      msg_.data[size_t(kHeaderValues + 2 * K + k)] = float(pr.blended_p[size_t(k)]);
    }
    msg_.data[0] = float(sample_);
    msg_.data[1] = float(pr.time);
    msg_.data[2] = pr.stale ? 1.f : 0.f;
    msg_.data[3] = float(int(pr.reason));
    msg_.data[5] = float(pr.alpha);
    msg_.data[6] = float(pr.beta);
    msg_.data[7] = float(pr.choice);
    const double latency_us = (::ros::Time::now() - p.receipt).toSec() * 1e6;
    msg_.data[4] = float(latency_us / 1000);
    target_pub_.publish(msg_);
    latency_us_.push_back(latency_us);
    ++published_;
    stale_ += pr.stale;
    ++sample_;
    if (marker_pub_.getNumSubscribers() > 0) publish_markers(pr, s);
  }

  // Sensor -> world (the inverse of hand_frame's world -> sensor map).
  std::array<double, 3> to_world(const data::Vec3& v, bool translate) const {
    if (spec_.hand_frame.frame != "world") return {v[0], v[1], v[2]};
    double d[3];
    for (int i = 0; i < 3; ++i) d[i] = v[i] - (translate ? spec_.hand_frame.translation[i] : 0.0);
    return {R_[0] * d[0] + R_[3] * d[1] + R_[6] * d[2], R_[1] * d[0] + R_[4] * d[1] + R_[7] * d[2],
            R_[2] * d[0] + R_[5] * d[1] + R_[8] * d[2]};
  }

  void publish_markers(const runtime::TargetPrediction& pr, const runtime::HandSample* s) {
    visualization_msgs::MarkerArray arr;
    const ::ros::Time now = ::ros::Time::now();
    auto base = [&](const char* ns, int id, int type) {
      visualization_msgs::Marker m;
      m.header.frame_id = spec_.frame_id;
      m.header.stamp = now;
      m.ns = ns;
      m.id = id;
      m.type = type;
      m.action = visualization_msgs::Marker::ADD;
      m.pose.orientation.w = 1;
      m.color.a = 0.85f;
      return m;
    };
    for (size_t k = 0; k < scene_.objects.size(); ++k) {
      const auto& c = scene_.objects[k];
      auto m = base("objects", int(k), visualization_msgs::Marker::CYLINDER);
      m.pose.position.x = c.x, m.pose.position.y = c.y, m.pose.position.z = c.z_base + 0.5 * c.height;
      m.scale.x = m.scale.y = 2 * c.radius, m.scale.z = c.height;
      const auto col = probability_colour(pr.blended_p[k]);
      m.color.r = col[0], m.color.g = col[1], m.color.b = col[2];
      arr.markers.push_back(m);
    }
    if (scene_.has_line) {
      // Beta(alpha, beta) density over the object line, drawn as height above it (0.1 m at the mode)
      auto m = base("beta_density", 0, visualization_msgs::Marker::LINE_STRIP);
      m.scale.x = 0.005;
      m.color.r = 1, m.color.g = 0.8f, m.color.b = 0.1f;
      constexpr int n = 60;
      std::array<double, n> dens{};
      double top = 1e-12;
      for (int i = 0; i < n; ++i) {
        const double x = (i + 0.5) / n;
        dens[size_t(i)] = std::exp(dist::beta_log_pdf(x, pr.alpha, pr.beta));
        if (std::isfinite(dens[size_t(i)])) top = std::max(top, dens[size_t(i)]);
      }
      const auto &a = scene_.line[0], &b = scene_.line[1];
      for (int i = 0; i < n; ++i) {
        const double x = (i + 0.5) / n, d = std::isfinite(dens[size_t(i)]) ? dens[size_t(i)] : top;
        geometry_msgs::Point q;
        q.x = a[0] + x * (b[0] - a[0]), q.y = a[1] + x * (b[1] - a[1]);
        q.z = a[2] + x * (b[2] - a[2]) + 0.1 * d / top;
        m.points.push_back(q);
      }
      arr.markers.push_back(m);
    }
    if (s) {
      auto m = base("palm_normal", 0, visualization_msgs::Marker::ARROW);
      const auto p = to_world(s->position, true), n = to_world(s->palm_normal, false);
      geometry_msgs::Point a, b;
      a.x = p[0], a.y = p[1], a.z = p[2];
      b.x = p[0] + 0.08 * n[0], b.y = p[1] + 0.08 * n[1], b.z = p[2] + 0.08 * n[2];
      m.points = {a, b};
      m.scale.x = 0.008, m.scale.y = 0.016, m.scale.z = 0.02;
      m.color.r = 0.1f, m.color.g = 0.9f, m.color.b = 0.3f;
      arr.markers.push_back(m);
    }
    auto txt = base("status", 0, visualization_msgs::Marker::TEXT_VIEW_FACING);
    txt.pose.position.x = scene_.start[0], txt.pose.position.y = scene_.start[1], txt.pose.position.z = scene_.start[2] + 0.15;
    txt.scale.z = 0.03;
    txt.color.r = txt.color.g = txt.color.b = 1;
    txt.text = pr.stale ? std::string("stale: ") + runtime::stale_reason_name(pr.reason)
                        : "target " + std::to_string(pr.choice);
    arr.markers.push_back(txt);
    marker_pub_.publish(arr);
  }

  NodeOptions o_;
  RosSpec spec_;
  runtime::TargetPredictor predictor_;
  data::Scene scene_;
  std::array<double, 9> R_{};
  ::ros::Publisher target_pub_, marker_pub_;
  std::vector<::ros::Subscriber> subs_;
  ::ros::WallTimer timer_;
  std::map<std::string, TopicDecoder> decoders_;
  std::set<std::string> warned_;
  std::array<std::deque<FieldValue>, kNumFields> history_;
  std::deque<Pending> pending_;
  std::vector<uint8_t> buf_;
  std_msgs::Float32MultiArray msg_;
  double t0_ = NAN;
  int64_t sample_ = 0, published_ = 0, stale_ = 0;
  runtime::HandSample prev_;
  bool has_prev_ = false;
  std::vector<double> latency_us_;
};

}  // namespace

int run_node(const NodeOptions& o) {
  ::ros::NodeHandle nh;
  Node node(o, nh);
  ::ros::spin();
  node.write_stats();
  return 0;
}

}  // namespace teleintent::ros1
