// Python bindings of ajar (issue 35), pybind11: numpy images in, Python dicts in the `ajar/1`
// schema (docs/schema.md) out — the same dicts `json.loads` gives for the lines the `ajar` tool
// writes. A thin adapter: every algorithm is the library's; this file converts and calls.
//
//   import ajar, cv2
//   rig = ajar.load_rig("datasets/samples/mixed/rig.yaml")
//   perception = ajar.DoorPerception(rig, mode="features")
//   line = perception.process(cv2.imread("000000.png"), depth=cv2.imread("000000_depth.png", -1))
//   print(line["objects"][0]["task_frame"])
//
// Conventions (docs/conventions.md): colour images are OpenCV's BGR order (cv2.imread), uint8;
// depth is float metres (NaN invalid) or uint16 millimetres; boxes [x, y, w, h] pixels; poses in the
// left camera's optical frame, metres. The GIL is released while the library works, so several
// Python threads may each run their own DoorPerception / Detector.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <cmath>
#include <cstdint>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>
#include <vector>

#include "ajar/core/inputs.hpp"
#include "ajar/core/laser.hpp"
#include "ajar/core/models.hpp"
#include "ajar/core/output.hpp"
#include "ajar/core/rig.hpp"
#include "ajar/core/version.hpp"
#include "ajar/detect/detector.hpp"
#include "ajar/io/image_files.hpp"
#include "ajar/io/video.hpp"
#include "ajar/perception/door_perception.hpp"
#include "ajar/stereo/pipeline.hpp"
#include "ajar/synth/generator.hpp"

namespace py = pybind11;
namespace fs = std::filesystem;

namespace {

// --- JSON -> Python ------------------------------------------------------------------------------

/// A JSON value as the Python object json.loads gives for the tool's line: dicts keep the key order,
/// non-finite numbers are None (nlohmann writes them as null), strings that are not UTF-8 (file names)
/// decode with surrogateescape, as json.loads does with the tool's \udcXX escapes.
py::object ToPy(const nlohmann::ordered_json& j) {
  using T = nlohmann::ordered_json::value_t;
  switch (j.type()) {
    case T::null:
    case T::discarded:
    case T::binary:
      return py::none();
    case T::boolean:
      return py::bool_(j.get<bool>());
    case T::number_integer:
      return py::int_(j.get<std::int64_t>());
    case T::number_unsigned:
      return py::int_(j.get<std::uint64_t>());
    case T::number_float: {
      const double v = j.get<double>();
      return std::isfinite(v) ? py::object(py::float_(v)) : py::object(py::none());
    }
    case T::string: {
      const auto& s = j.get_ref<const std::string&>();
      PyObject* o = PyUnicode_DecodeUTF8(s.data(), static_cast<Py_ssize_t>(s.size()), "surrogateescape");
      if (!o) throw py::error_already_set();
      return py::reinterpret_steal<py::object>(o);
    }
    case T::array: {
      py::list l;
      for (const auto& v : j) l.append(ToPy(v));
      return l;
    }
    case T::object: {
      py::dict d;
      for (const auto& [k, v] : j.items()) d[py::str(k)] = ToPy(v);
      return d;
    }
  }
  return py::none();
}

// --- numpy <-> cv::Mat ---------------------------------------------------------------------------

/// A uint8 numpy image (H×W grey, H×W×3 BGR, H×W×4 BGRA) as a CV_8UC3 BGR copy.
cv::Mat ColourFromArray(const py::array& a, const char* what) {
  if (!py::isinstance<py::array_t<std::uint8_t>>(a) || a.dtype().kind() != 'u' || a.itemsize() != 1)
    throw py::type_error(std::string(what) + ": expected a uint8 image (cv2.imread), got dtype " +
                         std::string(py::str(a.dtype())));
  const int channels = a.ndim() == 2 ? 1 : a.ndim() == 3 ? static_cast<int>(a.shape(2)) : 0;
  if (channels != 1 && channels != 3 && channels != 4)
    throw py::value_error(std::string(what) + ": expected shape (H, W), (H, W, 3) BGR or (H, W, 4) BGRA, got " +
                          std::to_string(a.ndim()) + " dimensions");
  if (a.shape(0) < 1 || a.shape(1) < 1) throw py::value_error(std::string(what) + ": the image is empty");
  const auto c = py::array_t<std::uint8_t, py::array::c_style>::ensure(a);  // a copy only when not C-contiguous
  const cv::Mat view(static_cast<int>(c.shape(0)), static_cast<int>(c.shape(1)), CV_8UC(channels),
                     const_cast<std::uint8_t*>(c.data()));
  cv::Mat bgr;
  if (channels == 1) cv::cvtColor(view, bgr, cv::COLOR_GRAY2BGR);
  else if (channels == 4) cv::cvtColor(view, bgr, cv::COLOR_BGRA2BGR);
  else bgr = view.clone();
  return bgr;
}

/// A depth array (float metres or uint16 millimetres, H×W) as CV_32F metres, NaN = invalid, with
/// the same limits as depth files (ajar::DepthToMetres).
cv::Mat DepthFromArray(const py::array& a) {
  if (a.ndim() != 2) throw py::value_error("depth: expected shape (H, W), got " + std::to_string(a.ndim()) + " dimensions");
  cv::Mat raw;
  const int h = static_cast<int>(a.shape(0)), w = static_cast<int>(a.shape(1));
  if (py::isinstance<py::array_t<std::uint16_t>>(a)) {
    const auto c = py::array_t<std::uint16_t, py::array::c_style>::ensure(a);
    raw = cv::Mat(h, w, CV_16UC1, const_cast<std::uint16_t*>(c.data())).clone();
  } else if (py::isinstance<py::array_t<float>>(a)) {
    const auto c = py::array_t<float, py::array::c_style>::ensure(a);
    raw = cv::Mat(h, w, CV_32FC1, const_cast<float*>(c.data())).clone();
  } else if (py::isinstance<py::array_t<double>>(a)) {
    const auto c = py::array_t<double, py::array::c_style>::ensure(a);
    raw = cv::Mat(h, w, CV_64FC1, const_cast<double*>(c.data())).clone();
  } else {
    throw py::type_error("depth: expected float32/float64 metres or uint16 millimetres, got dtype " +
                         std::string(py::str(a.dtype())));
  }
  try {
    return ajar::DepthToMetres(raw);
  } catch (const std::invalid_argument& e) {
    throw py::value_error(std::string("depth: ") + e.what());
  }
}

/// A CV_8UC3 / CV_8UC1 / CV_32FC1 image as a new numpy array.
py::array ToArray(const cv::Mat& m) {
  if (m.empty()) return py::none();
  const cv::Mat c = m.isContinuous() ? m : m.clone();
  if (c.depth() == CV_8U) {
    std::vector<py::ssize_t> shape = {c.rows, c.cols};
    if (c.channels() > 1) shape.push_back(c.channels());
    py::array_t<std::uint8_t> out(shape);
    std::memcpy(out.mutable_data(), c.data, c.total() * c.elemSize());
    return out;
  }
  if (c.type() == CV_32FC1) {
    py::array_t<float> out({c.rows, c.cols});
    std::memcpy(out.mutable_data(), c.data, c.total() * c.elemSize());
    return out;
  }
  if (c.type() == CV_32SC1) {
    py::array_t<std::int32_t> out({c.rows, c.cols});
    std::memcpy(out.mutable_data(), c.data, c.total() * c.elemSize());
    return out;
  }
  throw std::runtime_error("internal: no numpy conversion for OpenCV type " + std::to_string(c.type()));
}

ajar::Box2d BoxFrom(const std::vector<double>& b, const char* what) {
  if (b.size() != 4) throw py::value_error(std::string(what) + ": expected [x, y, w, h]");
  for (double v : b)
    if (!std::isfinite(v)) throw py::value_error(std::string(what) + ": not finite");
  if (!(b[2] > 0 && b[3] > 0)) throw py::value_error(std::string(what) + ": w and h must be > 0");
  return ajar::Box2d{b[0], b[1], b[2], b[3]};
}

Eigen::Matrix4d ToMatrix(const Eigen::Isometry3d& t) { return t.matrix(); }

Eigen::Isometry3d FromMatrix(const Eigen::Matrix4d& m, const char* what) {
  if (!m.allFinite()) throw py::value_error(std::string(what) + ": not finite");
  if ((m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-9)
    throw py::value_error(std::string(what) + ": the bottom row must be [0, 0, 0, 1]");
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  if ((r.transpose() * r - Eigen::Matrix3d::Identity()).norm() > 1e-6 || r.determinant() < 0)
    throw py::value_error(std::string(what) + ": the top-left 3x3 block must be a rotation");
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.matrix() = m;
  return t;
}

/// An optional rig transform as a Python property: a 4x4 numpy matrix or None, checked on assignment.
void DefTransform(py::class_<ajar::Rig>& c, const char* name, std::optional<Eigen::Isometry3d> ajar::Rig::*member,
                  const char* doc) {
  c.def_property(
      name,
      [member](const ajar::Rig& r) -> std::optional<Eigen::Matrix4d> {
        if (!(r.*member)) return std::nullopt;
        return ToMatrix(*(r.*member));
      },
      [member, name](ajar::Rig& r, const std::optional<Eigen::Matrix4d>& m) {
        r.*member = m ? std::optional(FromMatrix(*m, name)) : std::nullopt;
      },
      doc);
}

py::dict ScanDict(const ajar::LaserScan& s) {
  py::dict d;
  d["angle_min"] = s.angle_min_rad;
  d["angle_increment"] = s.angle_increment_rad;
  d["range_min"] = s.range_min_m;
  d["range_max"] = s.range_max_m;
  d["ranges"] = py::array_t<double>(static_cast<py::ssize_t>(s.ranges_m.size()), s.ranges_m.data());
  return d;
}

void WarnAll(const std::vector<std::string>& warnings) {
  for (const auto& w : warnings)
    if (PyErr_WarnEx(PyExc_UserWarning, w.c_str(), 1) != 0) throw py::error_already_set();
}

// --- Detector ------------------------------------------------------------------------------------

/// The options `ajar detect` resolves: with no model named, the committed handle_detector.onnx and
/// the profile (named, or the default of detector_profiles.json beside it); then the caller's
/// explicit values over the profile's.
ajar::DetectorOptions ResolveDetector(const std::optional<fs::path>& model, const std::string& profile,
                                      const fs::path& model_dir, const py::dict& overrides, std::string* note) {
  ajar::DetectorOptions o;
  if (model) o.model_path = *model;
  if (!profile.empty() || !model) {
    const fs::path dir = ajar::RequireModel("handle_detector.onnx", model_dir).parent_path();
    std::error_code ec;
    if (!profile.empty() || fs::exists(dir / "detector_profiles.json", ec)) {
      o = ajar::ApplyProfile(ajar::LoadDetectorProfiles(dir).Get(profile), o, note);
      if (model) o.model_path = *model;
    } else {
      o.model_path = dir / "handle_detector.onnx";
    }
  }
  for (const auto& [k, v] : overrides) {
    const std::string key = py::str(k);
    if (v.is_none()) continue;
    if (key == "score_threshold") o.score_threshold = v.cast<double>();
    else if (key == "nms_iou") o.nms_iou = v.cast<double>();
    else if (key == "max_detections") o.max_detections = v.cast<int>();
    else if (key == "input_size") o.input_size_px = v.cast<int>();
    else if (key == "threads") o.num_threads = v.cast<int>();
    else if (key == "tiles") o.tiles_per_side = v.cast<int>();
    else if (key == "front_crops") o.front_crops = v.cast<int>();
    else if (key == "classes") o.classes = v.cast<std::vector<std::string>>();
    else if (key == "names") o.names_path = v.cast<fs::path>();
    else if (key == "rescorer") o.rescorer_path = v.cast<fs::path>();
    else if (key == "engine") o.engine = ajar::ParseInferenceEngine(v.cast<std::string>());
    else if (key == "agnostic_nms") o.class_aware_nms = !v.cast<bool>();
    else throw py::type_error("Detector: unknown option '" + key + "'");
  }
  return o;
}

class PyDetector {
 public:
  PyDetector(std::optional<fs::path> model, std::string profile, std::optional<fs::path> model_dir, py::kwargs kw) {
    std::string note;
    const ajar::DetectorOptions o = ResolveDetector(model, profile, model_dir.value_or(fs::path()), kw, &note);
    if (!note.empty()) notes_.push_back(note);
    detector_ = std::make_unique<ajar::Detector>(o);
    for (const auto& n : detector_->load_notes()) notes_.push_back(n);
  }
  /// The `ajar detect` line of one image (width, height, detections) plus a "timing" dict.
  py::dict Detect(const py::array& image, const std::string& name) {
    const cv::Mat bgr = ColourFromArray(image, "image");
    ajar::DetectionResult r;
    {
      py::gil_scoped_release nogil;
      r = detector_->Detect(bgr);
    }
    ajar::FrameResult f;
    f.image = name;
    f.width = bgr.cols;
    f.height = bgr.rows;
    f.detections = r.detections;
    py::dict d = ToPy(ajar::ToJson(f));
    py::dict t;
    t["preprocess_ms"] = r.preprocess_ms;
    t["inference_ms"] = r.inference_ms;
    t["postprocess_ms"] = r.postprocess_ms;
    t["rescore_ms"] = r.rescore_ms;
    t["passes"] = r.passes;
    d["timing"] = t;
    return d;
  }
  const ajar::Detector& get() const { return *detector_; }
  const std::vector<std::string>& notes() const { return notes_; }

 private:
  std::unique_ptr<ajar::Detector> detector_;
  std::vector<std::string> notes_;
};

// --- DoorPerception ------------------------------------------------------------------------------

std::vector<ajar::features::HandleInput> HandlesFrom(const py::list& boxes) {
  std::vector<ajar::features::HandleInput> out;
  for (const auto& item : boxes) {
    ajar::features::HandleInput h;
    h.detection.class_name = "handle";
    h.detection.score = 1.0;
    if (py::isinstance<py::dict>(item)) {
      const auto d = item.cast<py::dict>();
      h.detection.box = BoxFrom(d["box"].cast<std::vector<double>>(), "handles[].box");
      if (d.contains("score")) h.detection.score = d["score"].cast<double>();
      if (d.contains("type") && !d["type"].is_none()) h.kind = ajar::features::ParseHandleKind(d["type"].cast<std::string>());
      if (d.contains("hinge_side") && !d["hinge_side"].is_none()) h.hinge_side = d["hinge_side"].cast<std::string>();
    } else {
      h.detection.box = BoxFrom(item.cast<std::vector<double>>(), "handles[]");
    }
    out.push_back(std::move(h));
  }
  return out;
}

class PyPerception {
 public:
  PyPerception(ajar::Rig rig, ajar::DoorPerceptionOptions o) : perception_(std::move(rig), std::move(o)) {}

  py::dict Process(const py::array& left, const std::optional<py::array>& right, const std::optional<py::array>& depth,
                   const std::optional<py::dict>& scan, const std::optional<Eigen::Vector3d>& gravity,
                   const std::optional<double>& t_s, const std::string& image, const std::optional<py::list>& handles,
                   const std::optional<py::list>& fronts) {
    ajar::PerceptionFrame f;
    f.image = image;
    f.left_bgr = ColourFromArray(left, "left");
    if (right) f.right_bgr = ColourFromArray(*right, "right");
    if (depth) f.depth_m = DepthFromArray(*depth);
    if (scan) f.scan = ScanFrom(*scan);
    f.gravity_in_camera = gravity;
    f.t_s = t_s;
    if (handles) f.handles = HandlesFrom(*handles);
    if (fronts)
      for (const auto& item : *fronts) {
        const auto d = item.cast<py::dict>();
        ajar::Detection det;
        det.class_name = d["class"].cast<std::string>();
        det.score = d.contains("score") ? d["score"].cast<double>() : 1.0;
        det.box = BoxFrom(d["box"].cast<std::vector<double>>(), "fronts[].box");
        f.fronts.push_back(det);
      }
    return Run(f);
  }

  /// One input as the tool reads it: the image and its siblings (_right, _depth, _scan).
  py::dict ProcessFile(const fs::path& path, bool right, bool depth, bool scan) {
    const std::vector<ajar::InputItem> items = ajar::CollectInputs({path});
    if (items.size() != 1) throw py::value_error(path.string() + ": expected one image file, found " + std::to_string(items.size()) + " inputs");
    ajar::PerceptionFrameLoad load;
    load.right = right;
    load.depth = depth;
    load.scan = scan;
    ajar::PerceptionFrame f;
    {
      py::gil_scoped_release nogil;
      f = ajar::LoadPerceptionFrame(items.front(), load);
    }
    return Run(f);
  }

  py::object picture() const { return last_picture_.empty() ? py::object(py::none()) : py::object(ToArray(last_picture_)); }
  const ajar::DoorPerception& get() const { return perception_; }

 private:
  static ajar::LaserScan ScanFrom(const py::dict& d) {
    ajar::LaserScan s;
    s.angle_min_rad = d["angle_min"].cast<double>();
    s.angle_increment_rad = d["angle_increment"].cast<double>();
    if (d.contains("range_min")) s.range_min_m = d["range_min"].cast<double>();
    if (d.contains("range_max")) s.range_max_m = d["range_max"].cast<double>();
    s.ranges_m = d["ranges"].cast<std::vector<double>>();
    if (s.ranges_m.empty()) throw py::value_error("scan: 'ranges' is empty");
    if (!std::isfinite(s.angle_min_rad) || !std::isfinite(s.angle_increment_rad) || s.angle_increment_rad == 0)
      throw py::value_error("scan: angle_min and a non-zero angle_increment must be finite");
    return s;
  }
  py::dict Run(const ajar::PerceptionFrame& f) {
    ajar::PerceptionResult r;
    {
      py::gil_scoped_release nogil;
      r = perception_.Process(f);
    }
    last_picture_ = r.picture;
    last_notes_ = r.notes;
    return ToPy(ajar::ToJson(r.frame));
  }
  ajar::DoorPerception perception_;
  cv::Mat last_picture_;
  std::vector<std::string> last_notes_;

 public:
  const std::vector<std::string>& last_notes() const { return last_notes_; }
};

ajar::DoorPerceptionOptions PerceptionOptions(const ajar::Rig& rig, const std::string& mode, const fs::path& model_dir, const std::string& profile,
                                             bool load_detector, const std::string& tracker_start,
                                             const std::optional<std::vector<double>>& tracker_box, double frame_rate_hz,
                                             double time_offset_s, bool draw, const std::optional<double>& score_threshold,
                                             const std::optional<fs::path>& hand_trajectory, const std::string& frame_id) {
  ajar::DoorPerceptionOptions o;
  o.mode = ajar::ParsePerceptionMode(mode);
  o.model_dir = model_dir;
  o.detector_profile = profile;
  o.load_detector = load_detector;
  if (tracker_box) {
    o.tracker_start = ajar::TrackerStart::kBox;
    o.tracker_box = BoxFrom(*tracker_box, "tracker_box");
  } else {
    o.tracker_start = ajar::ParseTrackerStart(tracker_start);
  }
  o.frame_rate_hz = frame_rate_hz;
  o.time_offset_s = time_offset_s;
  o.draw = draw;
  o.frame_id = frame_id;
  if (score_threshold) o.detector.score_threshold = *score_threshold;
  if (hand_trajectory) {
    ajar::HandFusionSetup h;
    h.trajectory = ajar::fusion::LoadTrajectoryCsv(*hand_trajectory);
    h.options.hand.down = rig.gravity_in_camera;  // as `ajar track --hand`
    o.hand = std::move(h);
  }
  return o;
}

// --- Stereo tracker ------------------------------------------------------------------------------

class PyStereoPipeline {
 public:
  explicit PyStereoPipeline(ajar::Rig rig) : pipeline_(std::move(rig)) {}
  void InitBox(const std::vector<double>& box) { pipeline_.InitBox(BoxFrom(box, "box")); }
  /// {"object": the handle's ajar/1 object, "door": the door block or None, "hinge_side": str or None}.
  py::dict Update(const py::array& left, const py::array& right) {
    const cv::Mat l = ColourFromArray(left, "left"), r = ColourFromArray(right, "right");
    ajar::stereo::StereoFrame f;
    {
      py::gil_scoped_release nogil;
      f = pipeline_.Update(l, r);
    }
    py::dict d;
    d["object"] = ToPy(ajar::ToJson(ajar::stereo::ToObjectResult(f)));
    const auto door = ajar::stereo::ToDoorResult(f);
    d["door"] = door ? ToPy(ajar::ToJson(*door)) : py::object(py::none());
    d["hinge_side"] = f.hinge_side.empty() ? py::object(py::none()) : py::object(py::str(f.hinge_side));
    return d;
  }

 private:
  ajar::stereo::StereoPipeline pipeline_;
};

// --- Synthetic scenes ----------------------------------------------------------------------------

ajar::synth::SynthOptions SynthOptionsFrom(const py::kwargs& kw) {
  ajar::synth::SynthOptions o;
  for (const auto& [k, v] : kw) {
    const std::string key = py::str(k);
    if (v.is_none()) continue;
    if (key == "frames") o.frames = v.cast<int>();
    else if (key == "seed") o.seed = v.cast<std::uint64_t>();
    else if (key == "sensors") o.sensors = ajar::synth::ParseSensors(v.cast<std::string>());
    else if (key == "sequence") o.sequence.enabled = v.cast<bool>();
    else if (key == "kind") o.scene.kind = ajar::synth::ParseSceneKind(v.cast<std::string>());
    else if (key == "width") o.rig.width_px = v.cast<int>();
    else if (key == "height") o.rig.height_px = v.cast<int>();
    else if (key == "focal_px") o.rig.focal_px = v.cast<double>();
    else if (key == "baseline_m") o.rig.baseline_m = v.cast<double>();
    else if (key == "camera_height_m") o.rig.camera_height_m = v.cast<double>();
    else if (key == "pitch_deg") o.rig.pitch_down_rad = v.cast<double>() * M_PI / 180.0;
    else if (key == "min_distance_m") o.scene.min_distance_m = v.cast<double>();
    else if (key == "max_distance_m") o.scene.max_distance_m = v.cast<double>();
    else if (key == "glass") o.scene.glass_probability = v.cast<double>();
    else if (key == "hand") o.scene.hand_probability = v.cast<double>();
    else if (key == "events") o.sequence.events = v.cast<bool>();
    else if (key == "frame_rate") o.sequence.frame_rate_hz = v.cast<double>();
    else if (key == "noise") o.render.image_noise_sigma = v.cast<double>();
    else if (key == "depth_noise") o.render.depth_noise_per_m = v.cast<double>();
    else throw py::type_error("synth: unknown option '" + key + "'");
  }
  o.Validate();
  return o;
}

py::dict RenderFrame(int index, const py::kwargs& kw) {
  const ajar::synth::SynthOptions o = SynthOptionsFrom(kw);
  if (index < 0 || index >= o.frames)
    throw py::value_error("index " + std::to_string(index) + " is outside 0.." + std::to_string(o.frames - 1));
  ajar::synth::SynthRig rig;
  ajar::synth::SynthFrame f;
  {
    py::gil_scoped_release nogil;
    rig = ajar::synth::MakeSynthRig(o);
    f = ajar::synth::RenderSynthFrame(o, rig, index);
  }
  py::dict d;
  d["rig"] = rig.rig;
  d["left"] = ToArray(f.left.bgr);
  d["right"] = f.right ? ToArray(f.right->bgr) : py::object(py::none());
  d["depth_m"] = o.sensors.depth ? py::object(ToArray(f.left.depth_m)) : py::object(py::none());
  d["scan"] = f.scan ? py::object(ScanDict(*f.scan)) : py::object(py::none());
  d["truth"] = ToPy(ajar::ToJson(f.truth));
  d["camera_from_world"] = ToMatrix(f.camera_from_world);
  return d;
}

}  // namespace

PYBIND11_MODULE(_ajar, m) {
  m.doc() = "ajar: perception for robot door opening (C++ library bindings; results as ajar/1 dicts)";
  m.attr("__version__") = ajar::Version();

  // Calibration.
  py::class_<ajar::PinholeCamera>(m, "Camera", "A calibrated pinhole camera (ROS camera_info / OpenCV model)")
      .def(py::init<>())
      .def_readwrite("width", &ajar::PinholeCamera::width, "image width, px")
      .def_readwrite("height", &ajar::PinholeCamera::height, "image height, px")
      .def_readwrite("fx", &ajar::PinholeCamera::fx, "focal length x, px")
      .def_readwrite("fy", &ajar::PinholeCamera::fy, "focal length y, px")
      .def_readwrite("cx", &ajar::PinholeCamera::cx, "principal point x, px")
      .def_readwrite("cy", &ajar::PinholeCamera::cy, "principal point y, px")
      .def_readwrite("distortion", &ajar::PinholeCamera::distortion, "k1 k2 p1 p2 k3 [k4 k5 k6]")
      .def_property(
          "distortion_model", [](const ajar::PinholeCamera& c) { return ajar::DistortionModelName(c.model); },
          [](ajar::PinholeCamera& c, const std::string& s) { c.model = ajar::ParseDistortionModel(s); })
      .def_readwrite("name", &ajar::PinholeCamera::name, "camera_name (the frame id of the outputs)")
      .def_property_readonly("K", &ajar::PinholeCamera::K, "3x3 intrinsic matrix")
      .def("project", &ajar::PinholeCamera::Project, py::arg("p_in_camera"),
           "pixel of a 3D point in the camera frame (metres), None behind the camera")
      .def("unproject", &ajar::PinholeCamera::UnprojectToRay, py::arg("pixel"), "unit ray through a pixel")
      .def("validate", &ajar::PinholeCamera::Validate, "raises ValueError naming a bad field")
      .def("__repr__", [](const ajar::PinholeCamera& c) {
        return "<ajar.Camera " + c.name + " " + std::to_string(c.width) + "x" + std::to_string(c.height) +
               " fx=" + std::to_string(c.fx) + ">";
      });

  py::class_<ajar::Rig> rig_class(m, "Rig", "The sensors of one head, relative to the left camera (rig.yaml)");
  rig_class
      .def(py::init<>())
      .def_readwrite("left", &ajar::Rig::left)
      .def_readwrite("right", &ajar::Rig::right, "right camera of a stereo pair, or None")
      .def_readwrite("camera_height_m", &ajar::Rig::camera_height_m)
      .def_readwrite("gravity_in_camera", &ajar::Rig::gravity_in_camera, "unit gravity direction, left camera frame")
      .def_property_readonly("baseline_m", &ajar::Rig::BaselineM)
      .def("validate", &ajar::Rig::Validate, "raises ValueError naming a bad field")
      .def("save", [](const ajar::Rig& r, const fs::path& p) { ajar::SaveRig(r, p); }, py::arg("path"),
           "writes a rig.yaml (atomically)")
      .def("__repr__", [](const ajar::Rig& r) {
        return std::string("<ajar.Rig ") + (r.right ? "stereo" : "mono") + " " + r.left.name + ">";
      });
  DefTransform(rig_class, "right_from_left", &ajar::Rig::right_from_left, "4x4 p_in_right = T p_in_left (metres), or None");
  DefTransform(rig_class, "laser_from_camera", &ajar::Rig::laser_from_camera,
               "4x4 laser-from-left-camera transform (metres), or None");

  m.def("load_rig", [](const fs::path& p) {
          std::vector<std::string> warnings;
          ajar::Rig rig = ajar::LoadRig(p, &warnings);
          WarnAll(warnings);
          return rig;
        }, py::arg("path"),
        "Reads a rig.yaml, an OpenCV stereo file or a camera_info file (RuntimeError names the file and field; an "
        "implausible baseline is a UserWarning)");
  m.def("load_camera_info", &ajar::LoadCameraInfo, py::arg("path"), "Reads a ROS camera_info YAML file");
  m.def("load_opencv_stereo", [](const fs::path& p, const std::optional<std::pair<int, int>>& image_size,
                                 const std::optional<fs::path>& extrinsics) {
          ajar::OpenCvStereoOptions o;
          o.image_size = image_size;
          if (extrinsics) o.extrinsics = *extrinsics;
          std::vector<std::string> warnings;
          ajar::Rig rig = ajar::LoadOpenCvStereo(p, o, &warnings);
          WarnAll(warnings);
          return rig;
        }, py::arg("path"), py::arg("image_size") = py::none(), py::arg("extrinsics") = py::none(),
        "Reads an OpenCV stereo calibration: M1 D1 M2 D2 R T in one file, or stereo_calib's intrinsics.yml "
        "(+ extrinsics.yml beside it, or `extrinsics`); image_size=(w, h) when the files hold none");
  m.def("load_scan", [](const fs::path& p) { return ScanDict(ajar::LoadLaserScan(p)); }, py::arg("path"),
        "Reads a laser scan (.csv or .json) as {angle_min, angle_increment, range_min, range_max, ranges}");
  m.def("read_jsonl", [](const fs::path& p) {
          std::vector<std::string> errors;
          const auto frames = ajar::ReadJsonl(p, &errors);
          py::list out;
          for (const auto& f : frames) out.append(ToPy(ajar::ToJson(f)));
          return py::make_tuple(out, errors);
        }, py::arg("path"),
        "Reads an ajar/1 or truth JSON Lines file: (lines as dicts, per-line errors naming the file)");
  m.def("model_search_path", [](const std::optional<fs::path>& d) { return ajar::ModelSearchPath(d.value_or(fs::path())); }, py::arg("model_dir") = py::none(),
        "Folders searched for models: model_dir, $AJAR_MODEL_DIR, the installed models, the source tree's");

  py::class_<PyDetector>(m, "Detector", R"(The handle / door detector (ONNX; ONNX Runtime or OpenCV dnn).

Detector()                         # the committed model and its default profile, as `ajar detect`
Detector(profile="accurate")       # fast | default | accurate (models/detector_profiles.json)
Detector(model="my.onnx", score_threshold=0.3, tiles=2, engine="opencv")
Options (None = the profile's / the library's default): score_threshold, nms_iou, max_detections,
input_size, threads, tiles, front_crops, classes, names, rescorer, engine ("auto" | "ort" | "opencv"), agnostic_nms.)")
      .def(py::init<std::optional<fs::path>, std::string, std::optional<fs::path>, py::kwargs>(), py::arg("model") = py::none(),
           py::arg("profile") = "", py::arg("model_dir") = py::none())
      .def("detect", &PyDetector::Detect, py::arg("image"), py::arg("name") = "",
           "The `ajar detect` line of one BGR uint8 image: {image, width, height, error, detections: "
           "[{class, score, box}]} plus 'timing' (ms)")
      .def_property_readonly("class_names", [](const PyDetector& d) { return d.get().class_names(); })
      .def_property_readonly("engine", [](const PyDetector& d) { return d.get().engine_description(); })
      .def_property_readonly("input_size", [](const PyDetector& d) { return py::make_tuple(d.get().input_width(), d.get().input_height()); })
      .def_property_readonly("model", [](const PyDetector& d) { return d.get().options().model_path; })
      .def_property_readonly("notes", &PyDetector::notes, "where the model, names, profile came from");

  py::class_<PyPerception>(m, "DoorPerception", R"(The whole chain, one call per frame (as `ajar features` / `ajar track`).

DoorPerception(rig, mode="auto"|"features"|"stereo", model_dir=None, detector_profile="",
               load_detector=True, tracker_start="auto"|"detect"|"blob", tracker_box=None,
               frame_rate_hz=15.0, time_offset_s=0.0, draw=False, score_threshold=None,
               hand_trajectory=None, frame_id="")
State lasts between frames (tracker, door axis): one object per sequence.)")
      .def(py::init([](const ajar::Rig& rig, const std::string& mode, const std::optional<fs::path>& model_dir, const std::string& profile,
                       bool load_detector, const std::string& tracker_start, const std::optional<std::vector<double>>& box,
                       double rate, double offset, bool draw, const std::optional<double>& thr,
                       const std::optional<fs::path>& hand, const std::string& frame_id) {
             return std::make_unique<PyPerception>(rig, PerceptionOptions(rig, mode, model_dir.value_or(fs::path()), profile, load_detector, tracker_start,
                                                                          box, rate, offset, draw, thr, hand, frame_id));
           }),
           py::arg("rig"), py::arg("mode") = "auto", py::arg("model_dir") = py::none(), py::arg("detector_profile") = "",
           py::arg("load_detector") = true, py::arg("tracker_start") = "auto", py::arg("tracker_box") = py::none(),
           py::arg("frame_rate_hz") = 15.0, py::arg("time_offset_s") = 0.0, py::arg("draw") = false,
           py::arg("score_threshold") = py::none(), py::arg("hand_trajectory") = py::none(), py::arg("frame_id") = "")
      .def("process", &PyPerception::Process, py::arg("left"), py::arg("right") = py::none(), py::arg("depth") = py::none(),
           py::arg("scan") = py::none(), py::arg("gravity") = py::none(), py::arg("t_s") = py::none(),
           py::arg("image") = "", py::arg("handles") = py::none(), py::arg("fronts") = py::none(),
           "One frame -> its ajar/1 line as a dict. left/right: BGR uint8; depth: float metres or uint16 mm "
           "registered to left; scan: {angle_min, angle_increment, ranges[, range_min, range_max]}; gravity: unit "
           "vector in the camera frame; handles: boxes [x, y, w, h] (or dicts with box, type, hinge_side) instead "
           "of detecting; fronts: [{class, box}] door boxes given with handles")
      .def("process_file", &PyPerception::ProcessFile, py::arg("path"), py::arg("right") = true, py::arg("depth") = true,
           py::arg("scan") = true, "One image file and its <stem>_right / _depth / _scan siblings, as the ajar tool reads them")
      .def_property_readonly("picture", &PyPerception::picture, "the last frame's picture (draw=True), BGR uint8, or None")
      .def_property_readonly("notes", [](const PyPerception& p) { return p.get().notes(); }, "what was loaded from where")
      .def_property_readonly("frame_notes", &PyPerception::last_notes, "events of the last frame (tracker started, ...)")
      .def_property_readonly("rig", [](const PyPerception& p) { return p.get().rig(); })
      .def("stereo_summary", [](const PyPerception& p) {
        const ajar::StereoSummary s = p.get().stereo_summary();
        py::dict d;
        d["frames"] = s.frames, d["measured"] = s.measured, d["predicted"] = s.predicted, d["lost"] = s.lost;
        d["longest_unmeasured_run"] = s.longest_unmeasured_run, d["fused"] = s.fused;
        return d;
      });

  py::class_<PyStereoPipeline>(m, "StereoPipeline", "The power-image handle tracker and door axis on stereo pairs (ARMAR-III)")
      .def(py::init<ajar::Rig>(), py::arg("rig"))
      .def("init_box", &PyStereoPipeline::InitBox, py::arg("box"), "start the tracker from a left-image box [x, y, w, h]")
      .def("update", &PyStereoPipeline::Update, py::arg("left"), py::arg("right"),
           "one stereo pair -> {object, door, hinge_side} (ajar/1 dicts)");

  py::class_<ajar::VideoReader>(m, "VideoReader", R"(Frames of a video file or a camera, in order (OpenCV videoio).

for frame in ajar.VideoReader("door.mp4"):      # or VideoReader(0) for /dev/video0
    line = perception.process(frame["bgr"], t_s=frame["t_s"], image="door.mp4"))")
      .def(py::init<const fs::path&>(), py::arg("path"))
      .def(py::init<int>(), py::arg("camera_index"))
      .def("__iter__", [](ajar::VideoReader& v) -> ajar::VideoReader& { return v; })
      .def("__next__", [](ajar::VideoReader& v) {
        std::optional<ajar::VideoFrame> f;
        {
          py::gil_scoped_release nogil;
          f = v.Next();
        }
        if (!f) throw py::stop_iteration();
        py::dict d;
        d["bgr"] = ToArray(f->bgr);
        d["index"] = f->index;
        d["t_s"] = f->t_s;
        return d;
      }, "{bgr, index, t_s}: the next frame (StopIteration at the end)")
      .def_property_readonly("fps", &ajar::VideoReader::fps)
      .def_property_readonly("frame_count", &ajar::VideoReader::frame_count, "-1 when unknown")
      .def_property_readonly("name", &ajar::VideoReader::name);

  py::module_ synth = m.def_submodule("synth", "The synthetic scene renderer (as `ajar synth`)");
  synth.def("render", &RenderFrame, py::arg("index") = 0,
            "Renders frame `index` in memory -> {rig, left, right, depth_m, scan, truth, camera_from_world}. "
            "Options as `ajar synth`: frames, seed, sensors ('mono,stereo,depth,laser'), sequence, kind, width, "
            "height, focal_px, baseline_m, camera_height_m, pitch_deg, min_distance_m, max_distance_m, glass, "
            "hand, events, frame_rate, noise, depth_noise");
  synth.def("write_dataset", [](const fs::path& out, const py::kwargs& kw) {
              const auto o = SynthOptionsFrom(kw);
              py::gil_scoped_release nogil;
              ajar::synth::WriteSynthDataset(o, out);
            },
            py::arg("out"), "Writes a dataset folder exactly as `ajar synth --out OUT` with the same options");
}
