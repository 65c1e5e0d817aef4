#include "ajar/core/camera.hpp"
#include "../common/format.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace ajar {

DistortionModel ParseDistortionModel(const std::string& name) {
  if (name == "plumb_bob") return DistortionModel::kPlumbBob;
  if (name == "rational_polynomial") return DistortionModel::kRational;
  if (name == "none" || name.empty()) return DistortionModel::kNone;
  throw std::invalid_argument("unknown distortion_model '" + name +
                              "' (expected plumb_bob, rational_polynomial or none)");
}

std::string DistortionModelName(DistortionModel model) {
  switch (model) {
    case DistortionModel::kPlumbBob: return "plumb_bob";
    case DistortionModel::kRational: return "rational_polynomial";
    case DistortionModel::kNone: break;
  }
  return "none";
}

void PinholeCamera::Validate() const {
  auto bad = [](const std::string& field, const std::string& why) {
    throw std::invalid_argument("camera field '" + field + "': " + why);
  };
  if (width <= 0 || width > kMaxImageSidePx)
    bad("image_width", "must be in 1.." + std::to_string(kMaxImageSidePx) + ", got " + std::to_string(width));
  if (height <= 0 || height > kMaxImageSidePx)
    bad("image_height", "must be in 1.." + std::to_string(kMaxImageSidePx) + ", got " + std::to_string(height));
  // Focal lengths in pixels: below 1 px or above 1e6 px no lens-sensor pair exists (a 1e6 px focal
  // length on a 640 px sensor is a 0.04 deg field of view); such values are a unit mistake.
  if (!std::isfinite(fx) || fx < kMinFocalPx || fx > kMaxFocalPx)
    bad("camera_matrix", "fx = " + detail::Num(fx) + " px is not in [1, 1e6] px");
  if (!std::isfinite(fy) || fy < kMinFocalPx || fy > kMaxFocalPx)
    bad("camera_matrix", "fy = " + detail::Num(fy) + " px is not in [1, 1e6] px");
  if (!std::isfinite(cx) || !std::isfinite(cy)) bad("camera_matrix", "principal point must be finite");
  // A principal point farther than one image size from the image is a unit or entry mistake.
  if (cx < -width || cx > 2.0 * width || cy < -height || cy > 2.0 * height)
    bad("camera_matrix", "principal point (" + detail::Num(cx) + ", " + detail::Num(cy) +
                             ") px is more than one image size outside the " + std::to_string(width) + "x" +
                             std::to_string(height) + " image");
  const std::size_t max_coeffs = model == DistortionModel::kRational ? 8 : (model == DistortionModel::kPlumbBob ? 5 : 8);
  if (distortion.size() > max_coeffs)
    bad("distortion_coefficients", "model " + DistortionModelName(model) + " takes at most " +
                                       std::to_string(max_coeffs) + " coefficients, got " +
                                       std::to_string(distortion.size()));
  for (double d : distortion)
    if (!std::isfinite(d) || std::abs(d) > kMaxDistortionCoefficient)
      bad("distortion_coefficients", "must be finite and of magnitude <= 1e4, got " + detail::Num(d));
}

Eigen::Matrix3d PinholeCamera::K() const {
  Eigen::Matrix3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

namespace {
inline double Coeff(const std::vector<double>& d, std::size_t i) { return i < d.size() ? d[i] : 0.0; }
}  // namespace

Eigen::Vector2d PinholeCamera::Distort(const Eigen::Vector2d& xy) const {
  if (model == DistortionModel::kNone || distortion.empty()) return xy;
  // OpenCV's projectPoints model (5 or 8 coefficients): radial rational term + tangential.
  const double k1 = Coeff(distortion, 0), k2 = Coeff(distortion, 1), p1 = Coeff(distortion, 2),
               p2 = Coeff(distortion, 3), k3 = Coeff(distortion, 4);
  const bool rational = model == DistortionModel::kRational;
  const double k4 = rational ? Coeff(distortion, 5) : 0.0, k5 = rational ? Coeff(distortion, 6) : 0.0,
               k6 = rational ? Coeff(distortion, 7) : 0.0;
  const double x = xy.x(), y = xy.y();
  const double r2 = x * x + y * y, r4 = r2 * r2, r6 = r4 * r2;
  const double radial = (1.0 + k1 * r2 + k2 * r4 + k3 * r6) / (1.0 + k4 * r2 + k5 * r4 + k6 * r6);
  return {x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
          y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y};
}

Eigen::Vector2d PinholeCamera::Undistort(const Eigen::Vector2d& xy_d) const {
  if (model == DistortionModel::kNone || distortion.empty()) return xy_d;
  // Gauss–Newton on Distort(x) = xy_d with a numeric Jacobian, started at xy_d. Converges in a
  // few steps within the calibrated field of view; more accurate than cv::undistortPoints' fixed
  // 5-iteration default, which matters for the property tests at the image corners.
  Eigen::Vector2d x = xy_d;
  for (int it = 0; it < 30; ++it) {
    const Eigen::Vector2d r = Distort(x) - xy_d;
    if (r.squaredNorm() < 1e-28) break;
    const double h = 1e-7;
    Eigen::Matrix2d J;
    J.col(0) = (Distort(x + Eigen::Vector2d(h, 0)) - Distort(x - Eigen::Vector2d(h, 0))) / (2 * h);
    J.col(1) = (Distort(x + Eigen::Vector2d(0, h)) - Distort(x - Eigen::Vector2d(0, h))) / (2 * h);
    const double det = J.determinant();
    if (!std::isfinite(det) || std::abs(det) < 1e-12) break;
    x -= J.inverse() * r;
  }
  return x;
}

std::optional<Eigen::Vector2d> PinholeCamera::Project(const Eigen::Vector3d& p) const {
  if (!(p.z() > 1e-9)) return std::nullopt;
  const Eigen::Vector2d d = Distort(Eigen::Vector2d(p.x() / p.z(), p.y() / p.z()));
  return Eigen::Vector2d(fx * d.x() + cx, fy * d.y() + cy);
}

Eigen::Matrix2Xd PinholeCamera::ProjectMany(const Eigen::Matrix3Xd& p) const {
  Eigen::Matrix2Xd out(2, p.cols());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const bool plain = model == DistortionModel::kNone || distortion.empty();
  for (Eigen::Index i = 0; i < p.cols(); ++i) {
    const double z = p(2, i);
    if (!(z > 1e-9)) {
      out.col(i).setConstant(nan);
      continue;
    }
    const double inv = 1.0 / z;
    Eigen::Vector2d xy(p(0, i) * inv, p(1, i) * inv);
    if (!plain) xy = Distort(xy);
    out(0, i) = fx * xy.x() + cx;
    out(1, i) = fy * xy.y() + cy;
  }
  return out;
}

Eigen::Vector2d PinholeCamera::UndistortPixel(const Eigen::Vector2d& px) const {
  const Eigen::Vector2d xy = Undistort(Eigen::Vector2d((px.x() - cx) / fx, (px.y() - cy) / fy));
  return {fx * xy.x() + cx, fy * xy.y() + cy};
}

Eigen::Vector3d PinholeCamera::UnprojectToRay(const Eigen::Vector2d& px) const {
  const Eigen::Vector2d xy = Undistort(Eigen::Vector2d((px.x() - cx) / fx, (px.y() - cy) / fy));
  return Eigen::Vector3d(xy.x(), xy.y(), 1.0).normalized();
}

bool PinholeCamera::InImage(const Eigen::Vector2d& px) const {
  return px.x() >= -0.5 && px.y() >= -0.5 && px.x() < width - 0.5 && px.y() < height - 0.5;
}

}  // namespace ajar
