// ajar_ros_node: the ROS 1 adapter over ajar::DoorPerception (issue 35). A thin layer: messages in
// (synchronised image + depth or right image + camera_info), DoorPerception::Process, messages out.
// Every algorithm is the library's; docs/ros.md lists the topics and parameters and maps them to ROS 2.
//
//   ajar_ros_node image:=/camera/color/image_raw depth:=/camera/aligned_depth/image_raw
//                 camera_info:=/camera/color/camera_info _detector_profile:=fast
#include <message_filters/subscriber.h>
#include <message_filters/sync_policies/approximate_time.h>
#include <message_filters/sync_policies/exact_time.h>
#include <message_filters/synchronizer.h>
#include <ros/ros.h>
#include <std_msgs/String.h>

#include <boost/bind/bind.hpp>
#include <chrono>
#include <cstdio>
#include <type_traits>
#include <memory>
#include <optional>

#include "ajar/core/rig.hpp"
#include "ajar/perception/door_perception.hpp"
#include "ajar_ros/convert.hpp"

namespace {

using sensor_msgs::CameraInfo;
using sensor_msgs::Image;

/// The node's parameters (private namespace ~), read once at start.
struct NodeParams {
  std::string mode = "rgbd";  ///< rgbd | stereo | mono
  std::string rig;            ///< rig file; empty = from camera_info (+ camera_height_m, gravity_in_camera)
  std::optional<double> camera_height_m;
  std::vector<double> gravity_in_camera{0.0, 1.0, 0.0};
  std::string detector_profile = "default";
  std::string model_dir;
  std::string frame_id;       ///< empty = the image's header.frame_id
  int queue_size = 2;         ///< per subscriber and synchroniser; 1-2 = process the newest, drop the rest
  bool approximate_sync = true;
  double sync_slop_s = 0.01;
  bool draw = false;          ///< publish ~image_annotated
  std::string hinge = "auto"; ///< stereo: door hinge side
};

class PerceptionNode {
 public:
  PerceptionNode(ros::NodeHandle& nh, ros::NodeHandle& pnh) : nh_(nh), pnh_(pnh) {
    NodeParams& p = params_;
    pnh.param("mode", p.mode, p.mode);
    pnh.param("rig", p.rig, p.rig);
    double h = 0;
    if (pnh.getParam("camera_height_m", h)) p.camera_height_m = h;
    pnh.param("gravity_in_camera", p.gravity_in_camera, p.gravity_in_camera);
    pnh.param("detector_profile", p.detector_profile, p.detector_profile);
    pnh.param("model_dir", p.model_dir, p.model_dir);
    pnh.param("frame_id", p.frame_id, p.frame_id);
    pnh.param("queue_size", p.queue_size, p.queue_size);
    pnh.param("approximate_sync", p.approximate_sync, p.approximate_sync);
    pnh.param("sync_slop_s", p.sync_slop_s, p.sync_slop_s);
    pnh.param("draw", p.draw, p.draw);
    pnh.param("hinge", p.hinge, p.hinge);
    if (p.mode != "rgbd" && p.mode != "stereo" && p.mode != "mono")
      throw std::invalid_argument("~mode '" + p.mode + "': expected rgbd, stereo or mono");
    if (p.gravity_in_camera.size() != 3) throw std::invalid_argument("~gravity_in_camera: expected [x, y, z]");
    if (p.queue_size < 1) throw std::invalid_argument("~queue_size must be >= 1");
    if (!p.rig.empty()) {
      std::vector<std::string> warnings;
      base_rig_ = ajar::LoadRig(p.rig, &warnings);
      for (const auto& w : warnings) ROS_WARN("%s", w.c_str());
      rig_from_file_ = true;
    }
    if (p.camera_height_m) base_rig_.camera_height_m = p.camera_height_m;
    if (!rig_from_file_ || pnh.hasParam("gravity_in_camera"))
      base_rig_.gravity_in_camera = Eigen::Vector3d(p.gravity_in_camera[0], p.gravity_in_camera[1], p.gravity_in_camera[2]).normalized();

    task_pub_ = pnh.advertise<geometry_msgs::PoseWithCovarianceStamped>("task_frames", 10);
    result_pub_ = pnh.advertise<std_msgs::String>("result", 10);
    marker_pub_ = pnh.advertise<visualization_msgs::MarkerArray>("markers", 2);
    if (p.draw) picture_pub_ = pnh.advertise<Image>("image_annotated", 2);

    const int q = p.queue_size;
    image_sub_.subscribe(nh, "image", q);
    info_sub_.subscribe(nh, "camera_info", q);
    if (p.mode == "rgbd") {
      second_sub_.subscribe(nh, "depth", q);
    } else if (p.mode == "stereo") {
      second_sub_.subscribe(nh, "right/image", q);
      right_info_sub_.subscribe(nh, "right/camera_info", q);
    }
    Connect();
    ROS_INFO("ajar: mode %s, detector profile %s, rig %s; waiting for %s", p.mode.c_str(), p.detector_profile.c_str(),
             rig_from_file_ ? p.rig.c_str() : "from camera_info", nh.resolveName("image").c_str());
  }

  void Report() const {
    if (received_ == 0) return;
    // stderr, not ROS_INFO: at shutdown rosconsole may already be gone.
    std::fprintf(stderr, "ajar: %ld frames processed, %ld image messages dropped before processing (header.seq gaps: "
                 "%.1f %%), %ld failed; processing median %.1f ms, p90 %.1f ms\n",
                 processed_, dropped_, 100.0 * dropped_ / std::max<long>(1, dropped_ + received_), failed_, QuantileMs(0.5),
                 QuantileMs(0.9));
  }

 private:
  using Sync2Approx = message_filters::sync_policies::ApproximateTime<Image, Image, CameraInfo>;
  using Sync2Exact = message_filters::sync_policies::ExactTime<Image, Image, CameraInfo>;
  using Sync1Approx = message_filters::sync_policies::ApproximateTime<Image, CameraInfo>;
  using Sync1Exact = message_filters::sync_policies::ExactTime<Image, CameraInfo>;
  using Sync3Approx = message_filters::sync_policies::ApproximateTime<Image, Image, CameraInfo, CameraInfo>;
  using Sync3Exact = message_filters::sync_policies::ExactTime<Image, Image, CameraInfo, CameraInfo>;

  void OnMono(const sensor_msgs::ImageConstPtr& i, const sensor_msgs::CameraInfoConstPtr& c) { OnFrame(i, nullptr, c, nullptr); }
  void OnRgbd(const sensor_msgs::ImageConstPtr& i, const sensor_msgs::ImageConstPtr& d, const sensor_msgs::CameraInfoConstPtr& c) {
    OnFrame(i, d, c, nullptr);
  }
  void OnStereo(const sensor_msgs::ImageConstPtr& i, const sensor_msgs::ImageConstPtr& r, const sensor_msgs::CameraInfoConstPtr& c,
                const sensor_msgs::CameraInfoConstPtr& rc) {
    OnFrame(i, r, c, rc);
  }

  // One synchroniser of policy P over the subscribers, calling `cb` (ApproximateTime: within
  // ~sync_slop_s; ExactTime: equal stamps).
  template <class P, class Cb, class... Subs>
  void MakeSync(Cb cb, Subs&... subs) {
    auto s = std::make_shared<message_filters::Synchronizer<P>>(P(params_.queue_size), subs...);
    if constexpr (std::is_same_v<P, Sync1Approx> || std::is_same_v<P, Sync2Approx> || std::is_same_v<P, Sync3Approx>)
      s->setMaxIntervalDuration(ros::Duration(params_.sync_slop_s));
    s->registerCallback(cb);
    sync_ = s;
  }

  void Connect() {
    namespace ph = boost::placeholders;
    const bool approx = params_.approximate_sync;
    if (params_.mode == "mono") {
      auto cb = boost::bind(&PerceptionNode::OnMono, this, ph::_1, ph::_2);
      approx ? MakeSync<Sync1Approx>(cb, image_sub_, info_sub_) : MakeSync<Sync1Exact>(cb, image_sub_, info_sub_);
    } else if (params_.mode == "rgbd") {
      auto cb = boost::bind(&PerceptionNode::OnRgbd, this, ph::_1, ph::_2, ph::_3);
      approx ? MakeSync<Sync2Approx>(cb, image_sub_, second_sub_, info_sub_)
             : MakeSync<Sync2Exact>(cb, image_sub_, second_sub_, info_sub_);
    } else {
      auto cb = boost::bind(&PerceptionNode::OnStereo, this, ph::_1, ph::_2, ph::_3, ph::_4);
      approx ? MakeSync<Sync3Approx>(cb, image_sub_, second_sub_, info_sub_, right_info_sub_)
             : MakeSync<Sync3Exact>(cb, image_sub_, second_sub_, info_sub_, right_info_sub_);
    }
  }

  // The DoorPerception is made on the first frame: the rig may come from its camera_info, the
  // frame_id from its header.
  void Start(const Image& image, const CameraInfo& info, const CameraInfo* right_info) {
    ajar::Rig rig = base_rig_;
    if (!rig_from_file_) {
      std::optional<CameraInfo> right;
      if (right_info) right = *right_info;
      rig = ajar_ros::RigFromInfo(info, right, base_rig_, nh_.resolveName("camera_info"));
    }
    ajar::DoorPerceptionOptions po;
    po.model_dir = params_.model_dir;
    po.mode = params_.mode == "stereo" ? ajar::PerceptionMode::kStereo : ajar::PerceptionMode::kFeatures;
    if (params_.mode == "rgbd") po.features.sensor = ajar::features::SensorMode::kDepth;
    po.detector_profile = params_.detector_profile;
    po.frame_id = params_.frame_id.empty() ? image.header.frame_id : params_.frame_id;
    if (po.frame_id.empty()) po.frame_id = rig.left.name;
    po.stereo.axis.hinge = ajar::stereo::ParseHingeSide(params_.hinge);
    po.draw = params_.draw;
    perception_.emplace(rig, po);
    for (const auto& n : perception_->notes()) ROS_INFO("ajar: %s", n.c_str());
  }

  void OnFrame(const sensor_msgs::ImageConstPtr& image, const sensor_msgs::ImageConstPtr& second,
               const sensor_msgs::CameraInfoConstPtr& info, const sensor_msgs::CameraInfoConstPtr& right_info) {
    // header.seq counts the publisher's messages: a gap is frames dropped in the queues (or the
    // synchroniser) while an earlier frame was processed.
    if (last_seq_ && image->header.seq > *last_seq_ + 1) dropped_ += image->header.seq - *last_seq_ - 1;
    last_seq_ = image->header.seq;
    ++received_;
    const auto t0 = std::chrono::steady_clock::now();
    ajar::FrameResult result;
    try {
      if (!perception_) Start(*image, *info, right_info.get());
      ajar::PerceptionFrame frame;
      frame.image = nh_.resolveName("image");
      frame.t_s = ajar_ros::Seconds(image->header.stamp);
      frame.left_bgr = ajar_ros::ImageToBgr(*image, nh_.resolveName("image"));
      if (params_.mode == "rgbd") frame.depth_m = ajar_ros::DepthToMetres(*second, nh_.resolveName("depth"));
      if (params_.mode == "stereo") frame.right_bgr = ajar_ros::ImageToBgr(*second, nh_.resolveName("right/image"));
      ajar::PerceptionResult pr = perception_->Process(frame);
      for (const auto& n : pr.notes) ROS_INFO("ajar: %s", n.c_str());
      result = std::move(pr.frame);
      if (params_.draw && !pr.picture.empty()) picture_pub_.publish(ajar_ros::BgrToImage(pr.picture, image->header));
    } catch (const std::exception& e) {
      ++failed_;
      result = ajar::FrameResult{};
      result.image = nh_.resolveName("image");
      result.error = e.what();
      ROS_WARN_THROTTLE(5.0, "ajar: frame %u: %s", image->header.seq, e.what());
    }
    result.frame = static_cast<int>(image->header.seq);
    if (!result.extra.contains("t_s")) result.extra["t_s"] = ajar_ros::Seconds(image->header.stamp);
    // Poses first, the frame's ajar/1 line last: a subscriber that has the line has the poses.
    if (result.objects)
      for (const ajar::ObjectResult& o : *result.objects)
        if (o.class_name == "handle" && o.task_frame) task_pub_.publish(ajar_ros::PoseMsg(*o.task_frame, image->header));
    marker_pub_.publish(ajar_ros::MarkersFor(result, image->header));
    std_msgs::String line;
    line.data = ajar::ToJson(result).dump();
    result_pub_.publish(line);
    ++processed_;
    ms_.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    if (processed_ % 100 == 0) Report();
  }

  double QuantileMs(double q) const {
    if (ms_.empty()) return 0;
    std::vector<double> v = ms_;
    const auto k = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5);
    std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
    return v[k];
  }

  ros::NodeHandle& nh_;
  ros::NodeHandle& pnh_;
  NodeParams params_;
  ajar::Rig base_rig_;
  bool rig_from_file_ = false;
  std::optional<ajar::DoorPerception> perception_;
  message_filters::Subscriber<Image> image_sub_, second_sub_;
  message_filters::Subscriber<CameraInfo> info_sub_, right_info_sub_;
  std::shared_ptr<void> sync_;
  ros::Publisher task_pub_, result_pub_, marker_pub_, picture_pub_;
  std::optional<std::uint32_t> last_seq_;
  long received_ = 0, processed_ = 0, dropped_ = 0, failed_ = 0;
  std::vector<double> ms_;
};

}  // namespace

int main(int argc, char** argv) {
  ros::init(argc, argv, "ajar");
  ros::NodeHandle nh, pnh("~");
  try {
    PerceptionNode node(nh, pnh);
    ros::spin();
    node.Report();
  } catch (const std::exception& e) {
    ROS_FATAL("ajar: %s", e.what());
    return 1;
  }
  return 0;
}
