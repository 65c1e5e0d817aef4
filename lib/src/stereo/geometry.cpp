// ARMAR §III-B line-plane geometry. See ajar/stereo/geometry.hpp.
#include "ajar/stereo/geometry.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace ajar::stereo {

std::optional<Eigen::Vector4d> PlaneFromImageLine(const PinholeCamera& camera, const Eigen::Isometry3d& cam_from_ref,
                                                  const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  if ((a - b).norm() < 1e-9) return std::nullopt;
  const Eigen::Vector3d ra = camera.UnprojectToRay(a), rb = camera.UnprojectToRay(b);
  Eigen::Vector3d n_cam = ra.cross(rb);
  if (n_cam.norm() < 1e-15) return std::nullopt;
  n_cam.normalize();
  const Eigen::Matrix3d R = cam_from_ref.linear();
  const Eigen::Vector3d centre_in_ref = -R.transpose() * cam_from_ref.translation();
  const Eigen::Vector3d n_ref = R.transpose() * n_cam;
  Eigen::Vector4d plane;
  plane << n_ref, -n_ref.dot(centre_in_ref);
  return plane;
}

std::optional<Line3d> IntersectPlanes(const Eigen::Vector4d& plane_a, const Eigen::Vector4d& plane_b, double min_sin) {
  const Eigen::Vector3d na = plane_a.head<3>().normalized(), nb = plane_b.head<3>().normalized();
  const double da = plane_a[3] / plane_a.head<3>().norm(), db = plane_b[3] / plane_b.head<3>().norm();
  const Eigen::Vector3d dir = na.cross(nb);
  if (dir.norm() < min_sin) return std::nullopt;
  Eigen::Matrix3d A;
  A.row(0) = na.transpose();
  A.row(1) = nb.transpose();
  A.row(2) = dir.transpose();
  const Eigen::Vector3d rhs(-da, -db, 0.0);
  Line3d line;
  line.point = A.partialPivLu().solve(rhs);
  line.direction = dir.normalized();
  return line;
}

Ray3d PixelRay(const PinholeCamera& camera, const Eigen::Isometry3d& cam_from_ref, const Eigen::Vector2d& pixel) {
  const Eigen::Matrix3d R = cam_from_ref.linear();
  Ray3d ray;
  ray.origin = -R.transpose() * cam_from_ref.translation();
  ray.direction = (R.transpose() * camera.UnprojectToRay(pixel)).normalized();
  return ray;
}

std::optional<Eigen::Vector3d> TriangulateRays(const std::vector<Ray3d>& rays) {
  if (rays.size() < 2) return std::nullopt;
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const Ray3d& r : rays) {
    const Eigen::Vector3d d = r.direction.normalized();
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - d * d.transpose();
    A += P;
    b += P * r.origin;
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(A);
  if (eig.eigenvalues()[0] < 1e-12 * static_cast<double>(rays.size())) return std::nullopt;
  return Eigen::Vector3d(A.ldlt().solve(b));
}

std::optional<Eigen::Vector3d> TriangulateStereo(const Rig& rig, const Eigen::Vector2d& left_px,
                                                 const Eigen::Vector2d& right_px) {
  if (!rig.right || !rig.right_from_left) return std::nullopt;
  const std::vector<Ray3d> rays = {PixelRay(rig.left, Eigen::Isometry3d::Identity(), left_px),
                                   PixelRay(*rig.right, *rig.right_from_left, right_px)};
  const auto p = TriangulateRays(rays);
  if (!p) return std::nullopt;
  if (p->z() <= 0.0 || ((*rig.right_from_left) * (*p)).z() <= 0.0) return std::nullopt;
  return p;
}

std::optional<Eigen::Vector2d> IntersectImageLines(const Eigen::Vector2d& a0, const Eigen::Vector2d& a1,
                                                   const Eigen::Vector2d& b0, const Eigen::Vector2d& b1) {
  const Eigen::Vector3d la = a0.homogeneous().cross(a1.homogeneous());
  const Eigen::Vector3d lb = b0.homogeneous().cross(b1.homogeneous());
  const Eigen::Vector3d x = la.cross(lb);
  const double scale = la.head<2>().norm() * lb.head<2>().norm();
  if (std::abs(x.z()) < 1e-9 * std::max(scale, 1e-12)) return std::nullopt;
  return Eigen::Vector2d(x.x() / x.z(), x.y() / x.z());
}

Eigen::Matrix3d FundamentalMatrix(const Rig& rig) {
  if (!rig.right || !rig.right_from_left) throw std::invalid_argument("FundamentalMatrix: the rig has no right camera");
  const Eigen::Matrix3d R = rig.right_from_left->linear();
  const Eigen::Vector3d t = rig.right_from_left->translation();
  Eigen::Matrix3d tx;
  tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  return rig.right->K().inverse().transpose() * tx * R * rig.left.K().inverse();
}

double EpipolarDistancePx(const Eigen::Matrix3d& fundamental, const Eigen::Vector2d& left_px,
                          const Eigen::Vector2d& right_px) {
  const Eigen::Vector3d l = fundamental * left_px.homogeneous();
  const double n = l.head<2>().norm();
  if (n < 1e-15) return 0.0;
  return std::abs(l.dot(right_px.homogeneous())) / n;
}

std::optional<Eigen::Vector3d> NormalAtHandle(const Line3d& axis, const Eigen::Vector3d& ip,
                                              const std::optional<Eigen::Vector3d>& toward_camera_at) {
  const Eigen::Vector3d c = (axis.point - ip).cross(axis.direction);
  const double n = c.norm();
  if (n < 1e-12) return std::nullopt;
  Eigen::Vector3d np = c / n;  // ARMAR Eq. 4
  if (toward_camera_at && np.dot(*toward_camera_at - ip) < 0.0) np = -np;
  return np;
}

std::optional<Eigen::Isometry3d> ArmarTaskFrame(const Eigen::Vector3d& mp, const Eigen::Vector3d& normal_at_handle,
                                                const Eigen::Vector3d& handle_axis) {
  const Eigen::Vector3d z = normal_at_handle.normalized();
  Eigen::Vector3d x = handle_axis - handle_axis.dot(z) * z;
  if (x.norm() < 1e-9) return std::nullopt;
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = y;
  T.linear().col(2) = z;
  T.translation() = mp;
  return T;
}

double ApertureAngle(const Eigen::Vector3d& normal, const Eigen::Vector3d& closed_normal) {
  const double c = normal.normalized().dot(closed_normal.normalized());
  return std::acos(std::clamp(c, -1.0, 1.0));
}

double LineDistanceAt(const Line3d& a, const Line3d& b, const Eigen::Vector3d& at) {
  const Eigen::Vector3d da = a.direction.normalized(), db = b.direction.normalized();
  const Eigen::Vector3d pa = a.point + da.dot(at - a.point) * da;
  const Eigen::Vector3d q = pa - b.point;
  return (q - q.dot(db) * db).norm();
}

double LineAngle(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double c = std::abs(a.normalized().dot(b.normalized()));
  return std::acos(std::clamp(c, 0.0, 1.0));
}

Eigen::Vector3d BarAxisEndFromRim(const Eigen::Vector3d& other_end, const Eigen::Vector3d& tip_silhouette, double radius_m,
                                  const Eigen::Vector3d& viewpoint, int side) {
  const Eigen::Vector3d d = tip_silhouette - other_end, v0 = tip_silhouette - viewpoint;
  if (!(radius_m > 0) || d.norm() < 1e-12 || v0.norm() < 1e-12) return tip_silhouette;
  const Eigen::Vector3d a = d.normalized(), v = v0.normalized();
  const Eigen::Vector3d vperp = v - v.dot(a) * a;
  if (vperp.norm() < 1e-9) return tip_silhouette;
  const double sgn = side != 0 ? (side > 0 ? 1.0 : -1.0) : (v.dot(a) >= 0 ? 1.0 : -1.0);
  return tip_silhouette + sgn * radius_m * vperp.normalized();
}

}  // namespace ajar::stereo
