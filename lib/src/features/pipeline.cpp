#include "ajar/features/pipeline.hpp"

#include "ajar/core/image_io.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>

namespace ajar::features {

SensorMode ParseSensorMode(const std::string& name) {
  if (name == "auto") return SensorMode::kAuto;
  if (name == "depth") return SensorMode::kDepth;
  if (name == "laser") return SensorMode::kLaser;
  throw std::invalid_argument("unknown sensor '" + name + "' (expected auto, depth or laser)");
}

void FeatureOptions::Validate() const {
  depth.Validate();
  laser.Validate();
  if (!(box_sigma_px >= 0)) throw std::invalid_argument("FeatureOptions.box_sigma_px must be >= 0");
  if (!(gravity_sigma_rad >= 0)) throw std::invalid_argument("FeatureOptions.gravity_sigma_rad must be >= 0");
  if (!(max_front_tilt_rad >= 0)) throw std::invalid_argument("FeatureOptions.max_front_tilt_rad must be >= 0");
  if (!(min_on_plane_fraction >= 0 && min_on_plane_fraction <= 1))
    throw std::invalid_argument("FeatureOptions.min_on_plane_fraction must be in [0, 1]");
  if (!(kind_ambiguity_weight >= 0 && kind_ambiguity_weight < 1 && kind_ambiguity_band_m >= 0))
    throw std::invalid_argument("FeatureOptions.kind_ambiguity_weight must be in [0, 1) and kind_ambiguity_band_m >= 0");
  if (!(knob_line.width_m > 0 && knob_line.width_per_tan_m >= 0 && knob_line.max_tan > 0 && knob_line.margin_m >= 0))
    throw std::invalid_argument("FeatureOptions.knob_line: width_m must be > 0, width_per_tan_m >= 0, max_tan > 0, margin_m >= 0");
  handle.Validate();
  image.Validate();
}

namespace {

struct Measured {
  bool ok = false;
  std::string reason;
  std::string source;
  DoorPlane plane;          // plane the frame is built on (before the offset)
  PoseWithCovariance frame;
  std::optional<Eigen::Vector3d> p2;
  std::optional<LaserDoor> laser_door;
  std::optional<Keypoints> kp;  // view-refined keypoints used for the 3D step
  std::optional<HandleKind> kind;  // kind measured from the handle's depth pixels
  bool refined = false;            // p1 / p2 from the handle's depth pixels (not the box keypoints)
  std::optional<HandleDepthMeasurement> handle;  // that measurement
  std::optional<TurnSide> side;                  // turn side measured in depth or the image (when used)
  std::optional<HandleImageMeasurement> image;   // the handle measured in the colour image (laser path)
  bool scan_plane_unverified = false;            // laser: the front's crossing of the scan plane not checked
};

// Makes keypoints for a view (nullopt = constants) and, when given, the door plane (for the kind).
using KeypointFn = std::function<Keypoints(const std::optional<KeypointView>&, const DoorPlane*)>;

// Keypoints seen against a door plane: the view of the box-centre ray in the handle frame.
Keypoints KeypointsOnPlane(const KeypointFn& make, const PinholeCamera& cam, const Box2d& box, const DoorPlane& plane,
                           const Eigen::Vector3d& gravity, bool use_view) {
  if (!use_view) return make(std::nullopt, &plane);
  const auto R = HandleFrameRotation(plane.normal_in_cam, gravity);
  if (!R) return make(std::nullopt, &plane);
  return make(ViewOf(cam.UnprojectToRay(box.Centre()), *R), &plane);
}

// Metric width and height of a box back-projected onto the plane moved `offset_m` toward the camera.
std::optional<std::pair<double, double>> MetricSize(const PinholeCamera& cam, const Box2d& b, const DoorPlane& plane,
                                                    double offset_m) {
  auto hit = [&](double u, double v) { return IntersectRayPlane(cam.UnprojectToRay({u, v}), plane, offset_m); };
  const double cx = b.x + 0.5 * b.w, cy = b.y + 0.5 * b.h;
  const auto l = hit(b.x, cy), r = hit(b.x + b.w, cy), t = hit(cx, b.y), d = hit(cx, b.y + b.h);
  if (!l || !r || !t || !d) return std::nullopt;
  return std::make_pair((*r - *l).norm(), (*d - *t).norm());
}

// Median valid depth (z) inside a box, subsampled; nullopt with fewer than 5 valid pixels.
// The task-frame inputs of one handle, the same for the depth and the laser door plane.
TaskFrameInputs MakeTaskFrameInputs(const Keypoints& kp, const DoorPlane& plane, const KeypointParams& kpar,
                                    const Eigen::Vector3d& gravity_in_camera, double gravity_sigma_rad) {
  TaskFrameInputs t;
  t.p1_img = kp.p1_img;
  t.p1_cov_px2 = kp.p1_cov_px2;
  t.plane = plane;
  t.offset_m = kpar.offset_m;
  t.offset_sigma_m = kpar.sigma_offset_m;
  t.gravity_in_camera = gravity_in_camera;
  t.gravity_sigma_rad = gravity_sigma_rad;
  return t;
}

std::optional<double> MedianDepthInBox(const cv::Mat& depth, const Box2d& b) {
  const int u0 = std::max(0, static_cast<int>(std::ceil(b.x))), u1 = std::min(depth.cols - 1, static_cast<int>(std::floor(b.x + b.w)));
  const int v0 = std::max(0, static_cast<int>(std::ceil(b.y))), v1 = std::min(depth.rows - 1, static_cast<int>(std::floor(b.y + b.h)));
  const int step = std::max(1, static_cast<int>(std::sqrt(std::max(1.0, (u1 - u0 + 1.0) * (v1 - v0 + 1.0) / 400.0))));
  std::vector<float> z;
  for (int v = v0; v <= v1; v += step)
    for (int u = u0; u <= u1; u += step) {
      const float d = depth.at<float>(v, u);
      if (std::isfinite(d) && d > 0.f) z.push_back(d);
    }
  if (z.size() < 5) return std::nullopt;
  std::nth_element(z.begin(), z.begin() + static_cast<std::ptrdiff_t>(z.size() / 2), z.end());
  return z[z.size() / 2];
}

// Box keypoints of a handle cut by the image border at the end that defines p1 (a knob anywhere;
// a bar at an end of its long side; a lever at its axis end) are not a measurement: the reason.
std::optional<std::string> BoxTruncation(const Box2d& b, HandleKind kind, TurnSide side, int width, int height) {
  const bool l = b.x <= 0.5, r = b.x + b.w >= width - 1.5, t = b.y <= 0.5, d = b.y + b.h >= height - 1.5;
  bool cut = false;
  switch (kind) {
    case HandleKind::kKnob: cut = l || r || t || d; break;
    case HandleKind::kBar: cut = b.h > b.w ? (t || d) : (l || r); break;
    case HandleKind::kLever: cut = side == TurnSide::kAxisLeft ? l : r; break;
  }
  if (!cut) return std::nullopt;
  return "handle box cut by the image border at the end that defines its key point (" + HandleKindName(kind) + ")";
}

// The handle context FromDepth() needs besides the keypoint functions.
struct HandleContext {
  std::optional<HandleKind> given_kind;  // from the input (else inferred)
  TurnSide side = TurnSide::kAxisLeft;
  std::string front_class = "door";
  std::function<HandleKind()> kind;      // the kind as inferred so far
};

Measured FromDepth(const FeatureInputs& in, const KeypointFn& make, const std::function<KeypointParams()>& params,
                   const Box2d& box, const std::optional<Box2d>& front_box, const HandleContext& hc,
                   const FeatureOptions& o) {
  Measured m;
  m.source = "depth";
  const PinholeCamera& cam = in.rig->left;
  const std::optional<double> z_handle = MedianDepthInBox(in.depth_m, box);
  // The KMR iiwa mask first; with depth_fallback_masks, when it shows no usable door surface
  // (holes, not planar, seen edge-on: a drawer top, a cabinet edge), its plane is not the surface
  // around the handle, or its frame disagrees with the depth measured on the handle, the masks
  // below and beside the box. With handle_from_depth, p1 / p2 come from the handle's own pixels
  // (MeasureHandleInDepth); the box keypoints (α β γ) on the first usable plane are the fallback.
  std::string why;
  std::optional<Measured> box_fallback;
  // The plane refined on the front around the handle (or as fitted).
  auto refined_plane = [&](const DepthPlaneFit& fit) {
    if (!(o.plane_refine_factor > 0)) return fit;
    const double g = std::max(40.0, o.plane_refine_factor * std::max(box.w, box.h));
    double x0 = box.x - g, y0 = box.y - g, x1 = box.x + box.w + g, y1 = box.y + box.h + g;
    if (front_box) {
      x0 = std::max(x0, front_box->x + 2), y0 = std::max(y0, front_box->y + 2);
      x1 = std::min(x1, front_box->x + front_box->w - 2), y1 = std::min(y1, front_box->y + front_box->h - 2);
    }
    const Box2d grown{box.x - 2, box.y - 2, box.w + 4, box.h + 4};
    DepthPlaneFit r = fit;
    if (x1 > x0 && y1 > y0)
      if (const auto p = RefineDoorPlane(in.depth_m, cam, fit.plane, Box2d{x0, y0, x1 - x0, y1 - y0}, grown, o.depth))
        if (p->normal_in_cam.dot(fit.plane.normal_in_cam) > std::cos(0.2)) r.plane = *p;
    return r;
  };
  auto box_keypoint_frame = [&](const DepthPlaneFit& fit0, std::string& reason) -> std::optional<Measured> {
    const DepthPlaneFit fit = refined_plane(fit0);
    const Keypoints kp = KeypointsOnPlane(make, cam, box, fit.plane, in.rig->gravity_in_camera, o.view_keypoints);
    if (const auto cut = BoxTruncation(box, hc.kind(), hc.side, cam.width, cam.height)) {
      reason = *cut;
      return std::nullopt;
    }
    const KeypointParams kpar = params();
    const auto frame = ComputeTaskFrame(
        cam, MakeTaskFrameInputs(kp, fit.plane, kpar, in.rig->gravity_in_camera, o.gravity_sigma_rad));
    if (!frame) {
      reason = "the keypoint ray does not meet the door plane in front of the camera";
      return std::nullopt;
    }
    if (z_handle && std::abs(frame->position.z() - *z_handle) > o.max_handle_depth_gap_m) {
      reason = "handle frame at z = " + std::to_string(frame->position.z()) + " m but the depth on the handle is " +
               std::to_string(*z_handle) + " m (wrong surface in the mask?)";
      return std::nullopt;
    }
    Measured r = m;
    r.kp = kp;
    r.frame = *frame;
    r.plane = fit.plane;
    if (kp.p2_img) r.p2 = IntersectRayPlane(cam.UnprojectToRay(*kp.p2_img), fit.plane, kpar.offset_m);
    r.ok = true;
    return r;
  };
  for (const Box2d& mask : PlaneMaskCandidates(box, front_box, in.depth_m.cols, in.depth_m.rows, o.depth)) {
    if (!o.depth_fallback_masks && !why.empty()) break;
    if (mask.Area() <= 0) continue;
    const DepthPlaneFit fit0 = FitDoorPlaneInMask(in.depth_m, cam, mask, o.depth);
    std::string reason = fit0.reason;
    if (fit0.ok) {
      const double cos_view = std::abs(fit0.plane.normal_in_cam.dot(cam.UnprojectToRay(box.Centre())));
      const double tilt = std::asin(std::min(1.0, std::abs(fit0.plane.normal_in_cam.dot(in.rig->gravity_in_camera.normalized()))));
      if (cos_view < std::cos(o.max_view_angle_rad)) {
        reason = "door plane seen edge-on (" + std::to_string(static_cast<int>(std::acos(cos_view) * 180 / M_PI)) +
                 " deg from its normal; wrong surface in the mask?)";
      } else if (tilt > o.max_front_tilt_rad) {
        reason = "plane in the mask tilted " + std::to_string(static_cast<int>(std::lround(tilt * 180 / M_PI))) +
                 " deg out of the vertical (a top surface, not a front)";
      } else if (!o.handle_from_depth) {
        if (auto r = box_keypoint_frame(fit0, reason)) return *r;
      } else {
        HandleDepthMeasurement hm = MeasureHandleInDepth(in.depth_m, cam, box, fit0.plane, in.rig->gravity_in_camera,
                                                         hc.given_kind, hc.side, hc.front_class, o.handle);
        DepthPlaneFit fit = fit0;
        if (hm.ok && hm.OnPlaneFraction() >= o.min_on_plane_fraction) {
          // Refine the plane on the front around the handle and measure the handle on it again.
          const DepthPlaneFit ref = refined_plane(fit0);
          const HandleDepthMeasurement hm2 = MeasureHandleInDepth(in.depth_m, cam, box, ref.plane, in.rig->gravity_in_camera,
                                                                  hc.given_kind, hc.side, hc.front_class, o.handle);
          if (hm2.ok) hm = hm2, fit = ref;
        }
        if (hm.ok && hm.OnPlaneFraction() >= o.min_on_plane_fraction) {
          Keypoints kp;
          kp.p1_img = hm.p1_img;
          kp.p1_cov_px2 = hm.p1_cov_px2;
          kp.p2_img = hm.p2_img;
          TaskFrameInputs t;
          t.p1_img = hm.p1_img;
          t.p1_cov_px2 = hm.p1_cov_px2;
          t.plane = fit.plane;
          t.offset_m = hm.standoff_m;
          t.offset_sigma_m = hm.standoff_sigma_m;
          t.gravity_in_camera = in.rig->gravity_in_camera;
          t.gravity_sigma_rad = o.gravity_sigma_rad;
          if (const auto frame = ComputeTaskFrame(cam, t)) {
            m.kp = kp;
            m.frame = *frame;
            m.frame.position = hm.p1_in_cam;
            m.plane = fit.plane;
            m.p2 = hm.p2_in_cam;
            m.kind = hm.kind;
            m.refined = true;
            m.handle = hm;
            if (o.handle.turn_side_from_depth && hm.side_from_depth) m.side = hm.side_from_depth;
            m.ok = true;
            return m;
          }
          reason = "degenerate handle frame";
        } else if (hm.ok) {
          reason = "only " + std::to_string(static_cast<int>(std::lround(100 * hm.OnPlaneFraction()))) +
                   " % of the box around the handle lies on the plane (wrong surface in the mask?)";
        } else {
          reason = "handle: " + hm.reason;
          // A handle cut by the image border has no p1 to measure, from its box neither.
          if (hm.truncated) {
            m.reason = "depth: " + reason;
            return m;
          }
          // A plane that passes the checks but shows no handle (far, specular): the box keypoints on it.
          std::string r2;
          if (!box_fallback && hm.OnPlaneFraction() >= o.min_on_plane_fraction) {
            if (auto r = box_keypoint_frame(fit0, r2)) box_fallback = r;
            else reason += "; box keypoints: " + r2;
          }
        }
      }
    }
    if (why.empty()) why = reason;
  }
  if (box_fallback) return *box_fallback;
  m.reason = "depth: " + (why.empty() ? std::string("plane mask outside the image") : why);
  return m;
}

/// Laser step 1: with the front's box known, the scan points seen inside its columns (their bearing
/// from the camera): the door line is fitted on them, not on the casing, the wall or the room
/// beyond a leaf whose edge the handle ray passes (extension of Klingbeil §III-B.1). Empty = the
/// papers' window around the ray's first hit (no front box, or too few points on it).
std::vector<char> ScanPointsOnFront(const std::vector<Eigen::Vector2d>& pts, const Eigen::Isometry3d& L, const PinholeCamera& cam,
                                    const std::optional<Box2d>& front_box, const FeatureOptions& o) {
  std::vector<char> on_front;
  if (front_box && o.laser_points_in_front_box) {
    const Eigen::Isometry3d C = L.inverse();
    on_front.resize(pts.size(), 0);
    int n_on = 0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const Eigen::Vector3d pc = C * Eigen::Vector3d(pts[i].x(), pts[i].y(), 0.0);
      if (!(pc.z() > 0)) continue;
      const double u = cam.fx * pc.x() / pc.z() + cam.cx;
      if (u > front_box->x + 2 && u < front_box->x + front_box->w - 2) on_front[i] = 1, ++n_on;
    }
    if (n_on < o.laser.line.min_inliers) on_front.clear();  // too few: the papers' window
  }
  return on_front;
}

/// Laser step 2: a horizontal scan measures only fronts that cross its plane: with the front's box
/// known and its bottom edge inside the image, that edge (on the scanned vertical plane, below the
/// handle) must not lie above the scan plane (a wall cabinet, an upper drawer: the scan shows the
/// wall or another front there). Sets scan_plane_unverified where that cannot be checked; returns
/// the reason when the front does not reach the scan plane.
std::optional<std::string> CheckScanPlaneCrossing(const Eigen::Isometry3d& L, const PinholeCamera& cam, const Box2d& box,
                                                  const std::optional<Box2d>& front_box, const LaserDoor& door,
                                                  const HandleContext& hc, const FeatureOptions& o, Measured& m) {
  const bool crossing_checked = front_box && front_box->y + front_box->h < cam.height - 1.5 - o.laser.front_border_margin_px &&
                                std::isfinite(o.laser.max_front_bottom_above_scan_m);
  m.scan_plane_unverified = front_box && !crossing_checked && hc.front_class != "door";
  if (crossing_checked) {
    const Eigen::Vector2d bottom(box.Centre().x(), front_box->y + front_box->h);
    if (const auto pb = IntersectRayPlane(cam.UnprojectToRay(bottom), door.plane)) {
      const double above = (L * *pb).z();
      if (above > o.laser.max_front_bottom_above_scan_m) {
        return "laser: the front does not reach the scan plane (its bottom edge is " +
                   std::to_string(static_cast<int>(std::lround(above * 100))) +
                   " cm above it: a wall cabinet or an upper drawer; the scan shows another surface there)";
      }
    }
  }
  return std::nullopt;
}

/// A close kind call's other kind: its p1_img and standoff (the frame becomes a two-kind mixture).
struct OtherKind {
  std::optional<Eigen::Vector2d> p1_img;
  double offset_m = 0.0;
};

/// Laser step 3: the handle's silhouette in the colour image against the laser's door plane
/// (MeasureHandleInImage; extension of Klingbeil §III-B): p1_img / p2_img, kind and lever turn side
/// replace the box keypoints' where the silhouette gives them; the kind of a door handle seen from
/// its free end's side from the silhouette's lower end; a close kind call's other kind. False
/// (m.reason set) when the border cuts the handle where its point is.
bool RefineWithSilhouette(const FeatureInputs& in, const PinholeCamera& cam, const Box2d& box,
                          const std::optional<Box2d>& front_box, const LaserDoor& door, const KeypointModel& model,
                          const HandleContext& hc, const FeatureOptions& o, Keypoints& kp, KeypointParams& kpar,
                          OtherKind& alt, Measured& m) {
  HandleImageMeasurement hm = MeasureHandleInImage(in.image_bgr, cam, box, front_box, door.plane,
                                                         in.rig->gravity_in_camera,
                                                         o.kind_from_image ? hc.given_kind : std::optional<HandleKind>(hc.kind()),
                                                         hc.kind(), hc.side,
                                                         model, o.image);
  std::optional<KeypointView> view;
  if (const auto Rh = HandleFrameRotation(door.plane.normal_in_cam, in.rig->gravity_in_camera))
    view = ViewOf(cam.UnprojectToRay(box.Centre()), *Rh);
  const double s_abs = view ? std::abs(view->s) : 0.0;
  // A door handle seen from its free end's side, no wider than a knob there: the silhouette's
  // lower end tells the lever's arm from a knob (see kind_image_min_tan).
  const double lower_end_m = std::min(hm.end_height_left_m, hm.end_height_right_m);
  bool zone_decided = false;
  if (!hc.given_kind && !o.kind_from_image && o.kind_image_min_tan > 0 && hc.front_class == "door" && view &&
      !hm.silhouette_is_box && lower_end_m > 0 && !hm.vertical) {
    const double s_free = hc.side == TurnSide::kAxisLeft ? view->s : -view->s;  // > 0: seen from the axis side
    const auto size = MetricSize(cam, box, door.plane, 0.03);
    if (s_free < -o.kind_image_min_tan && size && size->first <= o.knob_line.At(view->s) + o.knob_line.margin_m) {
      const HandleKind k = lower_end_m < o.kind_image_lever_end_m ? HandleKind::kLever : HandleKind::kKnob;
      zone_decided = true;
      if (k != hm.kind) {
        hm = MeasureHandleInImage(in.image_bgr, cam, box, front_box, door.plane, in.rig->gravity_in_camera, k, k,
                                  hc.side, model, o.image);
        kp = ComputeKeypoints(box, k, hc.side, model, o.box_sigma_px, o.view_keypoints ? view : std::nullopt);
        kpar = model.For(k);
        m.kind = k;
      }
    }
  }
  // Whether a silhouette of kind k gives the keypoints (else the box keypoints α β γ do): levers
  // up to image_lever_max_view_tangent (beyond it from the axis-side end), knobs from
  // image_knob_min_view_tangent on, bars always.
  auto silhouette_points = [&](const HandleImageMeasurement& h, HandleKind k) {
    return h.ok && (k == HandleKind::kLever  ? s_abs <= o.image_lever_max_view_tangent || h.lever_from_axis_end
                    : k == HandleKind::kKnob ? s_abs >= o.image_knob_min_view_tangent
                                             : true);
  };
  const bool use_points = silhouette_points(hm, hm.kind);
  // A kind decided near its boundary (the width within kind_ambiguity_band_m of the knob line's
  // margin, or by the silhouette's lower end): the other kind's p1 enters the covariance.
  if (!hc.given_kind && !o.kind_from_image && o.kind_ambiguity_weight > 0 && view && !hm.vertical) {
    const HandleKind cur = hm.ok || hm.kind_from_image ? hm.kind : m.kind.value_or(hc.kind());
    const bool door_front = hc.front_class == "door";
    std::optional<HandleKind> other;
    if (cur == HandleKind::kKnob) other = door_front ? HandleKind::kLever : HandleKind::kBar;
    else if ((cur == HandleKind::kLever && door_front) || (cur == HandleKind::kBar && !door_front)) other = HandleKind::kKnob;
    const auto size = MetricSize(cam, box, door.plane, 0.03);
    if (other && size &&
        (zone_decided ||
         std::abs(size->first - o.knob_line.At(view->s) - o.knob_line.margin_m) < o.kind_ambiguity_band_m)) {
      const HandleImageMeasurement h2 = MeasureHandleInImage(in.image_bgr, cam, box, front_box, door.plane,
                                                             in.rig->gravity_in_camera, *other, *other, hc.side, model,
                                                             o.image);
      if (silhouette_points(h2, *other)) alt.p1_img = h2.p1_img;
      else if (!h2.truncated)
        alt.p1_img = ComputeKeypoints(box, *other, hc.side, model, o.box_sigma_px, o.view_keypoints ? view : std::nullopt).p1_img;
      alt.offset_m = model.For(*other).offset_m;
    }
  }
  if (hm.ok && !use_points) {
    // The silhouette's kind (and side), the box keypoints' points.
    const TurnSide sd = hm.side_from_image && o.image.turn_side_from_image ? *hm.side_from_image : hc.side;
    kp = ComputeKeypoints(box, hm.kind, sd, model, o.box_sigma_px, o.view_keypoints ? view : std::nullopt);
    kpar = model.For(hm.kind);
    m.kind = hm.kind;
    if (hm.side_from_image && o.image.turn_side_from_image) m.side = hm.side_from_image;
  } else if (hm.ok) {
    kp.p1_img = hm.p1_img;
    kp.p1_cov_px2 = hm.p1_cov_px2;
    kp.p2_img = hm.p2_img;
    kpar = model.For(hm.kind);
    m.kind = hm.kind;
    if (hm.side_from_image && o.image.turn_side_from_image) m.side = hm.side_from_image;
    m.image = hm;
  } else if (hm.truncated) {
    m.kp = kp;
    m.kind = hm.kind;
    m.reason = "laser: handle: " + hm.reason;
    return false;
  }
  return true;
}

/// Laser step 4: Klingbeil's Eq. 1 — p1's ray with the scan (FuseRayWithScan), the task frame on the
/// door line's plane through that point, its covariance with the unverified-front and two-kind
/// terms, and p2 on the scan (or the plane). False (m.reason set) when a step fails.
bool FrameOnScan(const FeatureInputs& in, const std::vector<Eigen::Vector2d>& pts, const Eigen::Isometry3d& L,
                 const PinholeCamera& cam, const LaserDoor& door, const Keypoints& kp, const KeypointParams& kpar,
                 const OtherKind& alt, const FeatureOptions& o, Measured& m) {
  const Eigen::Vector3d ray1 = cam.UnprojectToRay(kp.p1_img);
  const LaserPoint p1 = FuseRayWithScan(ray1, pts, door, L, kpar.offset_m, o.laser);
  if (!p1.ok) {
    m.reason = "laser: " + p1.reason;
    return false;
  }
  // The frame's plane: the door line's normal, through the Eq. 1 point (moved back by the offset),
  // so ComputeTaskFrame reproduces t* v and propagates the laser's local noise (σ_t along the ray).
  DoorPlane plane = door.plane;
  plane.d_m = kpar.offset_m - plane.normal_in_cam.dot(p1.p_in_cam);
  const double cos_inc = std::abs(plane.normal_in_cam.dot(ray1.normalized()));
  plane.cov(2, 2) = std::max(plane.cov(2, 2), std::pow(p1.sigma_t_m * cos_inc, 2));
  const auto frame =
      ComputeTaskFrame(cam, MakeTaskFrameInputs(kp, plane, kpar, in.rig->gravity_in_camera, o.gravity_sigma_rad));
  if (!frame) {
    m.reason = "laser: degenerate handle frame";
    return false;
  }
  m.frame = *frame;
  m.frame.position = p1.p_in_cam;
  // A front not checked against the scan plane may stand out of the scanned surface: the offset's
  // σ along the door normal, as a displacement along the ray (LaserFusionOptions::unverified_front_sigma_m).
  if (m.scan_plane_unverified && o.laser.unverified_front_sigma_m > 0 && m.frame.covariance) {
    const Eigen::Vector3d u = ray1.normalized() / std::max(0.2, cos_inc);
    m.frame.covariance->topLeftCorner<3, 3>() += std::pow(o.laser.unverified_front_sigma_m, 2) * u * u.transpose();
  }
  // A close kind call: the frame is a two-kind mixture (weight w for the other kind), its position
  // covariance grows by w (1 − w) d dᵀ, d the other kind's p1 − this p1.
  if (alt.p1_img && m.frame.covariance) {
    const LaserPoint pa = FuseRayWithScan(cam.UnprojectToRay(*alt.p1_img), pts, door, L, alt.offset_m, o.laser);
    if (pa.ok) {
      const Eigen::Vector3d d = pa.p_in_cam - p1.p_in_cam;
      const double w = o.kind_ambiguity_weight;
      m.frame.covariance->topLeftCorner<3, 3>() += w * (1 - w) * d * d.transpose();
    }
  }
  m.plane = plane;
  if (kp.p2_img) {
    const LaserPoint p2 = FuseRayWithScan(cam.UnprojectToRay(*kp.p2_img), pts, door, L, kpar.offset_m, o.laser);
    if (p2.ok) m.p2 = p2.p_in_cam;
    else m.p2 = IntersectRayPlane(cam.UnprojectToRay(*kp.p2_img), plane, kpar.offset_m);
  }
  return true;
}

Measured FromLaser(const FeatureInputs& in, const std::vector<Eigen::Vector2d>& pts, const KeypointFn& make,
                   const std::function<KeypointParams()>& params, const KeypointModel& model, const Box2d& box,
                   const std::optional<Box2d>& front_box, const HandleContext& hc, const FeatureOptions& o) {
  Measured m;
  m.source = "laser";
  if (!in.scan) {
    m.reason = "laser: no scan";
    return m;
  }
  if (!in.rig->laser_from_camera) {
    m.reason = "laser: the rig has no laser_from_camera";
    return m;
  }
  const Eigen::Isometry3d& L = *in.rig->laser_from_camera;
  const PinholeCamera& cam = in.rig->left;
  const std::vector<char> on_front = ScanPointsOnFront(pts, L, cam, front_box, o);
  const LaserDoor door = FitDoorFromScan(pts, L, cam.UnprojectToRay(box.Centre()), in.rig->gravity_in_camera, o.laser, on_front);
  if (!door.ok) {
    m.reason = "laser: " + door.reason;
    return m;
  }
  if (auto reason = CheckScanPlaneCrossing(L, cam, box, front_box, door, hc, o, m)) {
    m.reason = *reason;
    return m;
  }
  Keypoints kp = KeypointsOnPlane(make, cam, box, door.plane, in.rig->gravity_in_camera, o.view_keypoints);
  KeypointParams kpar = params();
  OtherKind alt;
  if (o.handle_from_image && !in.image_bgr.empty() &&
      !RefineWithSilhouette(in, cam, box, front_box, door, model, hc, o, kp, kpar, alt, m))
    return m;
  m.kp = kp;
  if (!m.image)
    if (const auto cut = BoxTruncation(box, m.kind.value_or(hc.kind()), hc.side, cam.width, cam.height)) {
      m.reason = "laser: " + *cut;
      return m;
    }
  if (!FrameOnScan(in, pts, L, cam, door, kp, kpar, alt, o, m)) return m;
  m.laser_door = door;
  m.ok = true;
  return m;
}

}  // namespace

FrameFeatures ExtractFeatures(const FeatureInputs& in, const KeypointModel& model, const FeatureOptions& o) {
  o.Validate();
  if (!in.rig) throw std::invalid_argument("ExtractFeatures: inputs.rig is required");
  if (!in.depth_m.empty() && in.depth_m.type() != CV_32FC1)
    throw std::invalid_argument("ExtractFeatures: depth must be CV_32FC1 metres");
  const PinholeCamera& cam = in.rig->left;
  if (!in.depth_m.empty())
    RequireImageSize(in.depth_m, cam.width, cam.height, "ExtractFeatures: the depth image", "the rig's left camera");
  if (!in.image_bgr.empty())
    RequireImageSize(in.image_bgr, cam.width, cam.height, "ExtractFeatures: the colour image", "the rig's left camera");
  std::vector<Eigen::Vector2d> scan_pts;
  if (in.scan) scan_pts = in.scan->PointsInLaser();
  FrameFeatures out;
  for (const HandleInput& h : in.handles) {
    const Box2d& box = h.detection.box;
    ObjectResult obj;
    obj.class_name = h.detection.class_name.empty() ? "handle" : h.detection.class_name;
    obj.score = h.detection.score;
    obj.box = box;
    const auto front = EnclosingFront(box, in.fronts);
    const std::string front_class = front ? front->class_name : "door";
    HandleKind kind = h.kind ? *h.kind : InferHandleKind(box, front_class);
    TurnSide side;
    if (h.hinge_side && (*h.hinge_side == "left" || *h.hinge_side == "right")) side = TurnSideFromHinge(*h.hinge_side);
    else if (front) side = TurnSideFromDoorBox(box, front->box);
    else side = box.Centre().x() > 0.5 * cam.width ? TurnSide::kAxisRight : TurnSide::kAxisLeft;
    // With a door plane, an unknown kind is re-inferred from the box's metric size on it.
    const KeypointFn make = [&](const std::optional<KeypointView>& view, const DoorPlane* plane) {
      // The box's width on the door minus the parallax of the parts at the door (rosette) against
      // those ~5 cm out (knob, arm) in an oblique view: o.kind_parallax_m · |s| (chosen on the
      // fitting seeds 101-103: knob/lever right 95.7 % against 93.0 % without it).
      if (!h.kind && plane && o.kind_knob_line) {
        if (const auto size = MetricSize(cam, box, *plane, 0.03))
          kind = InferHandleKindKnobLine(size->first, size->second, view ? view->s : 0.0, front_class, o.knob_line);
      } else if (!h.kind && plane && (!view || std::abs(view->s) < 2.0)) {
        if (const auto size = MetricSize(cam, box, *plane, 0.03))
          kind = InferHandleKindMetric(size->first - o.kind_parallax_m * (view ? std::abs(view->s) : 0.0), size->second,
                                       front_class, o.lever_min_width_m, o.kind_parallax_m > 0 ? 0.0 : 1.0);
      }
      return ComputeKeypoints(box, kind, side, model, o.box_sigma_px, view);
    };
    const Keypoints kp = make(std::nullopt, nullptr);
    const std::function<KeypointParams()> params = [&] { return model.For(kind); };
    const HandleContext hctx{h.kind, side, front_class, [&] { return kind; }};
    obj.p1_img = kp.p1_img;
    if (kp.p2_img) obj.p2_img = kp.p2_img;

    Measured m;
    std::string reasons;
    const bool has_depth = !in.depth_m.empty();
    const bool try_depth = o.sensor == SensorMode::kDepth || (o.sensor == SensorMode::kAuto && has_depth);
    const bool try_laser = o.sensor == SensorMode::kLaser || (o.sensor == SensorMode::kAuto && in.scan);
    if (try_depth) {
      if (has_depth)
        m = FromDepth(in, make, params, box, front ? std::optional<Box2d>(front->box) : std::nullopt,
                      hctx, o);
      else m.reason = "depth: no depth image";
      if (!m.ok) reasons = m.reason;
    }
    if (!m.ok && try_laser) {
      m = FromLaser(in, scan_pts, make, params, model, box, front ? std::optional<Box2d>(front->box) : std::nullopt, hctx,
                    o);
      if (!m.ok) reasons += (reasons.empty() ? "" : "; ") + m.reason;
    }
    if (!try_depth && !try_laser) reasons = "no depth image or laser scan";
    if (m.kp) {
      obj.p1_img = m.kp->p1_img;
      obj.p2_img = m.kp->p2_img;
    }
    if (m.kind) kind = *m.kind;
    if (m.side) side = *m.side;
    obj.turn = kind == HandleKind::kLever ? TurnDirection(side) : std::string();
    obj.type = HandleKindName(kind);
    if (m.ok) {
      obj.p1 = m.frame.position;
      obj.p2 = m.p2;
      obj.v1 = m.plane.normal_in_cam;
      obj.source = m.source;
      obj.status = "measured";
      // Where p1 / p2 came from: the handle's own depth pixels or the box keypoints (α β γ).
      obj.extra["keypoints_from"] = m.refined ? "handle_depth" : (m.image ? "handle_image" : "box");
      if (m.scan_plane_unverified) obj.extra["scan_plane_unverified"] = true;
      if (m.image) {
        obj.extra["handle_px"] = m.image->handle_px;
        obj.extra["kind_from_image"] = m.image->kind_from_image;
        if (m.image->cut_by_border) obj.extra["cut_by_image_border"] = true;
        if (m.image->side_from_image) obj.extra["turn_from_image"] = TurnDirection(*m.image->side_from_image);
      }
      if (m.handle) {
        obj.extra["handle_standoff_m"] = m.handle->standoff_m;
        obj.extra["handle_thickness_m"] = m.handle->thickness_m;
        obj.extra["handle_length_m"] = m.handle->length_m;
        if (m.handle->cut_by_border) obj.extra["cut_by_image_border"] = true;
        obj.extra["handle_px"] = m.handle->body_px;
        if (m.handle->rosette_contrast) obj.extra["rosette_contrast"] = *m.handle->rosette_contrast;
        if (m.handle->rosette_step_m) obj.extra["rosette_step_m"] = *m.handle->rosette_step_m;
        if (m.handle->side_from_depth) obj.extra["turn_from_depth"] = TurnDirection(*m.handle->side_from_depth);
      }
      obj.task_frame = m.frame;
      if (!out.door) {
        DoorResult d;
        // The door surface itself (without the handle offset).
        d.plane = m.plane.Coefficients();
        if (m.laser_door) {
          d.extra["robot_distance_m"] = m.laser_door->distance_m;
          d.extra["robot_angle_rad"] = m.laser_door->angle_rad;
          if (m.laser_door->opening_angle_rad) d.angle_rad = *m.laser_door->opening_angle_rad;
        }
        d.extra["source"] = m.source;
        out.door = d;
      }
    } else {
      obj.status = "lost";
      obj.reason = reasons.empty() ? m.reason : reasons;
    }
    out.objects.push_back(std::move(obj));
  }
  return out;
}

}  // namespace ajar::features
