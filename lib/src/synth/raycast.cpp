#include "ajar/synth/raycast.hpp"

#include <algorithm>
#include <cmath>

namespace ajar::synth {

namespace {

inline double IntersectBox(const Eigen::Vector3d& h, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_min) {
  double t0 = -kNoHit, t1 = kNoHit;
  for (int a = 0; a < 3; ++a) {
    const double inv = 1.0 / d[a];
    double ta = (-h[a] - o[a]) * inv, tb = (h[a] - o[a]) * inv;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (!(t0 <= t1) || !(t0 > t_min)) return kNoHit;
  return t0;
}

inline double IntersectCylinder(const Eigen::Vector3d& h, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                double t_min) {
  const double r = h.x(), hz = h.z();
  double best = kNoHit;
  const double a = d.x() * d.x() + d.y() * d.y();
  if (a > 1e-18) {
    const double b = o.x() * d.x() + o.y() * d.y();
    const double c = o.x() * o.x() + o.y() * o.y() - r * r;
    const double disc = b * b - a * c;
    if (disc >= 0.0) {
      const double t = (-b - std::sqrt(disc)) / a;
      if (t > t_min && std::abs(o.z() + t * d.z()) <= hz) best = t;
    }
  }
  if (d.z() != 0.0) {
    const double tz = ((d.z() > 0.0 ? -hz : hz) - o.z()) / d.z();  // the cap facing the ray
    if (tz > t_min && tz < best) {
      const double x = o.x() + tz * d.x(), y = o.y() + tz * d.y();
      if (x * x + y * y <= r * r) best = tz;
    }
  }
  return best;
}

inline double IntersectEllipsoid(const Eigen::Vector3d& h, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                 double t_min) {
  const Eigen::Vector3d os = o.cwiseQuotient(h), ds = d.cwiseQuotient(h);
  const double a = ds.squaredNorm(), b = os.dot(ds), c = os.squaredNorm() - 1.0;
  const double disc = b * b - a * c;
  if (disc < 0.0 || c < 0.0) return kNoHit;
  const double t = (-b - std::sqrt(disc)) / a;
  return t > t_min ? t : kNoHit;
}

}  // namespace

double IntersectLocal(Shape shape, const Eigen::Vector3d& h, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                      double t_min) {
  switch (shape) {
    case Shape::kBox: return IntersectBox(h, o, d, t_min);
    case Shape::kCylinder: return IntersectCylinder(h, o, d, t_min);
    case Shape::kEllipsoid: return IntersectEllipsoid(h, o, d, t_min);
  }
  return kNoHit;
}

Eigen::Vector3d NormalLocal(Shape shape, const Eigen::Vector3d& h, const Eigen::Vector3d& p) {
  switch (shape) {
    case Shape::kBox: {
      int axis = 0;
      double best = -1.0;
      for (int a = 0; a < 3; ++a) {
        const double f = std::abs(p[a]) / h[a];
        if (f > best) best = f, axis = a;
      }
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      n[axis] = p[axis] >= 0.0 ? 1.0 : -1.0;
      return n;
    }
    case Shape::kCylinder: {
      const double rho = std::hypot(p.x(), p.y());
      if (std::abs(std::abs(p.z()) - h.z()) < std::abs(rho - h.x()))
        return Eigen::Vector3d(0.0, 0.0, p.z() >= 0.0 ? 1.0 : -1.0);
      return rho > 0.0 ? Eigen::Vector3d(p.x() / rho, p.y() / rho, 0.0) : Eigen::Vector3d::UnitX();
    }
    case Shape::kEllipsoid:
      return Eigen::Vector3d(p.x() / (h.x() * h.x()), p.y() / (h.y() * h.y()), p.z() / (h.z() * h.z())).normalized();
  }
  return Eigen::Vector3d::UnitZ();
}

RayHit CastRay(const std::vector<Primitive>& primitives, const Eigen::Vector3d& origin_world,
               const Eigen::Vector3d& direction_world, double t_min, bool skip_glass) {
  RayHit hit;
  for (std::size_t i = 0; i < primitives.size(); ++i) {
    const Primitive& p = primitives[i];
    if (skip_glass && p.material.glass) continue;
    const Eigen::Isometry3d local_from_world = p.world_from_local.inverse();
    const double t = IntersectLocal(p.shape, p.half_extents_m, local_from_world * origin_world,
                                    local_from_world.linear() * direction_world, t_min);
    if (t < hit.t) {
      hit.t = t;
      hit.primitive = static_cast<int>(i);
    }
  }
  return hit;
}

}  // namespace ajar::synth
