#include "ajar/perception/door_perception.hpp"

#include "ajar/core/overlay.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "ajar/context/location_prior.hpp"
#include "ajar/core/image_io.hpp"
#include "ajar/io/image_files.hpp"
#include "ajar/core/models.hpp"
#include "ajar/features/keypoints.hpp"

namespace ajar {

namespace fs = std::filesystem;

namespace {

constexpr const char* kDetectorModel = "handle_detector.onnx";

std::string FormatScore(double score) {
  std::ostringstream o;
  o.precision(2);
  o << std::fixed << score;
  return o.str();
}

/// The handle boxes after the context steps and the front boxes of one detector run (Klingbeil
/// §III-A: height prior when the rig knows its height, else the image location prior; k-means
/// over the raw candidates seeded at the NMS boxes; the two-handle band).
struct DetectedBoxes {
  std::vector<features::HandleInput> handles;
  std::vector<Detection> fronts;
  std::vector<Detection> detections;  ///< as written to "detections": handles, then fronts
};

DetectedBoxes DetectWithContext(Detector& detector, const cv::Mat& image, const Rig& rig,
                                const std::optional<context::LocationPrior>& prior, const context::ContextOptions& options) {
  const DetectionResult res = detector.Detect(image);
  DetectedBoxes out;
  std::vector<Detection> nms_handles, raw_handles;
  for (const auto& d : res.detections) (d.class_name == "handle" ? nms_handles : out.fronts).push_back(d);
  for (const auto& d : res.raw)
    if (d.class_name == "handle") raw_handles.push_back(d);
  const std::vector<Detection> handles = context::ApplyContext(nms_handles, raw_handles, options, prior ? &*prior : nullptr,
                                                               &rig, image.cols, image.rows);
  for (const auto& h : handles) {
    features::HandleInput in;
    in.detection = h;
    out.handles.push_back(in);
  }
  out.detections = handles;
  out.detections.insert(out.detections.end(), out.fronts.begin(), out.fronts.end());
  return out;
}

/// The detector's options: the profile's (when named) over the caller's; the default model.
DetectorOptions ResolveDetectorOptions(const DoorPerceptionOptions& o, std::vector<std::string>& notes) {
  DetectorOptions d = o.detector;
  if (!o.detector_profile.empty()) {
    const fs::path dir = RequireModel("detector_profiles.json", o.model_dir).parent_path();
    std::string note;
    d = ApplyProfile(LoadDetectorProfiles(dir).Get(o.detector_profile), o.detector, &note);
    if (!note.empty()) notes.push_back(note);
  }
  if (d.model_path.empty()) {
    if (auto p = FindModel(kDetectorModel, o.model_dir)) d.model_path = *p;
  }
  return d;
}

std::string BoxText(const Box2d& b) {
  std::ostringstream s;
  s << b.x << "," << b.y << "," << b.w << "," << b.h;
  return s.str();
}

}  // namespace

context::ContextOptions DoorPerceptionOptions::DefaultContext() {
  context::ContextOptions c;
  c.use_prior = true;
  c.use_kmeans = c.use_band = false;
  return c;
}

void DoorPerceptionOptions::Validate() const {
  context.Validate();
  features.Validate();
  stereo.Validate();
  if (tracker_start == TrackerStart::kBox) {
    if (!tracker_box) throw std::invalid_argument("DoorPerceptionOptions.tracker_box is required with TrackerStart::kBox");
    const Box2d& b = *tracker_box;
    if (!(std::isfinite(b.x) && std::isfinite(b.y) && b.w > 0 && b.h > 0 && std::isfinite(b.w) && std::isfinite(b.h)))
      throw std::invalid_argument("DoorPerceptionOptions.tracker_box must be finite with w, h > 0");
  }
  if (!(tracker_start_score >= 0 && tracker_start_score <= 1))
    throw std::invalid_argument("DoorPerceptionOptions.tracker_start_score must be in [0, 1]");
  if (!(std::isfinite(frame_rate_hz) && frame_rate_hz > 0))
    throw std::invalid_argument("DoorPerceptionOptions.frame_rate_hz must be finite and > 0");
  if (!std::isfinite(time_offset_s)) throw std::invalid_argument("DoorPerceptionOptions.time_offset_s must be finite");
  if (hand && hand->trajectory.empty()) throw std::invalid_argument("DoorPerceptionOptions.hand.trajectory is empty");
}

struct DoorPerception::Impl {
  Rig rig;
  DoorPerceptionOptions o;
  std::vector<std::string> notes;
  std::unique_ptr<Detector> detector;
  std::optional<context::LocationPrior> prior;
  features::KeypointModel keypoints;
  // Stereo state.
  bool tracker_detects = false;  ///< the tracker waits for the detector's first handle box
  std::optional<stereo::StereoPipeline> pipeline;
  std::optional<fusion::VisionHandFuser> fuser;
  StereoSummary summary;
  long long frames_seen = 0;

  bool StereoOnly() const { return o.mode == PerceptionMode::kStereo; }

  void LoadModels() {
    const bool need_detector =
        o.load_detector && !(StereoOnly() && (o.tracker_start == TrackerStart::kBlob || o.tracker_start == TrackerStart::kBox));
    if (need_detector) {
      DetectorOptions d = ResolveDetectorOptions(o, notes);
      if (d.model_path.empty()) {
        std::string where;
        for (const auto& p : ModelSearchPath(o.model_dir)) where += " " + p.string();
        const std::string missing = std::string("no detector model (") + kDetectorModel + " in" +
                                    (where.empty() ? " no model folder" : where) + ")";
        if (o.mode == PerceptionMode::kFeatures)
          throw std::runtime_error(missing + "; give a model or boxes with every frame (load_detector = false)");
        if (StereoOnly() && o.tracker_start == TrackerStart::kDetect)
          throw std::runtime_error(missing + "; start the tracker from a box or the blob search");
        notes.push_back(missing + (StereoOnly() ? "" : ": frames need their own boxes") +
                        "; the tracker starts from its whole-image blob search");
      } else {
        if (StereoOnly()) {  // the tracker's start box only: handles above the start score
          d.score_threshold = o.tracker_start_score;
          d.classes = {"handle"};
        } else {
          d.keep_raw = d.keep_raw || o.context.use_kmeans;
        }
        detector = std::make_unique<Detector>(d);
        notes.push_back("detector " + d.model_path.string() +
                        (o.detector_profile.empty() ? "" : " (profile " + o.detector_profile + ")"));
      }
    }
    if (!StereoOnly()) {
      const fs::path kp = !o.keypoints_path.empty() ? o.keypoints_path : FindModel("keypoints.json", o.model_dir).value_or(fs::path());
      if (!kp.empty()) keypoints = features::LoadKeypointModel(kp);
      else notes.push_back("no keypoints.json found; using default keypoint constants");
      if (detector) {
        const fs::path pr = !o.prior_path.empty() ? o.prior_path : FindModel("handle_prior.json", o.model_dir).value_or(fs::path());
        if (!pr.empty()) prior = context::LoadLocationPrior(pr);
      }
    }
    tracker_detects = detector && (o.tracker_start == TrackerStart::kAuto || o.tracker_start == TrackerStart::kDetect);
    if (tracker_detects && StereoOnly())
      notes.push_back("the tracker starts from the first handle the detector finds (" + detector->options().model_path.string() + ")");
  }

  void StartTracker(const cv::Mat& left, const std::optional<Box2d>& box, FrameResult& r, const std::string& name,
                    std::vector<std::string>& frame_notes) {
    stereo::StereoPipelineOptions po = o.stereo;
    if (o.auto_handle_kind) {
      std::string kind = "lever";
      const std::optional<std::string> k = box ? stereo::HandleKindFromBox(left, *box, po.tracker) : std::nullopt;
      if (k) kind = *k;
      stereo::SetHandleKind(po.tracker, kind);
      r.extra["handle_kind"] = kind;
      frame_notes.push_back(name + ": handle kind " + kind +
                            (k ? " (from the start box's blob)" : box ? " (no blob in the start box; the default)" : " (no start box; the default)"));
    }
    pipeline.emplace(rig, po);
    if (box) pipeline->InitBox(*box);
  }

  PerceptionResult ProcessStereo(const PerceptionFrame& f, double t_s) {
    if (!rig.right) throw std::invalid_argument(f.image + ": a right image, but the rig has no right camera");
    RequireImageSize(f.right_bgr, rig.right->width, rig.right->height, f.image + ": right image", "the rig's right camera");
    PerceptionResult out;
    FrameResult& r = out.frame;
    ++summary.frames;
    if (!pipeline && tracker_detects) {
      const auto best = BestDetection(detector->Detect(f.left_bgr).detections, "handle", o.tracker_start_score);
      if (!best) {  // not started yet: no handle in view (or none found) so far
        ObjectResult none;
        none.status = "lost";
        none.reason = "tracker not started: no handle detected yet (--init " +
                      std::string(o.tracker_start == TrackerStart::kDetect ? "detect" : "auto") + ", score >= " +
                      FormatScore(o.tracker_start_score) + ")";
        r.objects = std::vector<ObjectResult>{none};
        if (fuser) {
          r.objects->push_back(fuser->Update(t_s, none));
          summary.fused += r.objects->back().task_frame.has_value();
          r.extra["t_s"] = t_s;
        }
        ++summary.lost;
        return out;
      }
      r.extra["init_detection"] = ToJson(*best);
      out.notes.push_back(f.image + ": tracker started from the detected handle box " + BoxText(best->box) + " (score " +
                          FormatScore(best->score) + ")");
      StartTracker(f.left_bgr, best->box, r, f.image, out.notes);
    }
    if (!pipeline) StartTracker(f.left_bgr, o.tracker_start == TrackerStart::kBox ? o.tracker_box : std::nullopt, r, f.image, out.notes);
    const stereo::StereoFrame sf = pipeline->Update(f.left_bgr, f.right_bgr);
    (sf.track.status == "measured" ? summary.measured : sf.track.status == "predicted" ? summary.predicted : summary.lost)++;
    summary.longest_unmeasured_run = std::max(summary.longest_unmeasured_run, sf.track.frames_unmeasured);
    r.objects = std::vector<ObjectResult>{stereo::ToObjectResult(sf)};
    if (fuser) {
      r.objects->push_back(fuser->Update(t_s, r.objects->front()));
      summary.fused += r.objects->back().task_frame.has_value();
      r.extra["t_s"] = t_s;
      if (const auto it = r.objects->back().extra.find("vision_offset_m"); it != r.objects->back().extra.end()) {
        const Eigen::Vector3d off((*it)[0].get<double>(), (*it)[1].get<double>(), (*it)[2].get<double>());
        if (off.norm() > 0) ++summary.offset_frames, summary.last_offset_m = off;
      }
    }
    if (auto d = stereo::ToDoorResult(sf)) r.door = *d;
    if (sf.axis_step && !sf.axis_step->ok) r.extra["axis_reason"] = sf.axis_step->reason;
    if (o.draw) {
      out.picture = stereo::DrawStereoFrame(f.left_bgr, rig.left, sf, fs::path(f.image).filename().string());
      if (fuser) stereo::DrawFusedFrame(out.picture, rig.left, r.objects->back());
    }
    return out;
  }

  PerceptionResult ProcessFeatures(const PerceptionFrame& f) {
    PerceptionResult out;
    FrameResult& r = out.frame;
    if (!f.warnings.empty()) r.extra["warnings"] = f.warnings;
    Rig frame_rig;
    const Rig* use_rig = &rig;
    if (f.gravity_in_camera) {
      frame_rig = rig;
      frame_rig.gravity_in_camera = f.gravity_in_camera->normalized();
      use_rig = &frame_rig;
    }
    features::FeatureInputs in;
    in.rig = use_rig;
    in.image_bgr = f.left_bgr;
    in.depth_m = f.depth_m;
    in.scan = f.scan;
    if (f.handles) {
      in.handles = *f.handles;
      in.fronts = f.fronts;
      std::vector<Detection> dets;
      for (const auto& h : in.handles) dets.push_back(h.detection);
      for (const auto& d : in.fronts) dets.push_back(d);
      r.detections = dets;
    } else {
      if (!detector) throw std::invalid_argument(f.image + ": no handle boxes given and no detector model loaded");
      DetectedBoxes db = DetectWithContext(*detector, f.left_bgr, *use_rig, prior, o.context);
      in.handles = std::move(db.handles);
      in.fronts = std::move(db.fronts);
      r.detections = std::move(db.detections);
    }
    const features::FrameFeatures ff = features::ExtractFeatures(in, keypoints, o.features);
    r.objects = ff.objects;
    if (ff.door) r.door = ff.door;
    if (o.draw) out.picture = DrawFeatures(f.left_bgr, rig.left, ff.objects, in.fronts, fs::path(f.image).filename().string());
    return out;
  }
};

DoorPerception::DoorPerception(Rig rig, DoorPerceptionOptions options) : impl_(std::make_unique<Impl>()) {
  options.Validate();
  rig.Validate();
  impl_->rig = std::move(rig);
  impl_->o = std::move(options);
  Impl& m = *impl_;
  if (m.o.mode == PerceptionMode::kStereo) {
    if (!m.rig.right) throw std::invalid_argument("DoorPerception: stereo mode needs a rig with a right camera");
    const stereo::StereoPipeline validate(m.rig, m.o.stereo);  // bad options fail here, before any frame
  }
  if (m.o.hand) m.fuser.emplace(m.o.hand->trajectory, m.o.hand->options);
  m.LoadModels();
}

DoorPerception::~DoorPerception() = default;
DoorPerception::DoorPerception(DoorPerception&&) noexcept = default;
DoorPerception& DoorPerception::operator=(DoorPerception&&) noexcept = default;

PerceptionResult DoorPerception::Process(const PerceptionFrame& frame) {
  Impl& m = *impl_;
  // Counted before anything can fail, so the default times stay with the frames.
  const double t_s = frame.t_s ? *frame.t_s : m.o.time_offset_s + static_cast<double>(m.frames_seen) / m.o.frame_rate_hz;
  ++m.frames_seen;
  if (frame.left_bgr.empty()) throw std::invalid_argument(frame.image + ": empty image");
  if (frame.gravity_in_camera && !(frame.gravity_in_camera->allFinite() && frame.gravity_in_camera->norm() > 1e-6))
    throw std::invalid_argument(frame.image + ": gravity_in_camera must be a finite, non-zero vector");
  const bool stereo = m.o.mode == PerceptionMode::kStereo || (m.o.mode == PerceptionMode::kAuto && !frame.right_bgr.empty());
  PerceptionResult out;
  if (stereo) {
    if (frame.right_bgr.empty()) throw std::invalid_argument(frame.image + ": no right image (stereo mode)");
    RequireImageSize(frame.left_bgr, m.rig.left.width, m.rig.left.height, frame.image + ": image", "the rig's left camera");
    out = m.ProcessStereo(frame, t_s);
  } else {
    out = m.ProcessFeatures(frame);
  }
  out.frame.image = frame.image;
  out.frame.width = frame.left_bgr.cols;
  out.frame.height = frame.left_bgr.rows;
  out.frame.extra["t_s"] = t_s;
  const std::string frame_id = !m.o.frame_id.empty() ? m.o.frame_id : !m.rig.left.name.empty() ? m.rig.left.name : "camera";
  if (out.frame.objects)
    for (ObjectResult& o : *out.frame.objects)
      if (o.task_frame) o.task_frame->frame_id = frame_id;
  return out;
}

const Rig& DoorPerception::rig() const { return impl_->rig; }
const DoorPerceptionOptions& DoorPerception::options() const { return impl_->o; }
const std::vector<std::string>& DoorPerception::notes() const { return impl_->notes; }
const Detector* DoorPerception::detector() const { return impl_->detector.get(); }
StereoSummary DoorPerception::stereo_summary() const { return impl_->summary; }

PerceptionFrame LoadPerceptionFrame(const InputItem& item, const PerceptionFrameLoad& load) {
  if (item.error) throw std::runtime_error(*item.error);
  PerceptionFrame f;
  f.image = item.image.string();
  f.left_bgr = LoadImageBgr(item.image);
  if (load.right && item.right) f.right_bgr = LoadImageBgr(*item.right);
  const bool tolerate = load.tolerate_one_sensor && load.depth && load.scan;
  std::vector<std::string> errors;
  auto sibling = [&](const std::optional<fs::path>& path, auto&& read) {
    if (!path) return;
    try {
      read(*path);
    } catch (const std::exception& e) {
      if (!tolerate) throw;
      errors.push_back(e.what());
    }
  };
  if (load.depth)
    sibling(item.depth, [&](const fs::path& p) {
      cv::Mat d = LoadDepthMetres(p);
      if (load.require_registered_depth)
        RequireImageSize(d, f.left_bgr.cols, f.left_bgr.rows, p.string() + ": depth image", "the colour image",
                         "the depth must be registered to the colour camera, pixel for pixel");
      f.depth_m = std::move(d);
    });
  if (load.scan) sibling(item.scan, [&](const fs::path& p) { f.scan = LoadLaserScan(p); });
  if (load.gravity && item.gravity) f.gravity_in_camera = LoadGravityJson(*item.gravity);
  if (!errors.empty()) {
    if (f.depth_m.empty() && !f.scan) {
      std::string all = errors.front();
      for (std::size_t i = 1; i < errors.size(); ++i) all += "; " + errors[i];
      throw std::runtime_error(all);
    }
    f.warnings = std::move(errors);
  }
  return f;
}

cv::Mat DrawFeatures(const cv::Mat& bgr, const PinholeCamera& camera, const std::vector<ObjectResult>& objects,
                     const std::vector<Detection>& fronts, const std::string& caption) {
  cv::Mat img = bgr.clone();
  const OverlayStyle style = OverlayStyle::For(img.size());
  const cv::Scalar kMeasured(0, 220, 255), kLost(0, 0, 255), kFront(170, 170, 170), kP1(0, 0, 255), kP2(255, 80, 0);
  const cv::Scalar kAxis[3] = {cv::Scalar(0, 0, 255), cv::Scalar(0, 200, 0), cv::Scalar(255, 0, 0)};
  auto rect = [](const Box2d& b) { return cv::Rect(cv::Point(cvRound(b.x), cvRound(b.y)), cv::Point(cvRound(b.x + b.w), cvRound(b.y + b.h))); };
  for (const auto& f : fronts) cv::rectangle(img, rect(f.box), kFront, style.thickness, cv::LINE_AA);
  double axis_m = 0.08;  // one length for every frame of the picture: the longest any handle needs
  for (const ObjectResult& o : objects) {
    if (!o.task_frame) continue;
    const Eigen::Isometry3d T = o.task_frame->Isometry();
    const auto c = camera.Project(T.translation());
    const auto e = camera.Project(T * Eigen::Vector3d(0.08, 0, 0));
    const auto e2 = camera.Project(T * Eigen::Vector3d(0, 0.08, 0));
    if (!c || !e || !e2) continue;
    const double px = std::max((*e - *c).norm(), (*e2 - *c).norm());
    if (px > 1e-6 && px < style.min_axis_px) axis_m = std::max(axis_m, std::min(0.5, 0.08 * style.min_axis_px / px));
  }
  LabelLayout layout(img.size());
  if (!caption.empty()) layout.Reserve(DrawCaption(img, caption, style));
  layout.Reserve(cv::Rect(img.cols * 2 / 3, img.rows * 3 / 4, img.cols - img.cols * 2 / 3, img.rows - img.rows * 3 / 4));  // legend corner
  bool any_lost = false;
  for (const ObjectResult& o : objects) {
    const bool ok = o.status == "measured";
    any_lost |= !ok;
    const cv::Scalar colour = ok ? kMeasured : kLost;
    if (o.box) cv::rectangle(img, rect(*o.box), colour, style.thickness, cv::LINE_AA);
    if (o.task_frame) {
      const Eigen::Isometry3d T = o.task_frame->Isometry();
      const auto c = camera.Project(T.translation());
      for (int k = 0; k < 3 && c; ++k) {
        const auto e = camera.Project(T * (axis_m * Eigen::Vector3d::Unit(k)));
        if (e) cv::arrowedLine(img, cv::Point2d(c->x(), c->y()), cv::Point2d(e->x(), e->y()), kAxis[k], style.thickness + 1, cv::LINE_AA, 0, 0.15);
      }
    }
    // Rings, not dots: the handle under them stays visible.
    if (o.p1_img) cv::circle(img, cv::Point2d(o.p1_img->x(), o.p1_img->y()), style.marker_px, kP1, style.thickness + 1, cv::LINE_AA);
    if (o.p2_img) cv::circle(img, cv::Point2d(o.p2_img->x(), o.p2_img->y()), style.marker_px, kP2, style.thickness + 1, cv::LINE_AA);
  }
  for (const ObjectResult& o : objects) {
    if (!o.box) continue;
    const bool ok = o.status == "measured";
    std::string label = o.type.value_or("handle");
    if (ok) {
      if (o.turn && !o.turn->empty()) label += " " + *o.turn;
      label += " " + o.source.value_or("");
    } else {
      label += " " + o.status.value_or("lost") + (o.reason ? ": " + o.reason->substr(0, 48) + (o.reason->size() > 48 ? "..." : "") : "");
    }
    if (const auto at = layout.Place(rect(*o.box), LabelSize(label, style))) DrawLabel(img, label, *at, ok ? kMeasured : kLost, style);
  }
  char axes[64];
  std::snprintf(axes, sizeof(axes), "axes x red, y green, z blue (%.0f cm)", axis_m * 100);
  std::vector<LegendRow> rows = {{"handle measured", kMeasured}};
  if (any_lost) rows.push_back({"handle not measured", kLost});
  if (!fronts.empty()) rows.push_back({"door / front box", kFront});
  rows.push_back({"p1 rotation axis point", kP1});
  rows.push_back({"p2 push / grasp point", kP2});
  rows.push_back({axes, kAxis[0]});
  if (layout.dropped() > 0) rows.push_back({std::to_string(layout.dropped()) + " labels left out (no room)", cv::Scalar(255, 255, 255)});
  OverlayStyle small = style;
  small.font_scale *= 0.85;
  DrawLegend(img, rows, small);
  if (objects.empty()) DrawNote(img, "no handle", style);
  return img;
}

PerceptionMode ParsePerceptionMode(const std::string& name) {
  if (name == "auto") return PerceptionMode::kAuto;
  if (name == "features") return PerceptionMode::kFeatures;
  if (name == "stereo") return PerceptionMode::kStereo;
  throw std::invalid_argument("unknown perception mode '" + name + "' (expected auto, features or stereo)");
}

TrackerStart ParseTrackerStart(const std::string& name) {
  if (name == "auto") return TrackerStart::kAuto;
  if (name == "detect") return TrackerStart::kDetect;
  if (name == "blob") return TrackerStart::kBlob;
  throw std::invalid_argument("unknown tracker start '" + name + "' (expected auto, detect, blob or a box)");
}

}  // namespace ajar
