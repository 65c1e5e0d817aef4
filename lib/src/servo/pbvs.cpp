// PBVS error (t, θu), Romeo Eq. 7–8. See ajar/servo/pbvs.hpp.
#include "ajar/servo/pbvs.hpp"

#include <algorithm>
#include <cmath>

namespace ajar::servo {
namespace {
Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}
double Sinc(double x) { return std::abs(x) < 1e-8 ? 1.0 - x * x / 6.0 : std::sin(x) / x; }
}  // namespace

Eigen::Vector3d ThetaU(const Eigen::Matrix3d& rotation) {
  // Via the unit quaternion: stable for all angles (θ = 2 atan2(|v|, w)).
  Eigen::Quaterniond q(rotation);
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const Eigen::Vector3d v = q.vec();
  const double s = v.norm();
  if (s < 1e-12) return 2.0 * v;  // first order: θu ≈ 2 v
  const double theta = 2.0 * std::atan2(s, q.w());
  return theta * v / s;
}

PbvsError PbvsErrorFromRelative(const Eigen::Isometry3d& desired_from_current) {
  PbvsError e;
  e.t = desired_from_current.translation();
  e.theta_u = ThetaU(desired_from_current.linear());
  return e;
}

PbvsError PbvsErrorFromObjectPoses(const Eigen::Isometry3d& cam_from_obj, const Eigen::Isometry3d& desired_cam_from_obj) {
  return PbvsErrorFromRelative(desired_cam_from_obj * cam_from_obj.inverse());
}

Eigen::Matrix<double, 6, 6> PbvsInteractionMatrix(const Eigen::Isometry3d& desired_from_current) {
  const Eigen::Vector3d tu = ThetaU(desired_from_current.linear());
  const double theta = tu.norm();
  Eigen::Matrix3d Lw = Eigen::Matrix3d::Identity();
  if (theta > 1e-12) {
    const Eigen::Vector3d u = tu / theta;
    const Eigen::Matrix3d ux = Skew(u);
    const double s2 = Sinc(theta / 2.0);
    Lw += -theta / 2.0 * ux + (1.0 - Sinc(theta) / (s2 * s2)) * ux * ux;
  }
  Eigen::Matrix<double, 6, 6> L = Eigen::Matrix<double, 6, 6>::Zero();
  L.topLeftCorner<3, 3>() = desired_from_current.linear();
  L.bottomRightCorner<3, 3>() = Lw;
  return L;
}

}  // namespace ajar::servo
