#include "ajar/features/door_plane.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>

namespace ajar::features {

std::pair<Eigen::Vector3d, Eigen::Vector3d> DoorPlane::Tangents() const {
  const Eigen::Vector3d n = normal_in_cam.normalized();
  Eigen::Index i;
  n.cwiseAbs().minCoeff(&i);
  const Eigen::Vector3d t1 = n.cross(Eigen::Vector3d::Unit(i)).normalized();
  return {t1, n.cross(t1)};
}

DoorPlane DoorPlane::Perturbed(const Eigen::Vector3d& delta) const {
  const auto [t1, t2] = Tangents();
  DoorPlane p = *this;
  p.normal_in_cam = (normal_in_cam + delta[0] * t1 + delta[1] * t2).normalized();
  p.d_m = d_m + delta[2];
  return p;
}

std::optional<DoorPlane> FitPlaneLeastSquares(const Eigen::Matrix3Xd& pts, double noise_sigma_m) {
  const Eigen::Index n = pts.cols();
  if (n < 3) return std::nullopt;
  const Eigen::Vector3d c = pts.rowwise().mean();
  const Eigen::Matrix3Xd q = pts.colwise() - c;
  const Eigen::Matrix3d M = q * q.transpose() / static_cast<double>(n);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(M);
  if (es.info() != Eigen::Success || es.eigenvalues()[1] < 1e-12) return std::nullopt;  // collinear
  DoorPlane plane;
  plane.normal_in_cam = es.eigenvectors().col(0).normalized();
  plane.d_m = -plane.normal_in_cam.dot(c);
  if (plane.d_m < 0) plane.normal_in_cam = -plane.normal_in_cam, plane.d_m = -plane.d_m;
  const Eigen::VectorXd r = (plane.normal_in_cam.transpose() * pts).array() + plane.d_m;
  plane.inliers = static_cast<int>(n);
  plane.rms_m = std::sqrt(r.squaredNorm() / static_cast<double>(n));
  const double dof = std::max<double>(1.0, static_cast<double>(n) - 3.0);
  const double s2 = std::max(r.squaredNorm() / dof, noise_sigma_m * noise_sigma_m);
  const auto [t1, t2] = plane.Tangents();
  Eigen::Matrix3d JtJ = Eigen::Matrix3d::Zero();
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d j(t1.dot(pts.col(i)), t2.dot(pts.col(i)), 1.0);
    JtJ += j * j.transpose();
  }
  plane.cov = s2 * JtJ.ldlt().solve(Eigen::Matrix3d::Identity());
  return plane;
}

std::optional<Eigen::Vector3d> IntersectRayPlane(const Eigen::Vector3d& ray, const DoorPlane& plane, double offset_m) {
  const double den = plane.normal_in_cam.dot(ray);
  if (std::abs(den) < 1e-9) return std::nullopt;
  const double t = -(plane.d_m - offset_m) / den;
  if (!(t > 0)) return std::nullopt;
  return t * ray;
}

std::optional<Eigen::Matrix3d> HandleFrameRotation(const Eigen::Vector3d& normal, const Eigen::Vector3d& gravity) {
  const Eigen::Vector3d z = normal.normalized();
  const Eigen::Vector3d up = -gravity.normalized();
  Eigen::Vector3d y = up - up.dot(z) * z;
  if (y.norm() < 1e-6) return std::nullopt;
  y.normalize();
  Eigen::Matrix3d R;
  R.col(0) = y.cross(z);
  R.col(1) = y;
  R.col(2) = z;
  return R;
}

namespace {
struct FrameEval {
  Eigen::Vector3d p;
  Eigen::Matrix3d R;
};

std::optional<FrameEval> EvalFrame(const PinholeCamera& cam, const TaskFrameInputs& in, const Eigen::Matrix<double, 7, 1>& th) {
  const Eigen::Vector2d px = in.p1_img + th.head<2>();
  const DoorPlane plane = in.plane.Perturbed(th.segment<3>(2));
  const auto p = IntersectRayPlane(cam.UnprojectToRay(px), plane, in.offset_m + th[5]);
  if (!p) return std::nullopt;
  Eigen::Vector3d g = in.gravity_in_camera.normalized();
  if (th[6] != 0.0) g = Eigen::AngleAxisd(th[6], plane.normal_in_cam) * g;
  const auto R = HandleFrameRotation(plane.normal_in_cam, g);
  if (!R) return std::nullopt;
  return FrameEval{*p, *R};
}
}  // namespace

std::optional<PoseWithCovariance> ComputeTaskFrame(const PinholeCamera& cam, const TaskFrameInputs& in) {
  using Vec7 = Eigen::Matrix<double, 7, 1>;
  const auto f0 = EvalFrame(cam, in, Vec7::Zero());
  if (!f0) return std::nullopt;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = f0->R;
  T.translation() = f0->p;
  PoseWithCovariance pose = PoseWithCovariance::FromIsometry(T, "camera");
  const double steps[7] = {0.25, 0.25, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4};
  Eigen::Matrix<double, 6, 7> J = Eigen::Matrix<double, 6, 7>::Zero();
  for (int k = 0; k < 7; ++k) {
    Vec7 dp = Vec7::Zero(), dm = Vec7::Zero();
    dp[k] = steps[k];
    dm[k] = -steps[k];
    const auto fp = EvalFrame(cam, in, dp), fm = EvalFrame(cam, in, dm);
    if (!fp || !fm) continue;
    const Eigen::AngleAxisd ap(fp->R * f0->R.transpose()), am(fm->R * f0->R.transpose());
    J.block<3, 1>(0, k) = (fp->p - fm->p) / (2 * steps[k]);
    J.block<3, 1>(3, k) = (ap.angle() * ap.axis() - am.angle() * am.axis()) / (2 * steps[k]);
  }
  Eigen::Matrix<double, 7, 7> S = Eigen::Matrix<double, 7, 7>::Zero();
  S.block<2, 2>(0, 0) = in.p1_cov_px2;
  S.block<3, 3>(2, 2) = in.plane.cov;
  S(5, 5) = in.offset_sigma_m * in.offset_sigma_m;
  S(6, 6) = in.gravity_sigma_rad * in.gravity_sigma_rad;
  Eigen::Matrix<double, 6, 6> C = J * S * J.transpose();
  C = 0.5 * (C + C.transpose());
  C.diagonal().array() += 1e-12;
  pose.covariance = C;
  return pose;
}

}  // namespace ajar::features
