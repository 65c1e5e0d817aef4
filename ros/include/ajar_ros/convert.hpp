// ROS 1 messages <-> ajar types (issue 35): the adapter's whole vocabulary, used by the node
// (ajar_ros_node), the bag reader and writer (ajar_ros/bag.hpp) and their tests. Conventions are
// ROS's (REP-103 / REP-104): images in the camera's optical frame, header.frame_id = the camera's
// frame, depth as 16UC1 millimetres or 32FC1 metres, stereo baselines in the right camera_info's
// projection matrix (P[3] = -fx * baseline); ajar's poses already are PoseWithCovarianceStamped-
// shaped (frame_id, position, orientation, row-major 6x6 over x y z and rotations about X Y Z).
//
// This header includes ROS message headers: it belongs to the optional ajar_ros library, never to
// ajar::ajar (whose public headers stay free of ROS).
#pragma once

#include <cv_bridge/cv_bridge.h>
#include <geometry_msgs/PoseWithCovarianceStamped.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/LaserScan.h>
#include <std_msgs/Header.h>
#include <visualization_msgs/MarkerArray.h>

#include <optional>
#include <string>
#include <vector>

#include "ajar/core/camera.hpp"
#include "ajar/core/laser.hpp"
#include "ajar/core/output.hpp"
#include "ajar/core/rig.hpp"

namespace ajar_ros {

/// A colour or grey image message as 8-bit BGR (cv_bridge: bgr8, rgb8, bgra8, rgba8, mono8, mono16
/// scaled to 8 bits). Throws std::runtime_error naming `what` (e.g. the topic) and the encoding
/// for an encoding that is not a colour or grey image (a depth image on the colour topic), an
/// empty image or a step that does not match the width.
cv::Mat ImageToBgr(const sensor_msgs::Image& msg, const std::string& what);

/// A depth image message (16UC1 / mono16 millimetres, 32FC1 metres: REP-118) as CV_32F metres with
/// ajar::DepthToMetres (the conversion of `_depth.png` files: NaN = invalid). Throws
/// std::runtime_error naming `what` and the encoding for any other encoding.
cv::Mat DepthToMetres(const sensor_msgs::Image& msg, const std::string& what);

/// An 8-bit BGR image (CV_8UC3) as a bgr8 message with `header`.
sensor_msgs::Image BgrToImage(const cv::Mat& bgr, const std_msgs::Header& header);
/// A CV_32F metres depth image as a 16UC1 millimetre message (REP-118; NaN / <= 0 / > 65.535 m ->
/// 0), the encoding of the `_depth.png` files, so that a bag round trip is exact.
sensor_msgs::Image DepthToImage16(const cv::Mat& depth_m, const std_msgs::Header& header);

/// The camera of a camera_info message: size, K, D (plumb_bob, rational_polynomial; an empty
/// model or all-zero D = none), name = header.frame_id ("camera" when empty). Throws
/// std::runtime_error naming `what` and the field for a camera ajar::PinholeCamera::Validate refuses
/// (a zero K, a 0 x 0 image, an unknown distortion model).
ajar::PinholeCamera CameraFromInfo(const sensor_msgs::CameraInfo& msg, const std::string& what);

/// A camera_info message for `camera` (K, D, R = I, P = [K | 0]) with `header`.
sensor_msgs::CameraInfo InfoFromCamera(const ajar::PinholeCamera& camera, const std_msgs::Header& header);
/// The right camera's camera_info of a stereo rig in ROS's convention: R = the rectifying rotation
/// that maps the right camera onto the left's orientation, P = K_right [I | t] with t the left
/// camera's centre seen from the rectified right camera (P[3] = -fx * baseline for a rectified
/// pair). StereoRigFromInfo inverts it exactly.
sensor_msgs::CameraInfo RightInfoFromRig(const ajar::Rig& rig, const std_msgs::Header& header);

/// A rig from camera_info messages: the left camera, and with `right` the right camera and
/// right_from_left from the two rectifying rotations and the right projection matrix
/// (p_right = R_r^T (R_l p_left + t), t = (P[3]/P[0], P[7]/P[5], P[11])). `base` supplies what
/// camera_info cannot (gravity_in_camera, camera_height_m, laser_from_camera). The rig is
/// validated (ajar::Rig::Validate: a baseline outside 1 cm .. 1 m is an error).
ajar::Rig RigFromInfo(const sensor_msgs::CameraInfo& left, const std::optional<sensor_msgs::CameraInfo>& right,
                      const ajar::Rig& base, const std::string& what);

/// A laser scan message as ajar::LaserScan (ranges as doubles of the message's floats).
ajar::LaserScan ScanFromMsg(const sensor_msgs::LaserScan& msg);
/// ajar::LaserScan as a message (float ranges: a bag round trip rounds them to float).
sensor_msgs::LaserScan MsgFromScan(const ajar::LaserScan& scan, const std_msgs::Header& header);

/// One task frame as geometry_msgs/PoseWithCovarianceStamped: pose and covariance copied (both use
/// row-major 6x6 over x y z, rotation about X Y Z); header.stamp = `header`'s, frame_id = the
/// pose's frame_id. An unknown covariance (null in ajar/1) becomes all -1 on the diagonal's first
/// entry as REP-145 / sensor_msgs do for "unknown": covariance[0] = -1, the rest 0.
geometry_msgs::PoseWithCovarianceStamped PoseMsg(const ajar::PoseWithCovariance& pose, const std_msgs::Header& header);

/// RViz markers for one frame's objects, in namespace "ajar": a DELETEALL first (the previous
/// frame's markers go), then per handle with a task frame its axes (x red, y green, z blue arrows,
/// `axis_length_m`), p1 (red sphere), p2 (blue sphere), the door normal v1 from p1 (white arrow)
/// and a text "kind turn status" above it. Marker lifetime 0 (until the next DELETEALL).
visualization_msgs::MarkerArray MarkersFor(const ajar::FrameResult& frame, const std_msgs::Header& header,
                                           double axis_length_m = 0.08);

/// Seconds of a ROS time as the t_s of ajar/1 lines (sec + nsec * 1e-9).
double Seconds(const ros::Time& t);

}  // namespace ajar_ros
