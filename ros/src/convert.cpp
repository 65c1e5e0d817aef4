// ROS 1 messages <-> ajar types (ajar_ros/convert.hpp).
#include "ajar_ros/convert.hpp"

#include <sensor_msgs/image_encodings.h>

#include <Eigen/Geometry>
#include <cmath>
#include <stdexcept>

#include "ajar/detect/detector.hpp"
#include "ajar/io/image_files.hpp"

namespace ajar_ros {

namespace enc = sensor_msgs::image_encodings;

namespace {

// cv_bridge checks step and size itself; a message whose data is shorter than step * height makes
// it read past the buffer, so that is checked first.
void RequireImageData(const sensor_msgs::Image& msg, const std::string& what) {
  if (msg.width == 0 || msg.height == 0) throw std::runtime_error(what + ": empty image (" + std::to_string(msg.width) + "x" + std::to_string(msg.height) + ")");
  if (static_cast<std::size_t>(msg.step) * msg.height > msg.data.size())
    throw std::runtime_error(what + ": image data holds " + std::to_string(msg.data.size()) + " bytes, step " +
                             std::to_string(msg.step) + " x height " + std::to_string(msg.height) + " needs " +
                             std::to_string(static_cast<std::size_t>(msg.step) * msg.height));
}

}  // namespace

cv::Mat ImageToBgr(const sensor_msgs::Image& msg, const std::string& what) {
  RequireImageData(msg, what);
  const std::string& e = msg.encoding;
  const bool colour = e == enc::BGR8 || e == enc::RGB8 || e == enc::BGRA8 || e == enc::RGBA8;
  const bool grey = e == enc::MONO8 || e == enc::MONO16;
  if (!colour && !grey)
    throw std::runtime_error(what + ": image encoding '" + e + "' is not a colour or grey image (expected bgr8, rgb8, bgra8, rgba8, mono8 or mono16)");
  try {
    // 16-bit grey scaled to 8 bits as the detector's and the image files' paths do (ajar::ToBgr8).
    if (e == enc::MONO16) return ajar::ToBgr8(cv_bridge::toCvShare(msg, boost::shared_ptr<void const>(), enc::MONO16)->image);
    return cv_bridge::toCvCopy(msg, enc::BGR8)->image;
  } catch (const cv_bridge::Exception& ex) {
    throw std::runtime_error(what + ": " + ex.what());
  }
}

cv::Mat DepthToMetres(const sensor_msgs::Image& msg, const std::string& what) {
  RequireImageData(msg, what);
  const std::string& e = msg.encoding;
  if (e != enc::TYPE_16UC1 && e != enc::MONO16 && e != enc::TYPE_32FC1)
    throw std::runtime_error(what + ": depth encoding '" + e + "' is not a depth image (expected 16UC1 millimetres or 32FC1 metres, REP-118)");
  try {
    cv_bridge::CvImageConstPtr p = cv_bridge::toCvShare(msg, boost::shared_ptr<void const>());
    return ajar::DepthToMetres(p->image);
  } catch (const cv_bridge::Exception& ex) {
    throw std::runtime_error(what + ": " + ex.what());
  }
}

sensor_msgs::Image BgrToImage(const cv::Mat& bgr, const std_msgs::Header& header) {
  if (bgr.type() != CV_8UC3) throw std::invalid_argument("BgrToImage: the image must be CV_8UC3");
  sensor_msgs::Image msg;
  cv_bridge::CvImage(header, enc::BGR8, bgr).toImageMsg(msg);
  return msg;
}

sensor_msgs::Image DepthToImage16(const cv::Mat& depth_m, const std_msgs::Header& header) {
  if (depth_m.type() != CV_32FC1) throw std::invalid_argument("DepthToImage16: the depth must be CV_32FC1 metres");
  // The millimetres the _depth.png files hold (ajar::DepthToMillimetres16, as SaveDepthPngMm).
  const cv::Mat mm = ajar::DepthToMillimetres16(depth_m);
  sensor_msgs::Image msg;
  cv_bridge::CvImage(header, enc::TYPE_16UC1, mm).toImageMsg(msg);
  return msg;
}

ajar::PinholeCamera CameraFromInfo(const sensor_msgs::CameraInfo& msg, const std::string& what) {
  ajar::PinholeCamera cam;
  cam.width = static_cast<int>(msg.width);
  cam.height = static_cast<int>(msg.height);
  cam.fx = msg.K[0];
  cam.cx = msg.K[2];
  cam.fy = msg.K[4];
  cam.cy = msg.K[5];
  cam.name = msg.header.frame_id.empty() ? "camera" : msg.header.frame_id;
  if (msg.width > static_cast<unsigned>(ajar::kMaxImageSidePx) || msg.height > static_cast<unsigned>(ajar::kMaxImageSidePx))
    throw std::runtime_error(what + ": camera_info size " + std::to_string(msg.width) + "x" + std::to_string(msg.height) + " is not a camera's");
  bool any = false;
  for (double d : msg.D) any = any || d != 0.0;
  try {
    cam.model = msg.distortion_model.empty() || !any ? ajar::DistortionModel::kNone : ajar::ParseDistortionModel(msg.distortion_model);
    if (cam.model != ajar::DistortionModel::kNone) cam.distortion.assign(msg.D.begin(), msg.D.end());
    if (msg.K[1] != 0.0) throw std::invalid_argument("K has skew (entry 0,1 must be 0)");
    cam.Validate();
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(what + ": camera_info: " + e.what());
  }
  return cam;
}

sensor_msgs::CameraInfo InfoFromCamera(const ajar::PinholeCamera& camera, const std_msgs::Header& header) {
  sensor_msgs::CameraInfo msg;
  msg.header = header;
  msg.width = static_cast<unsigned>(camera.width);
  msg.height = static_cast<unsigned>(camera.height);
  msg.K = {camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1};
  msg.R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  msg.P = {camera.fx, 0, camera.cx, 0, 0, camera.fy, camera.cy, 0, 0, 0, 1, 0};
  msg.distortion_model = camera.model == ajar::DistortionModel::kRational ? "rational_polynomial" : "plumb_bob";
  msg.D = camera.distortion;
  msg.D.resize(camera.model == ajar::DistortionModel::kRational ? 8 : 5, 0.0);
  if (camera.model == ajar::DistortionModel::kNone) std::fill(msg.D.begin(), msg.D.end(), 0.0);
  return msg;
}

sensor_msgs::CameraInfo RightInfoFromRig(const ajar::Rig& rig, const std_msgs::Header& header) {
  if (!rig.right || !rig.right_from_left) throw std::invalid_argument("RightInfoFromRig: the rig has no right camera");
  sensor_msgs::CameraInfo msg = InfoFromCamera(*rig.right, header);
  // Left rectified frame = the left camera (R_l = I); the right camera rotated onto it:
  // p_rect = R_r p_right with R_r = R_rl^T, and p_rect = p_left + t, t = R_r t_rl.
  const Eigen::Matrix3d r_rl = rig.right_from_left->linear();
  const Eigen::Matrix3d r_r = r_rl.transpose();
  const Eigen::Vector3d t = r_r * rig.right_from_left->translation();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) msg.R[3 * i + j] = r_r(i, j);
  const ajar::PinholeCamera& c = *rig.right;
  msg.P = {c.fx, 0, c.cx, c.fx * t.x() + c.cx * t.z(), 0, c.fy, c.cy, c.fy * t.y() + c.cy * t.z(), 0, 0, 1, t.z()};
  return msg;
}

ajar::Rig RigFromInfo(const sensor_msgs::CameraInfo& left, const std::optional<sensor_msgs::CameraInfo>& right,
                      const ajar::Rig& base, const std::string& what) {
  ajar::Rig rig = base;
  rig.left = CameraFromInfo(left, what + " (left)");
  rig.right.reset();
  rig.right_from_left.reset();
  if (right) {
    rig.right = CameraFromInfo(*right, what + " (right)");
    auto rot = [](const boost::array<double, 9>& r) {
      Eigen::Matrix3d m;
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) m(i, j) = r[3 * i + j];
      return m;
    };
    const Eigen::Matrix3d r_l = rot(left.R), r_r = rot(right->R);
    for (const auto* m : {&r_l, &r_r})
      if (!((*m) * m->transpose()).isIdentity(1e-6) || std::abs(m->determinant() - 1.0) > 1e-6)
        throw std::runtime_error(what + ": camera_info R is not a rotation");
    const auto& p = right->P;
    if (!(p[0] > 0) || !(p[5] > 0)) throw std::runtime_error(what + " (right): camera_info P has no focal length");
    const double tz = p[11];
    const Eigen::Vector3d t((p[3] - p[2] * tz) / p[0], (p[7] - p[6] * tz) / p[5], tz);
    Eigen::Isometry3d right_from_left = Eigen::Isometry3d::Identity();
    right_from_left.linear() = r_r.transpose() * r_l;
    right_from_left.translation() = r_r.transpose() * t;
    rig.right_from_left = right_from_left;
  }
  try {
    rig.Validate();
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(what + ": " + e.what());
  }
  return rig;
}

ajar::LaserScan ScanFromMsg(const sensor_msgs::LaserScan& msg) {
  ajar::LaserScan s;
  s.angle_min_rad = msg.angle_min;
  s.angle_increment_rad = msg.angle_increment;
  s.range_min_m = msg.range_min;
  s.range_max_m = msg.range_max;
  s.ranges_m.assign(msg.ranges.begin(), msg.ranges.end());
  return s;
}

sensor_msgs::LaserScan MsgFromScan(const ajar::LaserScan& scan, const std_msgs::Header& header) {
  sensor_msgs::LaserScan msg;
  msg.header = header;
  msg.angle_min = static_cast<float>(scan.angle_min_rad);
  msg.angle_increment = static_cast<float>(scan.angle_increment_rad);
  msg.angle_max = static_cast<float>(scan.AngleRad(scan.ranges_m.empty() ? 0 : scan.ranges_m.size() - 1));
  msg.range_min = static_cast<float>(scan.range_min_m);
  msg.range_max = static_cast<float>(std::min(scan.range_max_m, 1e30));
  msg.ranges.assign(scan.ranges_m.begin(), scan.ranges_m.end());
  return msg;
}

geometry_msgs::PoseWithCovarianceStamped PoseMsg(const ajar::PoseWithCovariance& pose, const std_msgs::Header& header) {
  geometry_msgs::PoseWithCovarianceStamped m;
  m.header = header;
  m.header.frame_id = pose.frame_id;
  m.pose.pose.position.x = pose.position.x();
  m.pose.pose.position.y = pose.position.y();
  m.pose.pose.position.z = pose.position.z();
  const Eigen::Quaterniond q = pose.orientation.normalized();
  m.pose.pose.orientation.x = q.x();
  m.pose.pose.orientation.y = q.y();
  m.pose.pose.orientation.z = q.z();
  m.pose.pose.orientation.w = q.w();
  m.pose.covariance.fill(0.0);
  if (pose.covariance) {
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) m.pose.covariance[6 * i + j] = (*pose.covariance)(i, j);
  } else {
    m.pose.covariance[0] = -1.0;
  }
  return m;
}

namespace {

geometry_msgs::Point Pt(const Eigen::Vector3d& p) {
  geometry_msgs::Point g;
  g.x = p.x();
  g.y = p.y();
  g.z = p.z();
  return g;
}

visualization_msgs::Marker Base(const std_msgs::Header& header, int id, int type, float r, float g, float b) {
  visualization_msgs::Marker m;
  m.header = header;
  m.ns = "ajar";
  m.id = id;
  m.type = type;
  m.action = visualization_msgs::Marker::ADD;
  m.pose.orientation.w = 1.0;
  m.color.r = r;
  m.color.g = g;
  m.color.b = b;
  m.color.a = 1.0f;
  return m;
}

}  // namespace

visualization_msgs::MarkerArray MarkersFor(const ajar::FrameResult& frame, const std_msgs::Header& header, double axis_length_m) {
  visualization_msgs::MarkerArray out;
  visualization_msgs::Marker clear;
  clear.header = header;
  clear.ns = "ajar";
  clear.action = visualization_msgs::Marker::DELETEALL;
  out.markers.push_back(clear);
  if (!frame.objects) return out;
  int id = 0;
  for (const ajar::ObjectResult& o : *frame.objects) {
    if (o.class_name != "handle") continue;
    std_msgs::Header h = header;
    if (o.task_frame) {
      h.frame_id = o.task_frame->frame_id;
      const Eigen::Isometry3d T = o.task_frame->Isometry();
      const float colours[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
      for (int a = 0; a < 3; ++a) {
        visualization_msgs::Marker m = Base(h, id++, visualization_msgs::Marker::ARROW, colours[a][0], colours[a][1], colours[a][2]);
        m.points = {Pt(T.translation()), Pt(T.translation() + axis_length_m * T.linear().col(a))};
        m.scale.x = 0.006;  // shaft diameter, m
        m.scale.y = 0.012;  // head diameter
        m.scale.z = 0.015;  // head length
        out.markers.push_back(m);
      }
    }
    for (const auto& [p, r, g, b] : {std::tuple{o.p1, 1.0f, 0.0f, 0.0f}, std::tuple{o.p2, 0.0f, 0.3f, 1.0f}}) {
      if (!p) continue;
      visualization_msgs::Marker m = Base(h, id++, visualization_msgs::Marker::SPHERE, r, g, b);
      m.pose.position = Pt(*p);
      m.scale.x = m.scale.y = m.scale.z = 0.02;
      out.markers.push_back(m);
    }
    if (o.p1 && o.v1) {
      visualization_msgs::Marker m = Base(h, id++, visualization_msgs::Marker::ARROW, 1, 1, 1);
      m.points = {Pt(*o.p1), Pt(*o.p1 + 0.15 * *o.v1)};
      m.scale.x = 0.005;
      m.scale.y = 0.01;
      m.scale.z = 0.02;
      out.markers.push_back(m);
    }
    const std::optional<Eigen::Vector3d> at = o.task_frame ? std::optional(o.task_frame->position) : o.p1;
    if (at) {
      visualization_msgs::Marker m = Base(h, id++, visualization_msgs::Marker::TEXT_VIEW_FACING, 1, 1, 0.2f);
      m.pose.position = Pt(*at - Eigen::Vector3d(0, 0.06, 0));  // above the handle (optical y is down)
      m.scale.z = 0.03;  // text height, m
      m.text = o.type.value_or("handle") + (o.turn && !o.turn->empty() ? " " + *o.turn : "") + (o.status ? " " + *o.status : "");
      out.markers.push_back(m);
    }
  }
  return out;
}

double Seconds(const ros::Time& t) { return static_cast<double>(t.sec) + 1e-9 * static_cast<double>(t.nsec); }

}  // namespace ajar_ros
