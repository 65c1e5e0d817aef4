// ARMAR §III-A/§IV-E trajectory estimates and vision/force fusion. See ajar/fusion/fusion.hpp.
#include "ajar/fusion/fusion.hpp"

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace ajar::fusion {

std::vector<TimedPosition> LoadTrajectoryCsv(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path.string() + ": cannot open the trajectory file");
  std::vector<TimedPosition> out;
  std::string line;
  int n = 0;
  bool header_seen = false;
  while (std::getline(in, line)) {
    ++n;
    if (line.empty() || line[0] == '#') continue;
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream ss(line);
    TimedPosition tp;
    if (!(ss >> tp.t_s >> tp.p.x() >> tp.p.y() >> tp.p.z())) {
      if (out.empty() && !header_seen) {  // a header line before the first sample (after any comments)
        header_seen = true;
        continue;
      }
      throw std::runtime_error(path.string() + ": line " + std::to_string(n) + ": expected t_s,x,y,z");
    }
    if (!out.empty() && !(tp.t_s > out.back().t_s))
      throw std::runtime_error(path.string() + ": line " + std::to_string(n) + ": time " + std::to_string(tp.t_s) +
                               " s is not after the previous sample's (the samples must be in time order)");
    out.push_back(tp);
  }
  if (out.empty()) throw std::runtime_error(path.string() + ": no samples (expected lines t_s,x,y,z)");
  return out;
}

void TrajectoryOptions::Validate() const {
  if (tangent_window < 2) throw std::invalid_argument("TrajectoryOptions.tangent_window must be >= 2");
  if (!(min_travel_m >= 0)) throw std::invalid_argument("TrajectoryOptions.min_travel_m must be >= 0");
  if (circle_min_points < 3) throw std::invalid_argument("TrajectoryOptions.circle_min_points must be >= 3");
  if (!(circle_min_arc_rad >= 0)) throw std::invalid_argument("TrajectoryOptions.circle_min_arc_rad must be >= 0");
  if (max_iterations < 1) throw std::invalid_argument("TrajectoryOptions.max_iterations must be >= 1");
}

namespace {
// Least-squares line p(t) = p_mean + slope (t − t_mean) through the n samples starting at `first`
// (n >= 1); stt = Σ(tᵢ − t_mean)², 0 when the times do not spread (then slope is zero). Shared by
// the tangent (its slope) and the hand frame's origin (the line at a time).
struct LineFit {
  double t_mean = 0, stt = 0;
  Eigen::Vector3d p_mean = Eigen::Vector3d::Zero(), slope = Eigen::Vector3d::Zero();
};
LineFit FitLine(const TimedPosition* first, size_t n) {
  LineFit l;
  for (size_t i = 0; i < n; ++i) {
    l.t_mean += first[i].t_s;
    l.p_mean += first[i].p;
  }
  l.t_mean /= static_cast<double>(n);
  l.p_mean /= static_cast<double>(n);
  Eigen::Vector3d spt = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    const double dt = first[i].t_s - l.t_mean;
    l.stt += dt * dt;
    spt += dt * (first[i].p - l.p_mean);
  }
  if (l.stt > 0) l.slope = spt / l.stt;
  return l;
}
}  // namespace

std::optional<Eigen::Vector3d> TrajectoryTangent(const std::vector<TimedPosition>& history,
                                                 const TrajectoryOptions& options) {
  options.Validate();
  if (history.size() < 2) return std::nullopt;
  const size_t n = std::min<size_t>(history.size(), static_cast<size_t>(options.tangent_window));
  const size_t first = history.size() - n;
  const LineFit l = FitLine(history.data() + first, n);
  if (l.stt <= 0) return std::nullopt;
  const Eigen::Vector3d& b = l.slope;  // velocity, m/s
  const double travel = b.norm() * (history.back().t_s - history[first].t_s);
  if (travel < options.min_travel_m || b.norm() < 1e-12) return std::nullopt;
  return Eigen::Vector3d(b.normalized());
}

namespace {
// Geometric circle residual: out-of-plane offset and in-plane radial error of one point.
struct CircleResidual {
  explicit CircleResidual(const Eigen::Vector3d& p) : p_(p) {}
  template <typename T>
  bool operator()(const T* centre, const T* normal, const T* radius, T* r) const {
    const Eigen::Matrix<T, 3, 1> c(centre[0], centre[1], centre[2]);
    const Eigen::Matrix<T, 3, 1> n(normal[0], normal[1], normal[2]);
    const Eigen::Matrix<T, 3, 1> q = p_.cast<T>() - c;
    const T h = q.dot(n);
    const Eigen::Matrix<T, 3, 1> in = q - h * n;
    r[0] = h;
    r[1] = sqrt(in.squaredNorm() + T(1e-18)) - radius[0];
    return true;
  }
  Eigen::Vector3d p_;
};
}  // namespace

CircleFit FitCircle(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector3d& down,
                    const TrajectoryOptions& options) {
  options.Validate();
  CircleFit fit;
  const int n = static_cast<int>(points.size());
  if (n < options.circle_min_points) {
    fit.reason = std::to_string(n) + " points, need " + std::to_string(options.circle_min_points);
    return fit;
  }
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p;
  mean /= n;
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (const auto& p : points) C += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(C);
  Eigen::Vector3d normal = eig.eigenvectors().col(0);
  const Eigen::Vector3d e1 = eig.eigenvectors().col(2), e2 = eig.eigenvectors().col(1);
  // Kåsa: x² + y² + D x + E y + F = 0 in the PCA plane.
  Eigen::MatrixXd A(n, 3);
  Eigen::VectorXd b(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d q = points[i] - mean;
    const double x = q.dot(e1), y = q.dot(e2);
    A.row(i) << x, y, 1.0;
    b[i] = -(x * x + y * y);
  }
  const Eigen::Vector3d sol = A.colPivHouseholderQr().solve(b);
  const double cx = -sol[0] / 2, cy = -sol[1] / 2;
  const double r2 = cx * cx + cy * cy - sol[2];
  if (!(r2 > 0) || !std::isfinite(r2)) {
    fit.reason = "degenerate trajectory (collinear points)";
    return fit;
  }
  double centre[3], nrm[3], radius = std::sqrt(r2);
  Eigen::Vector3d c0 = mean + cx * e1 + cy * e2;
  std::copy(c0.data(), c0.data() + 3, centre);
  std::copy(normal.data(), normal.data() + 3, nrm);
  ceres::Problem problem;
  for (const auto& p : points) {
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<CircleResidual, 2, 3, 3, 1>(new CircleResidual(p)),
                             nullptr, centre, nrm, &radius);
  }
  problem.SetManifold(nrm, new ceres::SphereManifold<3>());
  ceres::Solver::Options so;
  so.max_num_iterations = options.max_iterations;
  so.linear_solver_type = ceres::DENSE_QR;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  fit.iterations = static_cast<int>(summary.iterations.size());
  fit.centre = Eigen::Map<Eigen::Vector3d>(centre);
  fit.axis = Eigen::Map<Eigen::Vector3d>(nrm).normalized();
  if (fit.axis.dot(down) > 0) fit.axis = -fit.axis;
  fit.radius_m = std::abs(radius);
  double ss = 0;
  Eigen::Vector3d u0 = Eigen::Vector3d::Zero();
  double amin = 0, amax = 0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d q = points[i] - fit.centre;
    const double h = q.dot(fit.axis);
    const Eigen::Vector3d in = q - h * fit.axis;
    ss += h * h + std::pow(in.norm() - fit.radius_m, 2);
    if (i == 0) {
      u0 = in.normalized();
      continue;
    }
    const double a = std::atan2(fit.axis.dot(u0.cross(in)), u0.dot(in));
    amin = std::min(amin, a);
    amax = std::max(amax, a);
  }
  fit.rms_m = std::sqrt(ss / n);
  fit.arc_rad = amax - amin;
  if (fit.arc_rad < options.circle_min_arc_rad) {
    fit.reason = "arc of " + std::to_string(fit.arc_rad) + " rad, need " + std::to_string(options.circle_min_arc_rad);
    return fit;
  }
  fit.ok = summary.IsSolutionUsable();
  if (!fit.ok) {
    fit.reason = summary.message;
    return fit;
  }
  // Parameter covariance (JᵀJ)⁻¹ at the solution, ambient coordinates (the sphere manifold's
  // Jacobian maps the axis's 2-dof tangent covariance out), scaled by the residual variance.
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;  // 7 parameters: dense is exact and detects rank loss
  ceres::Covariance cov(co);
  const std::vector<std::pair<const double*, const double*>> blocks = {
      {centre, centre}, {centre, nrm}, {nrm, nrm}, {centre, &radius}, {nrm, &radius}, {&radius, &radius}};
  if (options.circle_covariance && 2 * n > 6 && cov.Compute(blocks, &problem)) {
    Eigen::Matrix<double, 3, 3, Eigen::RowMajor> cc, ca, aa;
    Eigen::Vector3d cr, ar;
    double rr = 0;
    cov.GetCovarianceBlock(centre, centre, cc.data());
    cov.GetCovarianceBlock(centre, nrm, ca.data());
    cov.GetCovarianceBlock(nrm, nrm, aa.data());
    cov.GetCovarianceBlock(centre, &radius, cr.data());
    cov.GetCovarianceBlock(nrm, &radius, ar.data());
    cov.GetCovarianceBlock(&radius, &radius, &rr);
    // The Ceres normal has unit length at the solution; axis = ± normal (flipped against down),
    // radius_m = |radius|: the cross terms change sign with them.
    const double sa = fit.axis.dot(Eigen::Map<Eigen::Vector3d>(nrm)) < 0 ? -1.0 : 1.0;
    const double sr = radius < 0 ? -1.0 : 1.0;
    const double s2 = ss / static_cast<double>(2 * n - 6);
    Eigen::Matrix<double, 7, 7> S;
    S.block<3, 3>(0, 0) = cc;
    S.block<3, 3>(0, 3) = sa * ca;
    S.block<3, 3>(3, 0) = sa * ca.transpose();
    S.block<3, 3>(3, 3) = aa;
    S.block<3, 1>(0, 6) = sr * cr;
    S.block<1, 3>(6, 0) = sr * cr.transpose();
    S.block<3, 1>(3, 6) = sa * sr * ar;
    S.block<1, 3>(6, 3) = sa * sr * ar.transpose();
    S(6, 6) = rr;
    S *= s2;
    if (S.allFinite()) fit.parameter_covariance = S;
  }
  return fit;
}

namespace {
// ARMAR's force-frame axes for a pull direction z: x = up (against `down`) made orthogonal to z,
// y = z × x; std::nullopt when z is vertical.
std::optional<Eigen::Matrix3d> UpFrameAbout(const Eigen::Vector3d& z, const Eigen::Vector3d& down) {
  Eigen::Vector3d x = -down.normalized();
  x -= x.dot(z) * z;
  if (x.norm() < 1e-6) return std::nullopt;
  x.normalize();
  Eigen::Matrix3d R;
  R.col(0) = x;
  R.col(1) = z.cross(x);
  R.col(2) = z;
  return R;
}
}  // namespace

std::optional<Eigen::Isometry3d> TaskFrameFromTrajectory(const std::vector<TimedPosition>& history,
                                                        const Eigen::Vector3d& down, const TrajectoryOptions& options) {
  const auto z = TrajectoryTangent(history, options);
  if (!z) return std::nullopt;
  const auto R = UpFrameAbout(*z, down);
  if (!R) return std::nullopt;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = *R;
  T.translation() = history.back().p;
  return T;
}

void HandFrameOptions::Validate() const {
  trajectory.Validate();
  if (origin_samples < 1) throw std::invalid_argument("HandFrameOptions.origin_samples must be >= 1");
  if (circle_max_points < 0 || circle_max_points == 1 || circle_max_points == 2)
    throw std::invalid_argument("HandFrameOptions.circle_max_points must be 0 (every sample) or >= 3");
  if (!(hand_sigma_m > 0) || !std::isfinite(hand_sigma_m)) throw std::invalid_argument("HandFrameOptions.hand_sigma_m must be > 0");
  if (!(max_age_s > 0) || !std::isfinite(max_age_s)) throw std::invalid_argument("HandFrameOptions.max_age_s must be finite and > 0");
  if (!down.allFinite() || down.norm() < 1e-9) throw std::invalid_argument("HandFrameOptions.down must be a non-zero vector");
  if (!(pull_circle_min_arc_rad >= 0) || !std::isfinite(pull_circle_min_arc_rad))
    throw std::invalid_argument("HandFrameOptions.pull_circle_min_arc_rad must be >= 0");
  if (!(pull_circle_min_radius_m >= 0) || !std::isfinite(pull_circle_min_radius_m))
    throw std::invalid_argument("HandFrameOptions.pull_circle_min_radius_m must be >= 0");
  if (!(pull_circle_max_radius_rel_sigma > 0))
    throw std::invalid_argument("HandFrameOptions.pull_circle_max_radius_rel_sigma must be > 0");
  if (!(pull_circle_standoff_m >= 0) || !std::isfinite(pull_circle_standoff_m) || !(pull_circle_standoff_sigma_m >= 0) ||
      !std::isfinite(pull_circle_standoff_sigma_m))
    throw std::invalid_argument("HandFrameOptions.pull_circle_standoff_m and pull_circle_standoff_sigma_m must be >= 0");
}

namespace {
// The hinge circle's tangent at `origin` (ARMAR's pull direction, from the whole trajectory):
// z = a × (origin − c) normalised, oriented along the rotation from `first` to `last`, with its
// per-axis angular variance: half the trace of J Σ Jᵀ, Σ the circle's (centre, axis) covariance block
// and the origin's isotropic `var_origin`; dz = P/|u| (−[q]× da − [a]× dc + [a]× dp), P = I − zzᵀ.
std::optional<std::pair<Eigen::Vector3d, double>> CirclePullDirection(const CircleFit& c, const Eigen::Vector3d& origin,
                                                                      double var_origin, const Eigen::Vector3d& first,
                                                                      const Eigen::Vector3d& last) {
  const Eigen::Vector3d& a = c.axis;
  const Eigen::Vector3d q = origin - c.centre;
  const Eigen::Vector3d u = a.cross(q);
  if (u.norm() < 1e-6) return std::nullopt;  // origin on the axis
  const Eigen::Vector3d z = u.normalized();
  const double sense = a.dot((first - c.centre).cross(last - c.centre));
  const Eigen::Matrix3d P = (Eigen::Matrix3d::Identity() - z * z.transpose()) / u.norm();
  auto skew = [](const Eigen::Vector3d& v) {
    Eigen::Matrix3d m;
    m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
    return m;
  };
  Eigen::Matrix<double, 3, 6> J;
  J.leftCols<3>() = -P * skew(a);   // d/dcentre
  J.rightCols<3>() = -P * skew(q);  // d/daxis
  const Eigen::Matrix3d Jp = P * skew(a);
  const Eigen::Matrix3d Sz = J * c.parameter_covariance->topLeftCorner<6, 6>() * J.transpose() + var_origin * Jp * Jp.transpose();
  const double var = 0.5 * Sz.trace();
  if (!std::isfinite(var)) return std::nullopt;
  return std::make_pair(Eigen::Vector3d(sense < 0 ? -z : z), var);
}

// The point p moved onto the circle (c, a, r): c + r û, û = p − c without its part along a,
// normalised; its covariance from the circle's 7×7 parameter covariance and p's isotropic
// `var_p`, by central differences (the map is smooth away from the axis).
std::optional<std::pair<Eigen::Vector3d, Eigen::Matrix3d>> OriginOnCircle(const CircleFit& c, const Eigen::Vector3d& p, double var_p) {
  auto project = [](const Eigen::Matrix<double, 10, 1>& x) {
    const Eigen::Vector3d centre = x.segment<3>(0), a = x.segment<3>(3).normalized(), point = x.segment<3>(7);
    const Eigen::Vector3d q = point - centre;
    return Eigen::Vector3d(centre + x(6) * (q - q.dot(a) * a).normalized());
  };
  Eigen::Matrix<double, 10, 1> x;
  x << c.centre, c.axis, c.radius_m, p;
  const Eigen::Vector3d q = p - c.centre;
  if ((q - q.dot(c.axis) * c.axis).norm() < 1e-3) return std::nullopt;  // on the axis: no direction
  Eigen::Matrix<double, 3, 10> J;
  for (int k = 0; k < 10; ++k) {
    const double h = 1e-6;
    Eigen::Matrix<double, 10, 1> xp = x, xm = x;
    xp(k) += h;
    xm(k) -= h;
    J.col(k) = (project(xp) - project(xm)) / (2 * h);
  }
  const Eigen::Matrix3d S = J.leftCols<7>() * (*c.parameter_covariance) * J.leftCols<7>().transpose() +
                            var_p * J.rightCols<3>() * J.rightCols<3>().transpose();
  if (!S.allFinite()) return std::nullopt;
  return std::make_pair(project(x), S);
}
}  // namespace

HandFrame HandTaskFrameAt(const std::vector<TimedPosition>& trajectory, double t_s, const HandFrameOptions& options) {
  options.Validate();
  HandFrame out;
  // Samples at or before t (the trajectory is sorted by time): the first `count` ones.
  const auto end = std::upper_bound(trajectory.begin(), trajectory.end(), t_s,
                                    [](double t, const TimedPosition& p) { return t < p.t_s; });
  const size_t count = static_cast<size_t>(end - trajectory.begin());
  out.samples = static_cast<int>(count);
  if (!std::isfinite(t_s)) {
    out.reason = "frame time is not finite";
    return out;
  }
  if (count == 0) {
    out.reason = "no hand sample at or before t = " + std::to_string(t_s) + " s";
    return out;
  }
  const TimedPosition& last = trajectory[count - 1];
  out.age_s = t_s - last.t_s;
  if (out.age_s > options.max_age_s) {
    out.reason = "t = " + std::to_string(t_s) + " s is " + std::to_string(out.age_s) +
                 " s after the last hand sample used (more than max_age_s = " + std::to_string(options.max_age_s) +
                 " s: the trajectory ended, or the frame times are off)";
    return out;
  }
  out.ok = true;
  const size_t n = std::min(count, static_cast<size_t>(options.origin_samples));
  const double s2 = options.hand_sigma_m * options.hand_sigma_m;
  const LineFit l = FitLine(trajectory.data() + count - n, n);
  Eigen::Vector3d mean = l.p_mean;
  double var_p = s2 / static_cast<double>(n);
  if (options.origin == HandFrameOptions::Origin::kLine) {
    if (l.stt > 0) {  // p(t) = mean + slope (t − t̄)
      mean += l.slope * (t_s - l.t_mean);
      var_p = s2 * (1.0 / static_cast<double>(n) + (t_s - l.t_mean) * (t_s - l.t_mean) / l.stt);
    } else {  // one sample: the sample itself
      mean = last.p;
      var_p = s2;
    }
  }
  out.origin_source = options.origin == HandFrameOptions::Origin::kLine ? "line" : "mean";
  Eigen::Matrix<double, 6, 6> cov = Eigen::Matrix<double, 6, 6>::Zero();
  cov.topLeftCorner<3, 3>() = Eigen::Matrix3d::Identity() * var_p;
  out.pose.position = mean;
  // The tangent uses only the last tangent_window samples: copy those, not the whole history.
  const size_t w = std::min(count, static_cast<size_t>(options.trajectory.tangent_window));
  const std::vector<TimedPosition> window(trajectory.begin() + static_cast<std::ptrdiff_t>(count - w), end);
  if (const auto T = TaskFrameFromTrajectory(window, options.down, options.trajectory)) {
    out.has_orientation = true;
    out.pose.orientation = Eigen::Quaterniond(T->linear());
    const double travel = (last.p - window.front().p).norm();
    const double var_r = 12.0 * options.hand_sigma_m * options.hand_sigma_m / (static_cast<double>(w) * travel * travel);
    cov.bottomRightCorner<3, 3>() = Eigen::Matrix3d::Identity() * var_r;
  } else {
    out.reason = "no pull direction yet (fewer than 2 samples or less than " + std::to_string(options.trajectory.min_travel_m) +
                 " m of travel over the tangent window)";
    cov.bottomRightCorner<3, 3>() = Eigen::Matrix3d::Identity() * (M_PI * M_PI);  // orientation unknown
  }
  out.pose.covariance = cov;
  if (out.has_orientation) out.pull_source = "tangent";
  if (!options.fit_circle) {
    out.circle_reason = "circle fit off";
  } else {
    std::vector<Eigen::Vector3d> pts;
    const size_t m = options.circle_max_points > 0 ? std::min(count, static_cast<size_t>(options.circle_max_points)) : count;
    pts.reserve(m);
    for (size_t k = 0; k < m; ++k)  // evenly spaced indices, 0 and count − 1 included
      pts.push_back(trajectory[m > 1 ? k * (count - 1) / (m - 1) : count - 1].p);
    CircleFit c = FitCircle(pts, options.down, options.trajectory);
    if (c.ok) out.circle = std::move(c);
    else out.circle_reason = c.reason;
  }
  const bool circle_usable =
      out.circle && out.circle->parameter_covariance && out.circle->arc_rad >= options.pull_circle_min_arc_rad &&
      out.circle->radius_m >= options.pull_circle_min_radius_m &&
      std::sqrt(std::max(0.0, (*out.circle->parameter_covariance)(6, 6))) <= options.pull_circle_max_radius_rel_sigma * out.circle->radius_m;
  if (options.origin_on_circle && circle_usable) {
    if (auto on = OriginOnCircle(*out.circle, out.pose.position, var_p)) {
      out.pose.position = on->first;
      out.pose.covariance->topLeftCorner<3, 3>() = on->second;
      out.origin_source = "circle";
    }
  }
  if (options.pull_from_circle && circle_usable) {
    if (const auto z = CirclePullDirection(*out.circle, out.pose.position, var_p, trajectory.front().p, last.p)) {
      const double r = out.circle->radius_m;
      Eigen::Vector3d zf = z->first;
      double var_model = std::pow(options.pull_circle_standoff_m / r, 2);  // the tangent's offset from the normal
      if (options.swing != HandFrameOptions::Swing::kUnknown && options.pull_circle_standoff_m > 0) {
        // Turn the tangent into the door normal: n = cos φ t_front + sin φ r̂ (zf is along the motion).
        const Eigen::Vector3d a = out.circle->axis, q = out.pose.position - out.circle->centre;
        const Eigen::Vector3d rhat = (q - q.dot(a) * a).normalized();
        const Eigen::Vector3d t_front = options.swing == HandFrameOptions::Swing::kPull ? zf : Eigen::Vector3d(-zf);
        const double phi = std::asin(std::min(1.0, options.pull_circle_standoff_m / r));
        Eigen::Vector3d n = (std::cos(phi) * t_front + std::sin(phi) * rhat).normalized();
        zf = n.dot(zf) < 0 ? Eigen::Vector3d(-n) : n;  // keep the motion's sense (ARMAR's z)
        var_model = std::pow(options.pull_circle_standoff_sigma_m / r, 2);
      }
      if (const auto R = UpFrameAbout(zf, options.down)) {
        out.pose.orientation = Eigen::Quaterniond(*R);
        out.has_orientation = true;
        out.pull_source = "circle";
        out.reason.clear();
        out.pose.covariance->bottomRightCorner<3, 3>() = Eigen::Matrix3d::Identity() * (z->second + var_model);
      }
    }
  }
  return out;
}

Eigen::Quaterniond ForceOrientationInVisionConvention(const Eigen::Quaterniond& force, const Eigen::Quaterniond& vision) {
  const Eigen::Matrix3d Rf = force.normalized().toRotationMatrix(), Rv = vision.normalized().toRotationMatrix();
  Eigen::Vector3d z = Rf.col(2);
  if (z.dot(Rv.col(2)) < 0) z = -z;
  Eigen::Vector3d x = Rv.col(0) - Rv.col(0).dot(z) * z;
  if (x.norm() < 1e-6) return force.normalized();
  x.normalize();
  Eigen::Matrix3d R;
  R.col(0) = x;
  R.col(1) = z.cross(x);
  R.col(2) = z;
  return Eigen::Quaterniond(R);
}

void FusionOptions::Validate() const {
  if (!(full_vision_below_m >= 0)) throw std::invalid_argument("FusionOptions.full_vision_below_m must be >= 0");
  if (!(no_vision_above_m > full_vision_below_m))
    throw std::invalid_argument("FusionOptions.no_vision_above_m must be > full_vision_below_m");
  if (!(gate_chi2 >= 0)) throw std::invalid_argument("FusionOptions.gate_chi2 must be >= 0 (0 = no gate)");
}

double VisionGain(double disagreement_m, const FusionOptions& o) {
  if (disagreement_m <= o.full_vision_below_m) return 1.0;
  if (disagreement_m >= o.no_vision_above_m) return 0.0;
  return (o.no_vision_above_m - disagreement_m) / (o.no_vision_above_m - o.full_vision_below_m);
}

Eigen::Matrix3d NearestRotation(const Eigen::Matrix3d& m) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

FusedFrame FuseTaskFrames(const PoseWithCovariance& vision, const PoseWithCovariance& force,
                          const FusionOptions& options) {
  options.Validate();
  FusedFrame out;
  out.pose.frame_id = vision.frame_id;
  out.disagreement_m = (vision.position - force.position).norm();
  const Eigen::Matrix3d Rv = vision.orientation.normalized().toRotationMatrix();
  const Eigen::Matrix3d Rf = force.orientation.normalized().toRotationMatrix();
  if (options.use_covariance && vision.covariance && force.covariance) {
    out.mode = "covariance";
    const Eigen::Vector3d dp = vision.position - force.position;
    const Eigen::Matrix3d S = vision.covariance->topLeftCorner<3, 3>() + force.covariance->topLeftCorner<3, 3>();
    out.mahalanobis_sq = dp.dot(S.ldlt().solve(dp));
    // Rotations weighted by the inverse variances of their z axes' tilt: the rotational block's
    // trace less its part about the frame's own z (the inverse traces for isotropic blocks).
    const Eigen::Matrix3d Rv_cov = vision.covariance->bottomRightCorner<3, 3>(), Rf_cov = force.covariance->bottomRightCorner<3, 3>();
    auto tilt = [](const Eigen::Matrix3d& S, const Eigen::Matrix3d& R) { return S.trace() - R.col(2).dot(S * R.col(2)); };
    const double wv = 1.0 / std::max(1e-18, tilt(Rv_cov, Rv));
    const double wf = 1.0 / std::max(1e-18, tilt(Rf_cov, Rf));
    const double gv = wv / (wv + wf);
    if (options.gate_chi2 > 0 && !(out.mahalanobis_sq <= options.gate_chi2)) {
      out.vision_rejected = true;
      out.pose.position = force.position;
      out.pose.orientation = force.orientation.normalized();
      out.pose.covariance = force.covariance;
      out.vision_gain = 0.0;
      out.force_gain = 1.0;
      if (options.gate_keeps_vision_orientation) {
        out.pose.orientation = Eigen::Quaterniond(NearestRotation(gv * Rv + (1 - gv) * Rf));
        out.pose.covariance->bottomRightCorner<3, 3>() = gv * gv * Rv_cov + (1 - gv) * (1 - gv) * Rf_cov;
        out.pose.covariance->topRightCorner<3, 3>().setZero();
        out.pose.covariance->bottomLeftCorner<3, 3>().setZero();
      }
      return out;
    }
    const Eigen::Matrix<double, 6, 6> Iv = vision.covariance->inverse(), If = force.covariance->inverse();
    const Eigen::Matrix3d Pv = Iv.topLeftCorner<3, 3>(), Pf = If.topLeftCorner<3, 3>();
    const Eigen::Matrix3d Sp = (Pv + Pf).inverse();
    out.pose.position = Sp * (Pv * vision.position + Pf * force.position);
    out.pose.orientation = Eigen::Quaterniond(NearestRotation(gv * Rv + (1 - gv) * Rf));
    out.pose.covariance = Eigen::Matrix<double, 6, 6>((Iv + If).inverse());
    out.vision_gain = (Pv.trace()) / (Pv.trace() + Pf.trace());
    out.force_gain = 1.0 - out.vision_gain;
    return out;
  }
  out.mode = "gain";
  const double vg = VisionGain(out.disagreement_m, options), fg = 1.0 - vg;
  out.vision_gain = vg;
  out.force_gain = fg;
  out.pose.position = vg * vision.position + fg * force.position;
  out.pose.orientation = Eigen::Quaterniond(NearestRotation(vg * Rv + fg * Rf));
  if (vision.covariance && force.covariance)
    out.pose.covariance = Eigen::Matrix<double, 6, 6>(vg * vg * (*vision.covariance) + fg * fg * (*force.covariance));
  return out;
}

std::optional<FusedFrame> FuseVisionAndHand(const std::optional<PoseWithCovariance>& vision, bool vision_has_orientation,
                                            const HandFrame& hand, const FusionOptions& options,
                                            const std::optional<Eigen::Quaterniond>& reference_orientation) {
  options.Validate();
  // Rotational block of a pose whose orientation is unknown: π² rad² (weight ≈ 0 in covariance mode).
  auto without_orientation = [](PoseWithCovariance p) {
    if (p.covariance) {
      p.covariance->block<3, 3>(0, 3).setZero();
      p.covariance->block<3, 3>(3, 0).setZero();
      p.covariance->bottomRightCorner<3, 3>() = Eigen::Matrix3d::Identity() * (M_PI * M_PI);
    }
    return p;
  };
  if (!vision && !hand.ok) return std::nullopt;
  if (!hand.ok) {
    FusedFrame out;
    out.pose = *vision;
    out.mode = "vision only";
    return out;
  }
  PoseWithCovariance force = hand.pose;
  force.frame_id = vision ? vision->frame_id : hand.pose.frame_id;
  if (!vision) {
    FusedFrame out;
    out.pose = force;
    if (hand.has_orientation && reference_orientation)
      out.pose.orientation = ForceOrientationInVisionConvention(force.orientation, *reference_orientation);
    out.mode = "hand only";
    out.vision_gain = 0.0;
    out.force_gain = 1.0;
    return out;
  }
  PoseWithCovariance v = *vision;
  if (hand.has_orientation && vision_has_orientation) {
    force.orientation = ForceOrientationInVisionConvention(force.orientation, v.orientation);
  } else if (vision_has_orientation) {
    force.orientation = v.orientation;
    force = without_orientation(force);
  } else if (hand.has_orientation) {
    force.orientation = reference_orientation ? ForceOrientationInVisionConvention(force.orientation, *reference_orientation)
                                              : force.orientation;
    v.orientation = force.orientation;
    v = without_orientation(v);
  } else {
    v.orientation = reference_orientation ? *reference_orientation : v.orientation;
    force.orientation = v.orientation;
  }
  return FuseTaskFrames(v, force, options);
}

void VisionHandFusionOptions::Validate() const {
  hand.Validate();
  fusion.Validate();
  adaptive_options.Validate();
  if (!(infer_swing_travel_m > 0) || !std::isfinite(infer_swing_travel_m))
    throw std::invalid_argument("VisionHandFusionOptions.infer_swing_travel_m must be > 0");
}

VisionHandFuser::VisionHandFuser(std::vector<TimedPosition> trajectory, const VisionHandFusionOptions& options)
    : trajectory_(std::move(trajectory)), options_(options), adaptive_(options.adaptive_options) {
  options_.Validate();
  if (trajectory_.empty()) throw std::invalid_argument("VisionHandFuser: the hand trajectory is empty");
  if (!std::is_sorted(trajectory_.begin(), trajectory_.end(),
                      [](const TimedPosition& a, const TimedPosition& b) { return a.t_s < b.t_s; }))
    throw std::invalid_argument("VisionHandFuser: the hand trajectory is not sorted by time");
}

ObjectResult VisionHandFuser::Update(double t_s, const ObjectResult& vision) {
  using Swing = HandFrameOptions::Swing;
  if (options_.infer_swing && options_.hand.pull_from_circle && options_.hand.swing == Swing::kUnknown && vision.v1) {
    // The hand's motion so far (first sample to the newest) against N_p
    // (VisionHandFusionOptions::infer_swing); a chord, so the sampling rate does not matter.
    const auto end = std::upper_bound(trajectory_.begin(), trajectory_.end(), t_s,
                                      [](double t, const TimedPosition& p) { return t < p.t_s; });
    if (end != trajectory_.begin()) {
      const Eigen::Vector3d chord = std::prev(end)->p - trajectory_.front().p;
      if (chord.norm() >= options_.infer_swing_travel_m) {
        options_.hand.swing = chord.dot(*vision.v1) > 0 ? Swing::kPull : Swing::kPush;
        swing_inferred_ = true;
      }
    }
  }
  const HandFrame hand = HandTaskFrameAt(trajectory_, t_s, options_.hand);
  std::optional<PoseWithCovariance> v;
  bool v_orientation = false;
  if (vision.task_frame) {
    v = *vision.task_frame;
    v_orientation = true;
    last_vision_orientation_ = vision.task_frame->orientation;
  } else if (vision.mp) {
    PoseWithCovariance p;
    p.position = *vision.mp;
    v = p;
  }
  ObjectResult o;
  o.class_name = vision.class_name;
  o.source = "fused";
  // VisionHandFusionOptions::adaptive: the vision position as the window of past disagreements
  // says (scale, significant offset); the window learns from the frame as given.
  const bool adapt = options_.adaptive && options_.fusion.use_covariance && v && v->covariance && hand.ok && hand.pose.covariance;
  const std::optional<PoseWithCovariance> v_given = v;
  double scale = 1.0;
  Eigen::Vector3d off = Eigen::Vector3d::Zero();
  if (adapt) v = adaptive_.AdjustVision(*v, &scale, &off);
  const std::optional<FusedFrame> f = FuseVisionAndHand(v, v_orientation, hand, options_.fusion, last_vision_orientation_);
  if (adapt && f) {
    o.extra["vision_scale"] = scale;
    o.extra["vision_offset_m"] = {off.x(), off.y(), off.z()};
    adaptive_.Observe(*v_given, hand.pose, f->vision_rejected);
  }
  o.extra["hand_samples"] = hand.samples;
  if (!f) {
    o.status = "lost";
    o.reason = "no vision frame (" + (vision.reason ? *vision.reason : vision.status.value_or("no status")) + ") and " + hand.reason;
    return o;
  }
  const bool vision_measured = v && vision.status == "measured";
  o.status = hand.ok || vision_measured ? "measured" : "predicted";
  if (!hand.ok) o.reason = hand.reason;
  else if (!v) o.reason = "hand frame only: " + (vision.reason ? *vision.reason : "no vision frame");
  o.mp = f->pose.position;
  o.v1 = f->pose.orientation.toRotationMatrix().col(2);
  o.task_frame = f->pose;
  o.extra["fusion_mode"] = f->mode;
  o.extra["vision_gain"] = f->vision_gain;
  o.extra["force_gain"] = f->force_gain;
  if (v && hand.ok) {
    o.extra["disagreement_m"] = f->disagreement_m;
    o.extra["vision_rejected"] = f->vision_rejected;
    if (f->mahalanobis_sq >= 0) o.extra["mahalanobis_sq"] = f->mahalanobis_sq;
  }
  if (hand.ok) o.extra["hand_age_s"] = hand.age_s;
  if (!hand.pull_source.empty()) o.extra["hand_pull"] = hand.pull_source;
  if (hand.ok) o.extra["hand_origin"] = hand.origin_source;
  if (options_.hand.swing != HandFrameOptions::Swing::kUnknown) {
    o.extra["swing"] = options_.hand.swing == HandFrameOptions::Swing::kPull ? "pull" : "push";
    o.extra["swing_inferred"] = swing_inferred_;
  }
  if (hand.circle) {
    o.extra["hand_hinge"] = {{"point", {hand.circle->centre.x(), hand.circle->centre.y(), hand.circle->centre.z()}},
                             {"direction", {hand.circle->axis.x(), hand.circle->axis.y(), hand.circle->axis.z()}},
                             {"radius_m", hand.circle->radius_m},
                             {"arc_rad", hand.circle->arc_rad},
                             {"rms_m", hand.circle->rms_m}};
    if (hand.circle->parameter_covariance)
      o.extra["hand_hinge"]["radius_sigma_m"] = std::sqrt(std::max(0.0, (*hand.circle->parameter_covariance)(6, 6)));
  }
  return o;
}

void AdaptiveFusionOptions::Validate() const {
  fusion.Validate();
  if (window < 1) throw std::invalid_argument("AdaptiveFusionOptions.window must be >= 1");
  if (min_samples < 1) throw std::invalid_argument("AdaptiveFusionOptions.min_samples must be >= 1");
  if (!(max_scale >= 1) || !std::isfinite(max_scale))
    throw std::invalid_argument("AdaptiveFusionOptions.max_scale must be finite and >= 1");
  if (!(offset_correlation_frames >= 1) || !std::isfinite(offset_correlation_frames))
    throw std::invalid_argument("AdaptiveFusionOptions.offset_correlation_frames must be finite and >= 1");
  if (!(offset_min_chi2 >= 0) || !std::isfinite(offset_min_chi2))
    throw std::invalid_argument("AdaptiveFusionOptions.offset_min_chi2 must be finite and >= 0");
}

AdaptiveFuser::AdaptiveFuser(const AdaptiveFusionOptions& options) : options_(options) {
  options_.fusion.use_covariance = true;
  options_.Validate();
}

void AdaptiveFuser::Reset() { window_.clear(); }

std::pair<Eigen::Vector3d, Eigen::Matrix3d> AdaptiveFuser::CurrentOffset() const {
  if (!options_.estimate_vision_offset || static_cast<int>(window_.size()) < options_.min_samples)
    return {Eigen::Vector3d::Zero(), Eigen::Matrix3d::Zero()};
  Eigen::Matrix3d info = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const Innovation& k : window_) {
    const Eigen::Matrix3d w = (k.cv + k.cf).inverse();
    info += w;
    b += w * k.dp;
  }
  const Eigen::Matrix3d cov = info.inverse();
  const Eigen::Vector3d off = cov * b;
  // Significance (AdaptiveFusionOptions::offset_min_chi2): off·info·off = offᵀ cov⁻¹ off.
  if (off.dot(info * off) / options_.offset_correlation_frames < options_.offset_min_chi2)
    return {Eigen::Vector3d::Zero(), Eigen::Matrix3d::Zero()};
  return {off, cov};
}

double AdaptiveFuser::CurrentScale() const { return ScaleFor(CurrentOffset().first); }

double AdaptiveFuser::ScaleFor(const Eigen::Vector3d& off) const {
  if (static_cast<int>(window_.size()) < options_.min_samples) return 1.0;
  // Mean normalised squared disagreement at scale a, minus its expectation (3 degrees of freedom).
  auto excess = [&](double a) {
    double s = 0;
    for (const Innovation& k : window_) s += (k.dp - off).dot((a * k.cv + k.cf).ldlt().solve(k.dp - off));
    return s / static_cast<double>(window_.size()) - 3.0;
  };
  if (!(excess(1.0) > 0)) return 1.0;
  if (excess(options_.max_scale) >= 0) return options_.max_scale;
  double lo = 0.0, hi = std::log(options_.max_scale);  // bisection on log α: excess decreases with α
  for (int it = 0; it < 50; ++it) {
    const double mid = 0.5 * (lo + hi);
    (excess(std::exp(mid)) > 0 ? lo : hi) = mid;
  }
  return std::exp(0.5 * (lo + hi));
}

PoseWithCovariance AdaptiveFuser::AdjustVision(const PoseWithCovariance& vision, double* scale, Eigen::Vector3d* offset) const {
  if (scale) *scale = 1.0;
  if (offset) offset->setZero();
  if (!vision.covariance) return vision;
  const auto [off, off_cov] = CurrentOffset();
  const double a = ScaleFor(off);
  if (scale) *scale = a;
  if (offset) *offset = off;
  PoseWithCovariance v = vision;
  Eigen::Matrix<double, 6, 6> d = Eigen::Matrix<double, 6, 6>::Identity();
  d.topLeftCorner<3, 3>() *= std::sqrt(a);
  v.covariance = Eigen::Matrix<double, 6, 6>(d * (*vision.covariance) * d);
  v.position -= off;
  v.covariance->topLeftCorner<3, 3>() += options_.offset_correlation_frames * off_cov;
  return v;
}

void AdaptiveFuser::Observe(const PoseWithCovariance& vision, const PoseWithCovariance& force, bool vision_rejected) {
  if (!vision.covariance || !force.covariance || (vision_rejected && !options_.include_rejected)) return;
  window_.push_back({vision.position - force.position, vision.covariance->topLeftCorner<3, 3>(), force.covariance->topLeftCorner<3, 3>()});
  if (static_cast<int>(window_.size()) > options_.window) window_.erase(window_.begin());
}

FusedFrame AdaptiveFuser::Fuse(const PoseWithCovariance& vision, const PoseWithCovariance& force) {
  if (!vision.covariance || !force.covariance) return FuseTaskFrames(vision, force, options_.fusion);
  double a = 1.0;
  Eigen::Vector3d off = Eigen::Vector3d::Zero();
  FusedFrame out = FuseTaskFrames(AdjustVision(vision, &a, &off), force, options_.fusion);
  out.vision_scale = a;
  out.vision_offset = off;
  Observe(vision, force, out.vision_rejected);
  return out;
}

}  // namespace ajar::fusion
