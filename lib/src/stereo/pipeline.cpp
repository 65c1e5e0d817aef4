// ARMAR §III-B sequence pipeline. See ajar/stereo/pipeline.hpp.
#include "ajar/stereo/pipeline.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <stdexcept>

namespace ajar::stereo {

void StereoPipelineOptions::Validate() const {
  tracker.Validate();
  axis.Validate();
  if (axis_window < 1) throw std::invalid_argument("StereoPipelineOptions.axis_window must be >= 1");
  if (!(handle_axis_sigma_rad >= 0 && std::isfinite(handle_axis_sigma_rad)))
    throw std::invalid_argument("StereoPipelineOptions.handle_axis_sigma_rad must be >= 0");
  if (!(midpoint_model_sigma_m > 0 && std::isfinite(midpoint_model_sigma_m)))
    throw std::invalid_argument("StereoPipelineOptions.midpoint_model_sigma_m must be > 0");
}

StereoPipeline::StereoPipeline(Rig rig, StereoPipelineOptions options)
    : rig_(std::move(rig)), options_(std::move(options)), tracker_(rig_, options_.tracker) {
  options_.Validate();
  if (!rig_.right || !rig_.right_from_left) throw std::invalid_argument("StereoPipeline: the rig has no right camera");
  if (options_.axis.hinge != HingeSide::kAuto) {
    hinge_side_ = options_.axis.hinge == HingeSide::kLeft ? "left" : "right";
    tracker_.SetGammaR(Eigen::Vector2d(options_.axis.hinge == HingeSide::kLeft ? -1.0 : 1.0, 0.0));
    gamma_fixed_ = true;
  }
}

void StereoPipeline::InitBox(const Box2d& box) {
  init_box_ = box;
  tracker_.InitBox(box);
}

StereoFrame StereoPipeline::Update(const cv::Mat& left, const cv::Mat& right) {
  StereoFrame out;
  out.track = tracker_.Update(left, right);
  const bool measured = out.track.status == "measured" && out.track.ip;
  const bool want_axis = options_.axis_every_frame || static_cast<int>(window_.size()) < options_.axis_window;
  if (measured && want_axis) {
    HandleObservation h;
    h.ip_img = out.track.ip_img;
    h.ip = *out.track.ip;
    if (out.track.other_end_img) {
      // Exclude the whole blob: a circle around its middle.
      h.ip_img = 0.5 * (out.track.ip_img + *out.track.other_end_img);
      h.exclusion_radius_px = 0.5 * (out.track.ip_img - *out.track.other_end_img).norm();
      if (out.track.mp) h.ip = *out.track.mp;
    }
    DoorAxisOptions ao = options_.axis;
    if (!hinge_side_.empty()) ao.hinge = hinge_side_ == "left" ? HingeSide::kLeft : HingeSide::kRight;
    DoorAxis a = EstimateDoorAxis(rig_, left, right, h, ao);
    if (a.ok) {
      if (!gamma_fixed_) {
        hinge_side_ = a.hinge_side;
        gamma_fixed_ = true;
        const Eigen::Vector2d g(hinge_side_ == "left" ? -1.0 : 1.0, 0.0);
        if (g.dot(tracker_.options().gamma_r_img) < 0.5) {
          // Γ_R was assumed; redo this frame's measurement with the hinge side found.
          tracker_.SetGammaR(g);
          tracker_.Reset();
          if (init_box_) tracker_.InitBox(*init_box_);
          out.track = tracker_.Update(left, right);
        }
      }
      if (options_.axis_every_frame) {
        axis_ = RefineAxisOverPairs(rig_, {AxisObservation{a.axis_left, a.axis_right, Eigen::Isometry3d::Identity()}}, a.axis);
      } else {
        // Only the same edge joins the window (mixing parallel edges would skew the 3D line).
        const bool consistent = !axis_ || (LineAngle(axis_->direction, a.axis.direction) < 0.02 &&
                                           LineDistanceAt(a.axis, *axis_, a.axis.point) < 0.015);
        if (consistent) {
          window_.push_back(AxisObservation{a.axis_left, a.axis_right, Eigen::Isometry3d::Identity()});
          const Line3d start = axis_ ? *axis_ : a.axis;
          const Line3d refined = RefineAxisOverPairs(rig_, window_, start);
          if (LineAngle(refined.direction, start.direction) < 0.035) axis_ = refined;
          else axis_ = start;
        }
      }
    }
    out.axis_step = std::move(a);
  }
  out.hinge_side = hinge_side_;
  if (axis_) tracker_.SetHingeAxis(*axis_);  // the hinge motion model of the tracker's prediction
  if (axis_ && out.track.ip) {
    Line3d ax = *axis_;
    ax.point += (*out.track.ip - ax.point).dot(ax.direction) * ax.direction;  // at handle height
    out.axis = ax;
    // Eq. 4 at a point of the handle: the lever's far end (tip) when measured — its stereo
    // position is clean, while the I_p end lies on the rosette behind the proud lever and
    // triangulates several centimetres off — else M_p, else I_p.
    const bool at_far_end = out.track.far_end && !out.track.vertical_bar;
    const Eigen::Vector3d on_handle = at_far_end ? *out.track.far_end : out.track.mp ? *out.track.mp : *out.track.ip;
    out.normal_at_handle = DoorNormalAtHandle(ax, on_handle, options_.axis.handle_standoff_m);
    if (out.normal_at_handle) {
      const Eigen::Matrix3d point_cov = at_far_end && out.track.far_end_covariance.trace() > 0
                                            ? out.track.far_end_covariance
                                            : Eigen::Matrix3d(out.track.Covariance().topLeftCorner<3, 3>());
      const Eigen::Vector3d q = on_handle - ax.point;
      const double r = (q - q.dot(ax.direction) * ax.direction).norm();
      const double sa = options_.handle_axis_sigma_rad;
      const double var_n = out.normal_at_handle->dot(point_cov * *out.normal_at_handle);
      out.normal_sigma_rad = r > 1e-3 ? std::sqrt(sa * sa + var_n / (r * r)) : M_PI;
    }
    // Γ_R for the next frame as ARMAR gets it from its model: the image direction from the handle
    // toward the hinge axis at handle height (stays right as the door swings and the lever turns).
    if (out.track.status == "measured") {
      if (const auto hinge_px = rig_.left.Project(ax.point)) {
        const Eigen::Vector2d g = *hinge_px - out.track.ip_img;
        if (g.norm() > 1.0) tracker_.SetGammaR(g.normalized());
      }
    }
    if (out.normal_at_handle) {
      if (!closed_normal_) closed_normal_ = out.normal_at_handle;
      out.angle_rad = ApertureAngle(*out.normal_at_handle, *closed_normal_);
      // A lever lies in a plane parallel to the door face and is horizontal: with N_p known, the
      // handle direction is up × N_p (sign of the measured one), far better than the direction
      // between the two triangulated blob ends (whose I_p end sits on the rosette, behind the lever).
      if (out.track.handle_axis && options_.handle_axis_from_normal && !out.track.vertical_bar) {
        Eigen::Vector3d x = ax.direction.cross(*out.normal_at_handle);
        if (x.norm() > 1e-6) {
          x.normalize();
          if (x.dot(*out.track.handle_axis) < 0) x = -x;
          const std::optional<double> off = tracker_.midpoint_offset_m();
          // A knob (HandleTrackerOptions::knob) is not a lever: its M_p stays the tracker's, and x
          // only orients the task frame.
          const bool lever_model = !tracker_.options().knob;
          if (lever_model && out.track.far_end && options_.correct_tip_rim && out.track.far_end_radius_m > 0) {
            // The silhouette's far end is a point of the end cap's rim, not the centre line's end:
            // for an end disc of radius r with normal x seen along v, the rim point farthest along
            // the lever's image direction is r·w, w = sign(cos α)(cos α·x − v)/sin α, cos α = x·v.
            const Eigen::Vector3d v = out.track.far_end->normalized();
            const double ca = x.dot(v), sa = std::sqrt(std::max(0.0, 1.0 - ca * ca));
            if (sa > 0.2) {
              const Eigen::Vector3d w = (ca >= 0 ? 1.0 : -1.0) * (ca * x - v) / sa;
              out.track.far_end = *out.track.far_end - out.track.far_end_radius_m * w;
            }
          }
          if (lever_model && out.track.far_end && off && tracker_.options().midpoint_from_far_end) {
            out.track.mp = *out.track.far_end - *off * x;
            if (out.track.status == "measured" && out.track.far_end_covariance.trace() > 0) {
              // Covariance of far_end − off·x: the far end's (pixels through the triangulation),
              // the direction's error (σ_x across x, times the offset) and the model term.
              const double sx = *off * options_.handle_axis_sigma_rad, sm = options_.midpoint_model_sigma_m;
              // A colour-gated measurement: the tracker's gate term lies along its own (I_p to far
              // end) direction; M_p = far end − off·x moves along x, so the term goes along x here.
              Eigen::Matrix3d far_cov = out.track.far_end_covariance;
              if (out.track.colour_gated && out.track.handle_axis) {
                const Eigen::Vector3d a = *out.track.handle_axis;
                const double ga = out.track.gated_axial_sigma_m;
                far_cov += ga * ga * (x * x.transpose() - a * a.transpose());
              }
              out.track.position_covariance = far_cov +
                                              sx * sx * (Eigen::Matrix3d::Identity() - x * x.transpose()) +
                                              sm * sm * Eigen::Matrix3d::Identity();
              out.track.sigma_m = std::sqrt(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(out.track.position_covariance).eigenvalues().maxCoeff());
              tracker_.RefineLastMidpoint(*out.track.mp, out.track.position_covariance);
            }
          } else if (lever_model && out.track.status == "measured" && out.track.ip && off &&
                     !tracker_.options().midpoint_from_far_end) {
            out.track.mp = *out.track.ip + *off * x;
          }
          out.track.handle_axis = x;
        }
      }
      if (out.track.mp && out.track.handle_axis)
        out.camera_from_task = ArmarTaskFrame(*out.track.mp, *out.normal_at_handle, *out.track.handle_axis);
    }
  }
  return out;
}

ObjectResult ToObjectResult(const StereoFrame& f) {
  ObjectResult o;
  o.class_name = "handle";
  o.source = "stereo";
  o.status = f.track.status;
  if (!f.track.reason.empty() && f.track.status != "measured") o.reason = f.track.reason;
  if (f.track.initialised) o.ip_img = f.track.ip_img;
  o.ip = f.track.ip;
  o.mp = f.track.mp;
  o.handle_axis = f.track.handle_axis;
  o.v1 = f.normal_at_handle;
  if (f.camera_from_task) {
    PoseWithCovariance p = PoseWithCovariance::FromIsometry(*f.camera_from_task, "camera");
    Eigen::Matrix<double, 6, 6> c = f.track.Covariance();
    if (f.normal_sigma_rad > 0) {
      const Eigen::Matrix3d R = f.camera_from_task->linear();
      const double sn2 = f.normal_sigma_rad * f.normal_sigma_rad, sz2 = f.track.sigma_rad * f.track.sigma_rad;
      c.bottomRightCorner<3, 3>() = R * Eigen::Vector3d(sn2, sn2, sz2).asDiagonal() * R.transpose();
    }
    p.covariance = c;
    o.task_frame = p;
  }
  o.extra["frames_unmeasured"] = f.track.frames_unmeasured;
  if (f.track.status == "measured" && f.track.colour_gated) {
    // Measured through the colour gate (HandleTrackerOptions::reacquire_by_colour): its covariance
    // includes the gate term.
    o.extra["colour_gated"] = true;
    o.extra["gate_sigma_m"] = f.track.gate_sigma_m;
    o.extra["gated_axial_sigma_m"] = f.track.gated_axial_sigma_m;
  }
  return o;
}

std::optional<DoorResult> ToDoorResult(const StereoFrame& f) {
  if (!f.axis) return std::nullopt;
  DoorResult d;
  d.hinge_point = f.axis->point;
  d.hinge_direction = f.axis->direction;
  d.normal_at_handle = f.normal_at_handle;
  if (f.normal_at_handle) {
    Eigen::Vector4d plane;
    plane << *f.normal_at_handle, -f.normal_at_handle->dot(f.axis->point);
    d.plane = plane;
  }
  d.angle_rad = f.angle_rad;
  d.extra["hinge_side"] = f.hinge_side;
  return d;
}

}  // namespace ajar::stereo

#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "ajar/core/overlay.hpp"

namespace ajar::stereo {

cv::Mat DrawStereoFrame(const cv::Mat& left_bgr, const PinholeCamera& camera, const StereoFrame& f, const std::string& caption) {
  cv::Mat img = left_bgr.clone();
  const OverlayStyle style = OverlayStyle::For(img.size());
  const int t = style.thickness;
  auto P = [](const Eigen::Vector2d& p) { return cv::Point(cvRound(p.x()), cvRound(p.y())); };
  const cv::Scalar kSearch(0, 220, 255), kChosen(255, 255, 0), kAccepted(0, 200, 0), kRejected(150, 150, 150),
      kHinge(0, 140, 255), kIp(255, 0, 255);
  const cv::Scalar kAxis[3] = {cv::Scalar(0, 0, 255), cv::Scalar(0, 255, 0), cv::Scalar(255, 0, 0)};
  if (f.track.searched.radius_px > 0)
    cv::circle(img, P(f.track.searched.centre_px), cvRound(f.track.searched.radius_px), kSearch, t, cv::LINE_AA);
  for (int i = 0; i < static_cast<int>(f.track.left_blobs.size()); ++i) {
    const PowerBlob& b = f.track.left_blobs[i];
    const cv::Scalar c = i == f.track.left_blob ? kChosen : b.accepted ? kAccepted : kRejected;
    const double ang = std::atan2(b.main_axis.y(), b.main_axis.x()) * 180.0 / M_PI;
    cv::ellipse(img, P(b.centroid), cv::Size(std::max(1, cvRound(2 * b.sigma1_px)), std::max(1, cvRound(2 * b.sigma2_px))), ang, 0,
                360, c, i == f.track.left_blob ? t + 1 : t, cv::LINE_AA);
  }
  if (f.axis) {
    const auto a = camera.Project(f.axis->point - 1.0 * f.axis->direction);
    const auto b = camera.Project(f.axis->point + 1.0 * f.axis->direction);
    if (a && b) cv::line(img, P(*a), P(*b), kHinge, t + 1, cv::LINE_AA);
  }
  double axis_m = 0.05;
  if (f.camera_from_task) {
    const Eigen::Isometry3d& T = *f.camera_from_task;
    const auto o = camera.Project(T.translation());
    if (o) {  // at least OverlayStyle::min_axis_px long (the length is in the legend)
      double px = 0;
      for (int k = 0; k < 2; ++k)
        if (const auto e = camera.Project(T * Eigen::Vector3d(0.05 * Eigen::Vector3d::Unit(k)))) px = std::max(px, (*e - *o).norm());
      if (px > 1e-6 && px < style.min_axis_px) axis_m = std::min(0.5, 0.05 * style.min_axis_px / px);
      for (int k = 0; k < 3; ++k)
        if (const auto e = camera.Project(T * Eigen::Vector3d(axis_m * Eigen::Vector3d::Unit(k))))
          cv::arrowedLine(img, P(*o), P(*e), kAxis[k], t + 1, cv::LINE_AA, 0, 0.15);
      cv::circle(img, P(*o), style.marker_px / 2 + 1, kAxis[0], cv::FILLED, cv::LINE_AA);
    }
  }
  if (f.track.initialised) cv::circle(img, P(f.track.ip_img), style.marker_px + 2, kIp, t + 1, cv::LINE_AA);
  // Caption: the file, the status and M_p, so a sequence of pictures reads as a log.
  std::string cap = caption.empty() ? "" : caption + "  ";
  cap += f.track.status;
  if (f.track.mp) {
    char mp[96];
    std::snprintf(mp, sizeof(mp), "  M_p %.3f %.3f %.3f m", f.track.mp->x(), f.track.mp->y(), f.track.mp->z());
    cap += mp;
  }
  if (!f.hinge_side.empty()) cap += "  hinge " + f.hinge_side;
  DrawCaption(img, cap, style);
  char axes[64];
  std::snprintf(axes, sizeof(axes), "task frame x y z (%.0f cm)", axis_m * 100);
  // Only what this picture shows.
  std::vector<LegendRow> rows;
  if (f.track.searched.radius_px > 0) rows.push_back({"search area", kSearch});
  bool accepted = false, rejected = false;
  for (int i = 0; i < static_cast<int>(f.track.left_blobs.size()); ++i) {
    if (i == f.track.left_blob) continue;
    (f.track.left_blobs[i].accepted ? accepted : rejected) = true;
  }
  if (f.track.left_blob >= 0) rows.push_back({"blob chosen", kChosen});
  if (accepted) rows.push_back({"blob accepted", kAccepted});
  if (rejected) rows.push_back({"blob rejected", kRejected});
  if (f.track.initialised) rows.push_back({"I_p", kIp});
  if (f.axis) rows.push_back({"hinge axis", kHinge});
  if (f.camera_from_task) rows.push_back({axes, kAxis[0]});
  OverlayStyle small = style;
  small.font_scale *= 0.85;
  DrawLegend(img, rows, small);
  return img;
}

void DrawFusedFrame(cv::Mat& img, const PinholeCamera& camera, const ObjectResult& fused) {
  auto P = [](const Eigen::Vector2d& p) { return cv::Point(cvRound(p.x()), cvRound(p.y())); };
  std::string line = "fused: " + fused.status.value_or("?");
  if (fused.extra.contains("vision_gain"))
    line += " V_g " + std::to_string(fused.extra["vision_gain"].get<double>()).substr(0, 4);
  if (fused.extra.contains("fusion_mode")) line += " " + fused.extra["fusion_mode"].get<std::string>();
  if (fused.extra.contains("vision_rejected") && fused.extra["vision_rejected"].get<bool>()) line += " gated";
  if (fused.extra.contains("hand_pull") && fused.extra["hand_pull"].get<std::string>() == "circle") line += " z:circle";
  const OverlayStyle style = OverlayStyle::For(img.size());
  const cv::Size s = LabelSize(line, style);
  DrawLabel(img, line, cv::Rect(0, s.height + 2, std::min(s.width, img.cols), s.height), cv::Scalar(40, 40, 40), style);
  if (!fused.task_frame) return;
  const Eigen::Isometry3d T = fused.task_frame->Isometry();
  const auto o = camera.Project(T.translation());
  if (!o) return;
  const cv::Scalar col[3] = {cv::Scalar(0, 0, 255), cv::Scalar(0, 255, 0), cv::Scalar(255, 0, 0)};
  for (int k = 0; k < 3; ++k)
    if (const auto e = camera.Project(T * Eigen::Vector3d(0.08 * Eigen::Vector3d::Unit(k))))
      cv::line(img, P(*o), P(*e), col[k], 1, cv::LINE_AA);
  cv::circle(img, P(*o), 5, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
}

}  // namespace ajar::stereo
