// Links ajar from an installed copy and uses the camera model, the ajar/1 writer and the
// vision/hand fusion (the README's "Library" examples).
#include <ajar/core/camera.hpp>
#include <ajar/core/output.hpp>
#include <ajar/core/version.hpp>
#include <ajar/fusion/fusion.hpp>
#include <cmath>
#include <iostream>
#include <vector>

int main() {
  ajar::PinholeCamera cam;
  const Eigen::Vector3d p_in_cam(0.1, -0.2, 1.5);
  const auto px = cam.Project(p_in_cam);
  if (!px) return 1;
  const Eigen::Vector3d ray = cam.UnprojectToRay(*px);
  const double err = (ray * p_in_cam.norm() - p_in_cam).norm();
  ajar::FrameResult f;
  f.image = "consumer.png";
  f.width = cam.width;
  f.height = cam.height;
  std::cout << ajar::ToJson(f).dump() << "\n";
  std::cout << "ajar " << ajar::Version() << " round trip error " << err << " m\n";
  if (!(err < 1e-9)) return 2;
  // Vision/hand fusion: a hand holding the handle still at p_in_cam, vision 1 cm off in x.
  std::vector<ajar::fusion::TimedPosition> hand;
  for (int i = 0; i < 10; ++i) hand.push_back({i / 15.0, p_in_cam});
  ajar::fusion::VisionHandFuser fuser(hand);
  ajar::ObjectResult vision;
  vision.class_name = "handle";
  vision.status = "measured";
  ajar::PoseWithCovariance tf;
  tf.position = p_in_cam + Eigen::Vector3d(0.01, 0, 0);
  tf.covariance = Eigen::Matrix<double, 6, 6>::Identity() * 1e-4;
  vision.task_frame = tf;
  const ajar::ObjectResult fused = fuser.Update(9 / 15.0, vision);
  if (!fused.mp) return 3;
  const double fused_off = (*fused.mp - p_in_cam).norm();
  std::cout << "fused " << fused.status.value_or("?") << ", " << 1000 * fused_off << " mm from the hand\n";
  return fused_off < 0.01 ? 0 : 4;  // between the hand and vision
}
