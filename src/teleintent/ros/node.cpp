#include "teleintent/ros/node.h"

#include <geometry_msgs/Twist.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <std_msgs/Empty.h>
#include <std_msgs/Float32MultiArray.h>
#include <topic_tools/shape_shifter.h>
#include <visualization_msgs/MarkerArray.h>

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <map>
#include <set>

#include "teleintent/assist/runtime_assist.h"
#include "teleintent/baselines/grasp_ray.h"
#include "teleintent/core/error.h"
#include "teleintent/core/json.h"
#include "teleintent/core/run_dir.h"
#include "teleintent/dist/beta.h"
#include "teleintent/ros/fields.h"
#include "teleintent/ros/topic_spec.h"
#include "teleintent/runs/model_kinds.h"
#include "teleintent/runtime/grasp_predictor.h"

namespace teleintent::ros1 {

std::array<float, 3> probability_colour(double p) {
  p = std::clamp(p, 0.0, 1.0);
  return {float(p), float(0.2 * (1 - p)), float(1 - p)};
}

namespace {

constexpr int kHeaderValues = 8;        // target: sample, time, stale, reason, latency_ms, alpha, beta, choice
constexpr int kGraspHeaderValues = 13;  // grasp: sample, time, stale, reason, latency_ms, mean, top, palm, segment

struct Frame {
  double time;
  std::vector<uint16_t> px;
};

// Row-major rotation -> quaternion (x, y, z, w).
std::array<double, 4> quaternion(const double R[9]) {
  const double tr = R[0] + R[4] + R[8];
  std::array<double, 4> q{};
  if (tr > 0) {
    const double s = 2 * std::sqrt(tr + 1);
    q = {(R[7] - R[5]) / s, (R[2] - R[6]) / s, (R[3] - R[1]) / s, 0.25 * s};
  } else if (R[0] > R[4] && R[0] > R[8]) {
    const double s = 2 * std::sqrt(1 + R[0] - R[4] - R[8]);
    q = {0.25 * s, (R[1] + R[3]) / s, (R[2] + R[6]) / s, (R[7] - R[5]) / s};
  } else if (R[4] > R[8]) {
    const double s = 2 * std::sqrt(1 + R[4] - R[0] - R[8]);
    q = {(R[1] + R[3]) / s, 0.25 * s, (R[5] + R[7]) / s, (R[2] - R[6]) / s};
  } else {
    const double s = 2 * std::sqrt(1 + R[8] - R[0] - R[4]);
    q = {(R[2] + R[6]) / s, (R[5] + R[7]) / s, 0.25 * s, (R[3] - R[1]) / s};
  }
  return q;
}

// One subscribed topic and the decoder of its current message type.
struct Slot {
  std::string topic, md5;
  std::unique_ptr<TopicDecoder> decoder;
};

struct Pending {
  double stamp;  // message time of the hand sample
  ::ros::Time receipt;
  std::array<FieldValue, kNumFields> own;  // the values of the fields on the reference topic
};

class Node {
 public:
  // Loads and checks everything before any ROS connection, so that a bad spec
  // or run fails at once (roscpp blocks while the master is unreachable).
  explicit Node(const NodeOptions& o) : o_(o), spec_(load_ros_spec(o.spec)) {
    using runs::ModelTask;
    const std::string kind = run_model_kind(o.run_dir);
    const runs::ModelKind* k = runs::lookup_model_kind(kind);
    if (!k || (k->task != ModelTask::kTargetBlend && k->task != ModelTask::kGraspMdn))
      throw ConfigError(o.run_dir + ": model.kind '" + kind + "', expected a " + runs::kind_list(ModelTask::kTargetBlend) +
                        " (target) or " + runs::kind_list(ModelTask::kGraspMdn) + " (grasp) run");
    grasp_mode_ = k->task == ModelTask::kGraspMdn;
    if (grasp_mode_ != spec_.grasp())
      throw ConfigError(o.spec + ": key 'scenario': " + spec_.scenario + ", but " + o.run_dir + " is a " + kind +
                        " run (expected scenario: " + (grasp_mode_ ? "grasp" : "pick_place") + ")");
    if (!spec_.scenes.has_scene) throw ConfigError(o.spec + ": key 'scene': the node needs a default scene");
    scene_ = spec_.scenes.scene;
    if (grasp_mode_) {
      if (!o.assist.empty())
        throw ConfigError("--assist: a target (blended_mlp) run drives assistance, not the grasp run " + o.run_dir);
      scene_.has_line = false;
      grasp_ = std::make_unique<runtime::GraspPredictor>(o.run_dir, o.backend);
      if (o.on_object) grasp_->set_on_object(true);
      o_.on_object = grasp_->on_object();  // a mask-prior run's prediction: published without --on-object
      if (grasp_->image() != spec_.depth.image_size)
        throw ConfigError(o.spec + ": key 'depth.image_size': " + std::to_string(spec_.depth.image_size) + ", the model " +
                          o.run_dir + " was trained on " + std::to_string(grasp_->image()) + "x" +
                          std::to_string(grasp_->image()) + " frames");
      camera_.scene = scene_;
      camera_.grasp.T_world_cam = spec_.T_world_cam;
      const auto& T = spec_.T_world_cam;
      const double R[9] = {T[0], T[1], T[2], T[4], T[5], T[6], T[8], T[9], T[10]};
      cam_q_ = quaternion(R);
    } else {
      if (o.on_object)
        throw ConfigError("--on-object: the on-object point needs an lstm_mdn (grasp) run, not the target run " + o.run_dir);
      target_ = std::make_unique<runtime::TargetPredictor>(o.run_dir, o.backend);
      if (int(scene_.objects.size()) != target_->num_objects())
        throw ConfigError(o.spec + ": key 'scene.objects': " + std::to_string(scene_.objects.size()) + " objects, the model " +
                          o.run_dir + " was trained on " + std::to_string(target_->num_objects()));
      if (!o.assist.empty()) assist_ = assist::make_runtime_assist(o.assist, o.assist_output, o.assist_config);
    }
    reset_models();
  }

  void connect(::ros::NodeHandle& nh) {
    const auto& o = o_;
    out_pub_ = grasp_mode_ ? nh.advertise<std_msgs::Float32MultiArray>(o.ns + "/grasp", 100)
                           : nh.advertise<std_msgs::Float32MultiArray>(o.ns + "/target", 100);
    marker_pub_ = nh.advertise<visualization_msgs::MarkerArray>(o.ns + "/markers", 10);
    if (o.on_object) on_object_pub_ = nh.advertise<std_msgs::Float32MultiArray>(o.ns + "/grasp_on_object", 100);
    if (assist_) {
      cmd_pub_ = nh.advertise<geometry_msgs::Twist>(o.ns + "/cmd_assist", 100);
      assist_pub_ = nh.advertise<std_msgs::Float32MultiArray>(o.ns + "/assist", 100);
    }
    std::set<std::string> topics;
    for (const auto& f : spec_.fields()) topics.insert(f.field->topic);
    for (const auto& t : topics) {
      Slot* slot = &slots_[t];  // map nodes stay put: the callback keeps the pointer
      slot->topic = t;
      boost::function<void(const ::ros::MessageEvent<topic_tools::ShapeShifter const>&)> cb =
          [this, slot](const ::ros::MessageEvent<topic_tools::ShapeShifter const>& e) { on_message(*slot, e); };
      subs_.push_back(nh.subscribe<topic_tools::ShapeShifter>(t, uint32_t(o.queue), cb));
    }
    if (grasp_mode_) {
      boost::function<void(const sensor_msgs::Image::ConstPtr&)> img = [this](const sensor_msgs::Image::ConstPtr& m) {
        on_image(*m);
      };
      subs_.push_back(nh.subscribe<sensor_msgs::Image>(spec_.depth.image, uint32_t(o.queue), img));
      if (!spec_.depth.camera_info.empty()) {
        boost::function<void(const sensor_msgs::CameraInfo::ConstPtr&)> info =
            [this](const sensor_msgs::CameraInfo::ConstPtr& m) { on_info(*m); };
        subs_.push_back(nh.subscribe<sensor_msgs::CameraInfo>(spec_.depth.camera_info, 10, info));
      }
    }
    boost::function<void(const std_msgs::Empty::ConstPtr&)> reset = [this](const std_msgs::Empty::ConstPtr&) { on_reset(); };
    subs_.push_back(nh.subscribe<std_msgs::Empty>(o.ns + "/reset", 10, reset));
    timer_ = nh.createWallTimer(::ros::WallDuration(0.005), [this](const ::ros::WallTimerEvent&) { drain(); });
    ROS_INFO("teleintent_ros: %s run %s, %zu objects, %zu input topics%s, publishing %s/%s and %s/markers",
             run_model_kind(o.run_dir).c_str(), o.run_dir.c_str(), scene_.objects.size(), topics.size(),
             grasp_mode_ ? (" + " + spec_.depth.image).c_str() : "", o.ns.c_str(), grasp_mode_ ? "grasp" : "target",
             o.ns.c_str());
  }

  void write_stats() const {
    if (o_.stats.empty()) return;
    std::vector<double> lat = latency_us_;
    std::sort(lat.begin(), lat.end());
    auto q = [&](double f) { return lat.empty() ? 0.0 : lat[std::min(lat.size() - 1, size_t(f * double(lat.size())))]; };
    const json::Json stats = {{"samples", published_},
                              {"stale", stale_},
                              {"latency_us",
                               {{"p50", json::number(q(0.5), 1)},
                                {"p90", json::number(q(0.9), 1)},
                                {"p99", json::number(q(0.99), 1)},
                                {"max", json::number(lat.empty() ? 0.0 : lat.back(), 1)}}}};
    write_file_atomic(o_.stats, json::text(stats));
  }

 private:
  void reset_models() {
    if (target_) target_->reset(scene_);
    if (assist_) assist_->reset(scene_);
    if (grasp_) grasp_->reset();
  }

  void on_reset() {
    reset_models();
    pending_.clear();
    for (auto& h : history_) h.clear();
    frames_.clear();
    t0_ = NAN;
    sample_ = 0;
    has_prev_ = false;
    ROS_INFO("teleintent_ros: reset");
  }

  double message_time(const ::ros::Time& stamp) const {
    return spec_.stamp == "header" && !stamp.isZero() ? stamp.toSec() : ::ros::Time::now().toSec();
  }

  // The stored-image camera to a grasp predictor on camera hand features.
  void give_camera() {
    if (!grasp_ || !grasp_->needs_camera()) return;
    camera_.grasp.width = camera_.grasp.height = spec_.depth.image_size;
    try {
      grasp_->set_camera(data::grasp_camera(camera_));
    } catch (const std::exception& e) {  // a callback must not throw into roscpp; frames stay held ("no camera")
      if (warned_.insert(std::string("set_camera:") + e.what()).second) ROS_ERROR("teleintent_ros: %s", e.what());
    }
  }

  void on_info(const sensor_msgs::CameraInfo& m) {
    const bool first = !have_K_;
    std::array<double, 9> K{};
    for (int i = 0; i < 9; ++i) K[size_t(i)] = m.K[size_t(i)];
    if (!(K[0] > 0 && K[4] > 0)) {
      if (warned_.insert("camera_info").second) ROS_ERROR("teleintent_ros: %s: camera info without focal lengths", spec_.depth.camera_info.c_str());
      return;
    }
    camera_.grasp.K = stored_intrinsics(K, int(m.width), int(m.height), spec_.depth);
    have_K_ = true;
    give_camera();
    if (first) drain();  // samples may have waited for the intrinsics
  }

  void on_image(const sensor_msgs::Image& m) {
    const size_t px = size_t(spec_.depth.image_size) * size_t(spec_.depth.image_size);
    Frame f{message_time(m.header.stamp), {}};
    if (frames_.size() >= 8) f.px = std::move(frames_.front().px), frames_.pop_front();  // reuse a buffer
    f.px.resize(px);
    const std::string err = depth_to_stored(m.encoding, m.is_bigendian != 0, int(m.width), int(m.height), m.step,
                                            m.data.data(), m.data.size(), spec_.depth, f.px.data());
    if (!err.empty()) {
      if (warned_.insert("image:" + err).second) ROS_ERROR("teleintent_ros: %s: %s", spec_.depth.image.c_str(), err.c_str());
      return;
    }
    if (!have_K_ && spec_.has_camera_K && spec_.depth.camera_info.empty()) {
      std::array<double, 9> K{};
      for (int i = 0; i < 9; ++i) K[size_t(i)] = spec_.K[size_t(i)];
      camera_.grasp.K = stored_intrinsics(K, int(m.width), int(m.height), spec_.depth);
      have_K_ = true;
      give_camera();
    }
    frames_.push_back(std::move(f));
    for (size_t i = frames_.size() - 1; i > 0 && frames_[i - 1].time > frames_[i].time; --i) std::swap(frames_[i - 1], frames_[i]);
    drain();
  }

  void on_message(Slot& slot, const ::ros::MessageEvent<topic_tools::ShapeShifter const>& e) {
    const auto& m = *e.getConstMessage();
    const ::ros::Time receipt = e.getReceiptTime();
    try {
      // The decoder is built from the first message's definition, again only when the type changes.
      if (!slot.decoder || slot.md5 != m.getMD5Sum()) {
        slot.decoder.reset();
        slot.decoder = std::make_unique<TopicDecoder>(spec_, slot.topic, m.getDataType(), m.getMessageDefinition(), o_.spec);
        slot.md5 = m.getMD5Sum();
      }
      buf_.resize(m.size());
      ::ros::serialization::OStream out(buf_.data(), uint32_t(buf_.size()));
      m.write(out);
      std::array<FieldValue, kNumFields> v{};
      const double t = slot.decoder->decode(buf_.data(), buf_.size(), receipt.toSec(), v);
      bool reference = false;
      for (FieldId id : slot.decoder->fields()) {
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
      if (warned_.insert(slot.topic + "|" + m.getDataType() + "|" + m.getMD5Sum()).second)
        ROS_ERROR("teleintent_ros: topic %s (%s): %s", slot.topic.c_str(), m.getDataType().c_str(), ex.what());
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

  const Frame* frame_at_or_before(double t) const {
    for (auto it = frames_.rbegin(); it != frames_.rend(); ++it)
      if (it->time <= t) return &*it;
    return nullptr;
  }

  bool companion(int i) const {
    return i != kHandPosition && !spec_field(spec_, FieldId(i)).empty() &&
           spec_field(spec_, FieldId(i)).topic != spec_.hand.position.topic;
  }

  bool ready(const Pending& p) const {
    if (o_.sync_wait <= 0) return true;
    if ((::ros::Time::now() - p.receipt).toSec() >= o_.sync_wait) return true;
    for (int i = 0; i < kNumFields; ++i) {
      if (!companion(i)) continue;
      const auto& h = history_[i];
      if (h.empty() || h.back().time < p.stamp) return false;
    }
    if (grasp_mode_ && (frames_.empty() || frames_.back().time < p.stamp || !have_K_)) return false;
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
      if (!companion(i)) continue;
      const FieldValue* v = at_or_before(i, p.stamp);
      if (!v || p.stamp - v->time > spec_.max_age) {
        fresh = false;
        continue;
      }
      latest[size_t(i)] = *v;
    }
    const Frame* frame = nullptr;
    if (grasp_mode_) {
      frame = frame_at_or_before(p.stamp);
      if (!frame || p.stamp - frame->time > spec_.max_age || !have_K_) fresh = false;
    }
    if (std::isnan(t0_)) t0_ = p.stamp;
    const double t = p.stamp - t0_;  // the predictor sees time since the first sample (as a stored episode)
    runtime::HandSample s;
    if (fresh) {
      s = assemble(spec_, latest, t);
      if (const double v = latest[kHandTracked].v[0]; !spec_.hand.tracked.empty() && v != 0 && v != 1 && !warned_tracked_) {
        warned_tracked_ = true;
        ROS_WARN("teleintent_ros: hand.tracked is %g, expected a tracking flag 0 or 1; such samples count as untracked",
                 v);
      }
      if (spec_.hand.velocity.empty()) {
        // no velocity topic: backward differences (the node cannot look ahead)
        if (has_prev_ && t > prev_.time)
          for (int j = 0; j < 3; ++j) s.velocity[j] = float((s.position[j] - prev_.position[j]) / (t - prev_.time));
        prev_ = s, has_prev_ = true;
      }
    }
    if (grasp_mode_) {
      const int64_t N = spec_.depth.image_size;
      const auto& pr = fresh ? grasp_->step(s, frame->px.data(), N, N) : grasp_->missing(t);
      // markers: the palm arrow only for a fresh prediction; a held one lifts its ellipses with the latest frame
      publish_grasp(pr, p, pr.stale ? nullptr : &s, fresh ? frame : frames_.empty() ? nullptr : &frames_.back());
    } else {
      const auto& pr = fresh ? target_->step(s) : target_->missing(t);
      if (assist_) publish_assist(fresh ? assist_->step(pr, s) : assist_->missing(pr, t), t);
      publish_target(pr, p, pr.stale ? nullptr : &s);
    }
  }

  // Before the target message, so the command leaves as early as possible.
  void publish_assist(const assist::AssistCommand& c, double t) {
    geometry_msgs::Twist tw;
    tw.linear.x = c.u.x;
    tw.linear.y = c.u.y;
    cmd_pub_.publish(tw);
    assist_msg_.data = {float(sample_),     float(t),           float(c.object),    float(c.alpha),
                        float(c.u_operator.x), float(c.u_operator.y), float(c.u_robot.x), float(c.u_robot.y),
                        float(c.u.x),        float(c.u.y)};
    assist_pub_.publish(assist_msg_);
  }

  void header(int values, const runtime::TargetPrediction* tp, const runtime::GraspPrediction* gp) {
    const bool stale = tp ? tp->stale : gp->stale;
    const auto reason = tp ? tp->reason : gp->reason;
    msg_.layout.data_offset = uint32_t(values);
    msg_.data[0] = float(sample_);
    msg_.data[1] = float(tp ? tp->time : gp->time);
    msg_.data[2] = stale ? 1.f : 0.f;
    msg_.data[3] = float(int(reason));
    stale_ += stale;
  }

  void send(const Pending& p) {
    const double latency_us = (::ros::Time::now() - p.receipt).toSec() * 1e6;
    msg_.data[4] = float(latency_us / 1000);
    out_pub_.publish(msg_);
    latency_us_.push_back(latency_us);
    ++published_;
    ++sample_;
  }

  void publish_target(const runtime::TargetPrediction& pr, const Pending& p, const runtime::HandSample* s) {
    const int K = pr.K;
    msg_.layout.dim.resize(2);
    msg_.layout.dim[0].label = "model";  // 0 Beta-LSTM, 1 goal-posterior baseline, 2 blended MLP
    msg_.layout.dim[0].size = 3;
    msg_.layout.dim[0].stride = uint32_t(3 * K);
    msg_.layout.dim[1].label = "object";
    msg_.layout.dim[1].size = uint32_t(K);
    msg_.layout.dim[1].stride = uint32_t(K);
    msg_.data.resize(size_t(kHeaderValues + 3 * K));
    header(kHeaderValues, &pr, nullptr);
    for (int k = 0; k < K; ++k) {
      msg_.data[size_t(kHeaderValues + k)] = float(pr.lstm_p[size_t(k)]);
      msg_.data[size_t(kHeaderValues + K + k)] = float(pr.baseline_p[size_t(k)]);
      msg_.data[size_t(kHeaderValues + 2 * K + k)] = float(pr.blended_p[size_t(k)]);
    }
    msg_.data[5] = float(pr.alpha);
    msg_.data[6] = float(pr.beta);
    msg_.data[7] = float(pr.choice);
    send(p);
    if (marker_pub_.getNumSubscribers() > 0) {
      std::vector<double> prob(pr.blended_p.begin(), pr.blended_p.begin() + K);
      publish_markers(prob, &pr, nullptr, s, nullptr,
                      pr.stale ? std::string("stale: ") + runtime::stale_reason_name(pr.reason) : "target " + std::to_string(pr.choice));
    }
  }

  void publish_grasp(const runtime::GraspPrediction& pr, const Pending& p, const runtime::HandSample* s, const Frame* f) {
    const int M = pr.mixture.components();
    msg_.layout.dim.resize(2);
    msg_.layout.dim[0].label = "component";
    msg_.layout.dim[0].size = uint32_t(M);
    msg_.layout.dim[0].stride = uint32_t(5 * M);
    msg_.layout.dim[1].label = "weight,mu_u,mu_v,sd_u,sd_v";
    msg_.layout.dim[1].size = 5;
    msg_.layout.dim[1].stride = 5;
    msg_.data.resize(size_t(kGraspHeaderValues + 5 * M));
    header(kGraspHeaderValues, nullptr, &pr);
    const int segment = pr.steps > 0 && have_K_ ? baselines::segment_from_pixel(camera_, pr.mean[0], pr.mean[1]) : -1;
    const float head[8] = {float(pr.mean[0]), float(pr.mean[1]), float(pr.top[0]), float(pr.top[1]),
                           float(pr.palm[0]), float(pr.palm[1]), float(pr.palm[2]), float(segment)};
    for (int i = 0; i < 8; ++i) msg_.data[size_t(5 + i)] = head[i];
    double wmax = -1e300, wsum = 0;
    for (int k = 0; k < M; ++k) wmax = std::max(wmax, pr.mixture.logits[size_t(k)]);
    for (int k = 0; k < M; ++k) wsum += std::exp(pr.mixture.logits[size_t(k)] - wmax);
    for (int k = 0; k < M; ++k) {
      float* c = &msg_.data[size_t(kGraspHeaderValues + 5 * k)];
      c[0] = float(std::exp(pr.mixture.logits[size_t(k)] - wmax) / wsum);
      c[1] = float(pr.mixture.mean[size_t(2 * k)]), c[2] = float(pr.mixture.mean[size_t(2 * k + 1)]);
      c[3] = float(pr.mixture.scale[size_t(2 * k)]), c[4] = float(pr.mixture.scale[size_t(2 * k + 1)]);
    }
    send(p);
    if (o_.on_object) publish_on_object(pr, f);
    if (marker_pub_.getNumSubscribers() > 0) {
      // objects: 1 for the object of the mean's segment
      std::vector<double> prob(scene_.objects.size(), 0.0);
      if (segment >= 0) prob[size_t(segment / 2)] = 1;
      const std::string text = pr.stale ? std::string("stale: ") + runtime::stale_reason_name(pr.reason)
                               : segment < 0 ? std::string("grasp: no object")
                                             : "grasp: object " + std::to_string(segment / 2) + (segment % 2 ? " side" : " top");
      publish_markers(prob, nullptr, &pr, s, f, text);
    }
  }

  // <ns>/grasp_on_object: [sample, time, stale, u, v, segment, x, y, z] of
  // the on-object point (NaN pixel and point, segment -1 while it has none).
  // `sample` is the grasp message's (send() has counted it already).
  void publish_on_object(const runtime::GraspPrediction& pr, const Frame* f) {
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const double u = pr.on_object[0], v = pr.on_object[1];
    const bool have = std::isfinite(u) && std::isfinite(v) && have_K_;
    std::array<double, 3> w{nan, nan, nan};
    double z = 0;
    if (have && !lift(u, v, f, w, z)) w = {nan, nan, nan};
    const int segment = have ? baselines::segment_from_pixel(camera_, u, v) : -1;
    on_object_msg_.data = {float(sample_ - 1), float(pr.time), pr.stale ? 1.f : 0.f, have ? float(u) : nan,
                           have ? float(v) : nan, float(segment), float(w[0]), float(w[1]), float(w[2])};
    on_object_pub_.publish(on_object_msg_);
  }

  // The on-object point as a yellow sphere; DELETE while it has none or it does not lift.
  visualization_msgs::Marker on_object_marker(const runtime::GraspPrediction& gp, const Frame* f,
                                              visualization_msgs::Marker m) const {
    std::array<double, 3> w{};
    double z = 0;
    if (!std::isfinite(gp.on_object[0]) || !std::isfinite(gp.on_object[1]) || !lift(gp.on_object[0], gp.on_object[1], f, w, z)) {
      m.action = visualization_msgs::Marker::DELETE;
      return m;
    }
    m.pose.position.x = w[0], m.pose.position.y = w[1], m.pose.position.z = w[2];
    m.scale.x = m.scale.y = m.scale.z = 0.015;
    m.color.r = 1, m.color.g = 0.9f, m.color.b = 0.1f;
    return m;
  }

  // Stored pixel (u, v) -> a world point on the objects (camera ray vs the
  // cylinders), else at the frame's depth; false when neither exists.
  bool lift(double u, double v, const Frame* f, std::array<double, 3>& w, double& z) const {
    const auto& K = camera_.grasp.K;
    const auto& T = camera_.grasp.T_world_cam;
    const double dc[3] = {(u - K[2]) / K[0], (v - K[5]) / K[4], 1.0};
    const std::array<double, 3> o{T[3], T[7], T[11]};
    const std::array<double, 3> d{T[0] * dc[0] + T[1] * dc[1] + T[2] * dc[2], T[4] * dc[0] + T[5] * dc[1] + T[6] * dc[2],
                                  T[8] * dc[0] + T[9] * dc[1] + T[10] * dc[2]};
    const auto hit = baselines::ray_cylinders(o, d, scene_.objects);
    if (hit.segment >= 0) {
      z = hit.t;  // d has unit optical-axis component: t is the depth
    } else {
      const int64_t N = spec_.depth.image_size, i = int64_t(v), j = int64_t(u);
      if (!f || i < 0 || j < 0 || i >= N || j >= N || f->px[size_t(i * N + j)] == 0) return false;
      z = f->px[size_t(i * N + j)] / 1000.0;
    }
    for (int k = 0; k < 3; ++k) w[size_t(k)] = o[size_t(k)] + z * d[size_t(k)];
    return true;
  }

  void publish_markers(const std::vector<double>& prob, const runtime::TargetPrediction* tp,
                       const runtime::GraspPrediction* gp, const runtime::HandSample* s, const Frame* f,
                       const std::string& text) {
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
      const auto col = probability_colour(prob[k]);
      m.color.r = col[0], m.color.g = col[1], m.color.b = col[2];
      m.color.a = gp ? 0.5f : 0.85f;
      arr.markers.push_back(m);
    }
    if (tp && scene_.has_line) {
      // Beta(alpha, beta) density over the object line, drawn as height above it (0.1 m at the peak)
      auto m = base("beta_density", 0, visualization_msgs::Marker::LINE_STRIP);
      m.scale.x = 0.005;
      m.color.r = 1, m.color.g = 0.8f, m.color.b = 0.1f;
      constexpr int n = 60;
      std::array<double, n> dens{};
      double top = 1e-12;
      for (int i = 0; i < n; ++i) {
        const double x = (i + 0.5) / n;
        dens[size_t(i)] = std::exp(dist::beta_log_pdf(x, tp->alpha, tp->beta));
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
    if (gp && gp->steps > 0 && have_K_) {
      // each mixture component as a flat ellipse (+-1 sd) facing the camera, opacity by weight
      const int M = gp->mixture.components();
      double wmax = -1e300, wsum = 0;
      for (int k = 0; k < M; ++k) wmax = std::max(wmax, gp->mixture.logits[size_t(k)]);
      for (int k = 0; k < M; ++k) wsum += std::exp(gp->mixture.logits[size_t(k)] - wmax);
      for (int k = 0; k < M; ++k) {
        std::array<double, 3> w{};
        double z = 0;
        auto m = base("grasp_mixture", k, visualization_msgs::Marker::CYLINDER);
        if (!lift(gp->mixture.mean[size_t(2 * k)], gp->mixture.mean[size_t(2 * k + 1)], f, w, z)) {
          m.action = visualization_msgs::Marker::DELETE;
          arr.markers.push_back(m);
          continue;
        }
        m.pose.position.x = w[0], m.pose.position.y = w[1], m.pose.position.z = w[2];
        m.pose.orientation.x = cam_q_[0], m.pose.orientation.y = cam_q_[1], m.pose.orientation.z = cam_q_[2];
        m.pose.orientation.w = cam_q_[3];
        const auto& K = camera_.grasp.K;
        m.scale.x = 2 * gp->mixture.scale[size_t(2 * k)] * z / K[0];
        m.scale.y = 2 * gp->mixture.scale[size_t(2 * k + 1)] * z / K[4];
        m.scale.z = 0.002;
        const double wk = std::exp(gp->mixture.logits[size_t(k)] - wmax) / wsum;
        m.color.r = 1, m.color.g = 0.3f, m.color.b = 0.9f;
        m.color.a = float(0.15 + 0.75 * wk);
        arr.markers.push_back(m);
      }
      if (o_.on_object) arr.markers.push_back(on_object_marker(*gp, f, base("grasp_on_object", 0, visualization_msgs::Marker::SPHERE)));
    }
    if (s) {
      auto m = base("palm_normal", 0, visualization_msgs::Marker::ARROW);
      const auto p = spec_.hand_frame.to_world(s->position, true);
      // the grasp predictor's palm normal (world); else the measured one
      const auto n = gp ? std::array<double, 3>{gp->palm[0], gp->palm[1], gp->palm[2]}
                        : spec_.hand_frame.to_world(s->palm_normal, false);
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
    txt.text = text;
    arr.markers.push_back(txt);
    marker_pub_.publish(arr);
  }

  NodeOptions o_;
  RosSpec spec_;
  bool grasp_mode_ = false;
  std::unique_ptr<runtime::TargetPredictor> target_;
  std::unique_ptr<runtime::GraspPredictor> grasp_;
  data::Scene scene_;
  data::Episode camera_;  // scene, stored K and camera pose: segment_from_pixel
  bool have_K_ = false;
  std::array<double, 4> cam_q_{0, 0, 0, 1};
  ::ros::Publisher out_pub_, marker_pub_, cmd_pub_, assist_pub_, on_object_pub_;
  std::unique_ptr<assist::RuntimeAssist> assist_;
  std_msgs::Float32MultiArray assist_msg_, on_object_msg_;
  std::vector<::ros::Subscriber> subs_;
  ::ros::WallTimer timer_;
  std::map<std::string, Slot> slots_;  // per subscribed topic
  std::set<std::string> warned_;
  bool warned_tracked_ = false;  // a hand.tracked value other than 0 or 1 was reported
  std::array<std::deque<FieldValue>, kNumFields> history_;
  std::deque<Frame> frames_;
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
  Node node(o);
  ::ros::NodeHandle nh;
  node.connect(nh);
  ::ros::spin();
  node.write_stats();
  return 0;
}

}  // namespace teleintent::ros1
