#include "ajar/core/rig.hpp"
#include "../common/format.hpp"
#include "ajar/core/atomic_file.hpp"
#include "ajar/core/json_file.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <opencv2/core.hpp>
#include <sstream>
#include <stdexcept>

namespace ajar {

namespace {

[[noreturn]] void Fail(const std::filesystem::path& file, const std::string& field, const std::string& why) {
  throw std::runtime_error(file.string() + ": field '" + field + "': " + why);
}

// A key given twice in a map: yaml-cpp keeps both and operator[] silently takes the first. Checked on
// the maps ajar reads (not the whole tree: an aliased tree can be exponentially larger than its text).
void RequireUniqueKeys(const YAML::Node& node, const std::filesystem::path& file, const std::string& where) {
  if (!node.IsMap()) return;
  std::vector<std::string> seen;
  for (const auto& kv : node) {
    const std::string key = kv.first.IsScalar() ? kv.first.Scalar() : std::string("<non-scalar key>");
    if (std::find(seen.begin(), seen.end(), key) != seen.end())
      Fail(file, where.empty() ? key : where + "." + key,
           "given twice (line " + std::to_string(kv.first.Mark().line + 1) + ")");
    seen.push_back(key);
  }
}

// Reads a {rows, cols, data} matrix block and checks its size against the expectation
// (0 = any). Non-numeric entries are reported with their index.
std::vector<double> ReadMatrix(const YAML::Node& node, const std::filesystem::path& file, const std::string& field,
                               int want_rows, int want_cols, int* rows_out = nullptr, int* cols_out = nullptr) {
  if (!node) Fail(file, field, "missing");
  if (!node.IsMap()) Fail(file, field, "expected a map with rows, cols, data");
  RequireUniqueKeys(node, file, field);
  int rows = 0, cols = 0;
  try {
    if (!node["rows"]) Fail(file, field + ".rows", "missing");
    if (!node["cols"]) Fail(file, field + ".cols", "missing");
    rows = node["rows"].as<int>();
    cols = node["cols"].as<int>();
  } catch (const YAML::Exception&) {
    Fail(file, field, "rows/cols must be integers");
  }
  // Calibration matrices are at most 4x4 (a transform) or 1x14 (distortion): refuse absurd sizes
  // before rows * cols (a 65536 x 65536 header overflowed int).
  if (rows < 1 || cols < 1 || rows > 16 || cols > 16)
    Fail(file, field, "declares a " + std::to_string(rows) + "x" + std::to_string(cols) + " matrix (1..16 rows and cols expected)");
  if ((want_rows > 0 && rows != want_rows) || (want_cols > 0 && cols != want_cols))
    Fail(file, field,
         "wrong matrix size " + std::to_string(rows) + "x" + std::to_string(cols) + ", expected " +
             (want_rows > 0 ? std::to_string(want_rows) : std::string("N")) + "x" +
             (want_cols > 0 ? std::to_string(want_cols) : std::string("N")));
  const YAML::Node data = node["data"];
  if (!data) Fail(file, field + ".data", "missing");
  if (!data.IsSequence()) Fail(file, field + ".data", "expected a list of numbers");
  if (static_cast<int>(data.size()) != rows * cols)
    Fail(file, field + ".data",
         "has " + std::to_string(data.size()) + " values, rows*cols = " + std::to_string(rows * cols));
  std::vector<double> v;
  v.reserve(data.size());
  for (std::size_t i = 0; i < data.size(); ++i) {
    try {
      v.push_back(data[i].as<double>());
    } catch (const YAML::Exception&) {
      Fail(file, field + ".data[" + std::to_string(i) + "]", "not a number: '" + data[i].Scalar() + "'");
    }
    if (!std::isfinite(v.back())) Fail(file, field + ".data[" + std::to_string(i) + "]", "not finite");
  }
  if (rows_out) *rows_out = rows;
  if (cols_out) *cols_out = cols;
  return v;
}

template <typename T>
T ReadScalar(const YAML::Node& node, const std::filesystem::path& file, const std::string& field) {
  if (!node) Fail(file, field, "missing");
  try {
    return node.as<T>();
  } catch (const YAML::Exception&) {
    Fail(file, field, "not a valid value: '" + (node.IsScalar() ? node.Scalar() : std::string("<not a scalar>")) + "'");
  }
}

Eigen::Isometry3d ReadTransform(const YAML::Node& node, const std::filesystem::path& file, const std::string& field) {
  const std::vector<double> m = ReadMatrix(node, file, field, 4, 4);
  Eigen::Matrix4d T;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) T(r, c) = m[4 * r + c];
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-4 || R.determinant() < 0)
    Fail(file, field, "top-left 3x3 block is not a rotation");
  if (T.row(3).transpose() != Eigen::Vector4d(0, 0, 0, 1)) Fail(file, field, "last row must be 0 0 0 1");
  Eigen::Isometry3d iso = Eigen::Isometry3d::Identity();
  // Re-orthonormalise: files often hold rotations rounded to a few digits.
  iso.linear() = Eigen::Quaterniond(R).normalized().toRotationMatrix();
  iso.translation() = T.topRightCorner<3, 1>();
  return iso;
}

PinholeCamera ReadCameraBlock(const YAML::Node& node, const std::filesystem::path& file, const std::string& prefix) {
  if (!node || !node.IsMap()) Fail(file, prefix.empty() ? "camera" : prefix, "missing or not a map");
  const std::string p = prefix.empty() ? "" : prefix + ".";
  RequireUniqueKeys(node, file, prefix);
  PinholeCamera cam;
  cam.width = ReadScalar<int>(node["image_width"], file, p + "image_width");
  cam.height = ReadScalar<int>(node["image_height"], file, p + "image_height");
  if (node["camera_name"]) cam.name = ReadScalar<std::string>(node["camera_name"], file, p + "camera_name");
  else if (!prefix.empty()) cam.name = prefix;
  const std::vector<double> k = ReadMatrix(node["camera_matrix"], file, p + "camera_matrix", 3, 3);
  cam.fx = k[0];
  cam.cx = k[2];
  cam.fy = k[4];
  cam.cy = k[5];
  if (k[1] != 0.0) Fail(file, p + "camera_matrix", "skew (entry 0,1) must be 0");
  if (k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0)
    Fail(file, p + "camera_matrix", "not a camera matrix [fx 0 cx; 0 fy cy; 0 0 1] (entry 1,0 must be 0, the bottom row 0 0 1)");
  const std::string model = node["distortion_model"]
                                ? ReadScalar<std::string>(node["distortion_model"], file, p + "distortion_model")
                                : std::string("plumb_bob");
  try {
    cam.model = ParseDistortionModel(model);
  } catch (const std::invalid_argument& e) {
    Fail(file, p + "distortion_model", e.what());
  }
  if (node["distortion_coefficients"]) {
    int rows = 0, cols = 0;
    cam.distortion = ReadMatrix(node["distortion_coefficients"], file, p + "distortion_coefficients", 0, 0, &rows, &cols);
    if (rows != 1 && cols != 1) Fail(file, p + "distortion_coefficients", "must be a 1xN or Nx1 vector");
  } else if (cam.model != DistortionModel::kNone) {
    Fail(file, p + "distortion_coefficients", "missing (required by distortion_model " + model + ")");
  }
  if (node["rectification_matrix"]) ReadMatrix(node["rectification_matrix"], file, p + "rectification_matrix", 3, 3);
  if (node["projection_matrix"]) ReadMatrix(node["projection_matrix"], file, p + "projection_matrix", 3, 4);
  try {
    cam.Validate();
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(file.string() + ": " + (prefix.empty() ? "" : prefix + " ") + e.what());
  }
  return cam;
}

/// A legal but implausible stereo baseline: a warning (a T in chessboard squares or millimetres).
void WarnImplausibleBaseline(const Rig& rig, const std::filesystem::path& path, const OpenCvStereoOptions& o,
                             std::vector<std::string>* warnings) {
  if (!warnings || !rig.right_from_left) return;
  const double b = rig.BaselineM();
  if (b < o.min_plausible_baseline_m || b > o.max_plausible_baseline_m)
    warnings->push_back(path.string() + ": the stereo baseline " + detail::Num(b) + " m is outside the plausible " +
                        detail::Num(o.min_plausible_baseline_m) + ".." + detail::Num(o.max_plausible_baseline_m) +
                        " m (a translation in chessboard squares or millimetres? ajar expects metres)");
}

YAML::Node LoadYamlFile(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw std::runtime_error(path.string() + ": file not found");
  if (std::filesystem::file_size(path, ec) == 0) throw std::runtime_error(path.string() + ": file is empty");
  try {
    YAML::Node root = YAML::LoadFile(path.string());
    if (!root || root.IsNull()) throw std::runtime_error(path.string() + ": file is empty");
    if (!root.IsMap()) throw std::runtime_error(path.string() + ": expected a YAML map at the top level");
    RequireUniqueKeys(root, path, "");
    return root;
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(path.string() + ": not valid YAML: " + e.what());
  }
}

bool LooksLikeOpenCvStorage(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::string first;
  std::getline(in, first);
  return first.rfind("%YAML", 0) == 0 || path.extension() == ".xml";
}

}  // namespace

double Rig::BaselineM() const { return right_from_left ? right_from_left->translation().norm() : 0.0; }

void Rig::Validate() const {
  left.Validate();
  if (right) right->Validate();
  if (right.has_value() != right_from_left.has_value())
    throw std::invalid_argument("rig: 'right' and 'right_from_left' must be given together");
  if (right_from_left && right_from_left->translation().norm() < kMinBaselineM)
    throw std::invalid_argument("rig field 'right_from_left': stereo baseline is 0");
  if (right_from_left && !(right_from_left->translation().norm() <= kMaxBaselineM))
    throw std::invalid_argument("rig field 'right_from_left': stereo baseline " +
                                detail::Num(right_from_left->translation().norm()) +
                                " m is above 10 m (a unit mistake? the translation is in metres)");
  if (laser_from_camera && !(laser_from_camera->translation().norm() <= kMaxSensorOffsetM))
    throw std::invalid_argument("rig field 'laser_from_camera': the laser is " +
                                detail::Num(laser_from_camera->translation().norm()) +
                                " m from the camera (above 100 m; the translation is in metres)");
  if (camera_height_m && !(std::isfinite(*camera_height_m) && *camera_height_m > 0 && *camera_height_m <= kMaxCameraHeightM))
    throw std::invalid_argument("rig field 'camera_height_m': must be in (0, 100] m");
  if (!gravity_in_camera.allFinite() || std::abs(gravity_in_camera.norm() - 1.0) > 1e-3)
    throw std::invalid_argument("rig field 'gravity_in_camera': must be a unit vector");
}

PinholeCamera LoadCameraInfo(const std::filesystem::path& path) {
  return ReadCameraBlock(LoadYamlFile(path), path, "");
}

Eigen::Vector3d LoadGravityJson(const std::filesystem::path& path) {
  const nlohmann::json j = ReadJsonFile(path);
  auto bad = [&](const std::string& why) { throw std::runtime_error(path.string() + ": " + why); };
  if (!j.is_object()) bad("expected an object {\"gravity_in_camera\": [x, y, z]}");
  for (const auto& [k, v] : j.items())
    if (k != "gravity_in_camera" && k != "t_s" && k != "source") bad("unknown key '" + k + "' (expected gravity_in_camera)");
  if (!j.contains("gravity_in_camera")) bad("no gravity_in_camera: [x, y, z] (the direction gravity pulls, camera optical frame)");
  const nlohmann::json& g = j["gravity_in_camera"];
  if (!g.is_array() || g.size() != 3) bad("gravity_in_camera must be an array of 3 numbers");
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) {
    if (!g[i].is_number() || !std::isfinite(g[i].get<double>())) bad("gravity_in_camera[" + std::to_string(i) + "] is not a finite number");
    v[i] = g[i].get<double>();
  }
  if (!(v.norm() > 1e-6)) bad("gravity_in_camera is (nearly) zero: no direction");
  return v.normalized();
}

Rig LoadRig(const std::filesystem::path& path, std::vector<std::string>* warnings) {
  if (LooksLikeOpenCvStorage(path)) return LoadOpenCvStereo(path, {}, warnings);
  const YAML::Node root = LoadYamlFile(path);
  Rig rig;
  if (root["left"]) rig.left = ReadCameraBlock(root["left"], path, "left");
  else if (root["camera"]) rig.left = ReadCameraBlock(root["camera"], path, "camera");
  else if (root["camera_matrix"]) rig.left = ReadCameraBlock(root, path, "");  // a bare camera_info file
  else Fail(path, "left", "missing (a rig needs a 'left' or 'camera' block, or camera_info keys)");
  if (root["right"]) {
    rig.right = ReadCameraBlock(root["right"], path, "right");
    if (!root["right_from_left"]) Fail(path, "right_from_left", "missing (required with 'right')");
  }
  if (root["right_from_left"]) {
    if (!rig.right) Fail(path, "right", "missing (required with 'right_from_left')");
    rig.right_from_left = ReadTransform(root["right_from_left"], path, "right_from_left");
  }
  if (root["laser_from_camera"]) rig.laser_from_camera = ReadTransform(root["laser_from_camera"], path, "laser_from_camera");
  if (root["camera_height_m"]) rig.camera_height_m = ReadScalar<double>(root["camera_height_m"], path, "camera_height_m");
  if (root["gravity_in_camera"]) {
    const YAML::Node g = root["gravity_in_camera"];
    if (!g.IsSequence() || g.size() != 3) Fail(path, "gravity_in_camera", "expected [x, y, z]");
    for (int i = 0; i < 3; ++i)
      rig.gravity_in_camera[i] = ReadScalar<double>(g[i], path, "gravity_in_camera[" + std::to_string(i) + "]");
    if (rig.gravity_in_camera.norm() < 1e-9) Fail(path, "gravity_in_camera", "must not be zero");
    rig.gravity_in_camera.normalize();
  }
  try {
    rig.Validate();
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(path.string() + ": " + e.what());
  }
  WarnImplausibleBaseline(rig, path, OpenCvStereoOptions{}, warnings);
  return rig;
}

namespace {

// cv::FileStorage XML (the YAML flavour is read with yaml-cpp: YamlStereoSource).
class FileStorageSource {
 public:
  explicit FileStorageSource(const std::filesystem::path& path) : path_(path) {
    try {
      fs_.open(path.string(), cv::FileStorage::READ);
    } catch (const cv::Exception& e) {
      throw std::runtime_error(path.string() + ": not a valid OpenCV FileStorage file: " + e.msg);
    }
    if (!fs_.isOpened()) throw std::runtime_error(path.string() + ": cannot open as OpenCV FileStorage");
    // A key given twice: FileStorage would silently take one of them.
    std::vector<std::string> seen;
    for (const cv::FileNode& n : fs_.root()) {
      const std::string name = n.name();
      if (std::find(seen.begin(), seen.end(), name) != seen.end()) Fail(path, name, "given twice");
      seen.push_back(name);
    }
  }
  cv::Mat Mat(const char* key, int rows, int cols) {
    cv::Mat m;
    const cv::FileNode n = fs_[key];
    if (n.empty()) Fail(path_, key, "missing");
    // The declared size before OpenCV allocates it (a corrupt `rows:` made it try ~80 GiB).
    if (n.isMap()) {
      const cv::FileNode r = n["rows"], c = n["cols"], d = n["data"];
      if (!r.isInt() || !c.isInt()) Fail(path_, key, "rows and cols must be integers");
      const int nr = static_cast<int>(r), nc = static_cast<int>(c);
      if (nr < 1 || nc < 1 || nr > 16 || nc > 16)
        Fail(path_, key, "declares a " + std::to_string(nr) + "x" + std::to_string(nc) + " matrix (1..16 rows and cols expected)");
      if (!d.isSeq() || static_cast<int>(d.size()) != nr * nc)
        Fail(path_, key, "data must hold rows x cols = " + std::to_string(nr * nc) + " numbers");
    }
    try {
      n >> m;
    } catch (const cv::Exception&) {
      Fail(path_, key, "not a matrix");
    }
    if (m.empty()) Fail(path_, key, "not a matrix");
    if ((rows > 0 && m.rows != rows) || (cols > 0 && m.cols != cols))
      Fail(path_, key, "wrong matrix size " + std::to_string(m.rows) + "x" + std::to_string(m.cols));
    m.convertTo(m, CV_64F);
    for (int r = 0; r < m.rows; ++r)
      for (int c = 0; c < m.cols; ++c)
        if (!std::isfinite(m.at<double>(r, c)))
          Fail(path_, key, "entry (" + std::to_string(r) + ", " + std::to_string(c) + ") is not finite");
    return m;
  }
  bool Has(const char* key) const { return !fs_[key].empty(); }
  // Integers only: FileNode's int conversion of a real (e.g. 1e300) is an overflowing cvRound.
  int Int(const char* key, int def) {
    const cv::FileNode n = fs_[key];
    if (n.empty()) return def;
    if (!n.isInt()) Fail(path_, key, "must be an integer");
    return static_cast<int>(n);
  }

 private:
  std::filesystem::path path_;
  cv::FileStorage fs_;
};

// OpenCV's YAML flavour ("%YAML:1.0", "!!opencv-matrix" maps of rows, cols, dt, data), read with
// yaml-cpp: OpenCV 4.6's own YAML parser loops forever on some corrupt files (a header line
// repeated, found by fuzz/fuzz_opencv_stereo.cpp) and aborts on others.
class YamlStereoSource {
 public:
  explicit YamlStereoSource(const std::filesystem::path& path) : path_(path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error(path.string() + ": cannot open");
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    // "%YAML:1.0" is OpenCV's directive, not YAML syntax: the first line goes.
    if (text.rfind("%YAML", 0) == 0) text.erase(0, std::min(text.size(), text.find('\n')));
    try {
      root_ = YAML::Load(text);
    } catch (const YAML::Exception& e) {
      throw std::runtime_error(path.string() + ": not valid YAML: " + e.what());
    }
    if (!root_.IsMap()) throw std::runtime_error(path.string() + ": expected a YAML map of M1, D1, M2, D2, R, T");
    RequireUniqueKeys(root_, path, "");
  }
  cv::Mat Mat(const char* key, int rows, int cols) {
    int r = 0, c = 0;
    const std::vector<double> v = ReadMatrix(Root()[key], path_, key, rows, cols, &r, &c);
    return cv::Mat(r, c, CV_64F, const_cast<double*>(v.data())).clone();
  }
  int Int(const char* key, int def) { return Root()[key] ? ReadScalar<int>(Root()[key], path_, key) : def; }
  bool Has(const char* key) const { return static_cast<bool>(Root()[key]); }

 private:
  const YAML::Node& Root() const { return root_; }  // const access: a missing key is not inserted
  std::filesystem::path path_;
  YAML::Node root_;
};

void RequireNonEmptyFile(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw std::runtime_error(path.string() + ": file not found");
  if (std::filesystem::file_size(path, ec) == 0) throw std::runtime_error(path.string() + ": file is empty");
}

/// `path` holds M1 D1 M2 D2 and, unless `extrinsics` is given, R T; a key missing from the first
/// file is read from the second (stereo_calib's intrinsics.yml + extrinsics.yml).
template <class Source>
Rig ReadOpenCvStereo(const std::filesystem::path& path, const std::filesystem::path& extrinsics,
                     const OpenCvStereoOptions& options, std::vector<std::string>* warnings) {
  RequireNonEmptyFile(path);
  Source src(path);
  std::optional<Source> ext;
  if (!extrinsics.empty()) {
    RequireNonEmptyFile(extrinsics);
    ext.emplace(extrinsics);
  }
  auto from = [&](const char* key) -> Source& { return src.Has(key) || !ext ? src : *ext; };
  auto mat = [&](const char* key, int rows, int cols) { return from(key).Mat(key, rows, cols); };
  auto size_key = [&](const char* key) -> std::optional<int> {
    if (!from(key).Has(key)) return std::nullopt;
    return from(key).Int(key, 0);
  };
  std::optional<int> w = size_key("image_width"), h = size_key("image_height");
  if (!w && !h && options.image_size) w = options.image_size->first, h = options.image_size->second;
  const int width = w.value_or(0), height = h.value_or(0);  // checked once the matrices are read
  auto camera = [&](const char* mk, const char* dk, const std::string& name) {
    const cv::Mat M = mat(mk, 3, 3);
    if (M.at<double>(2, 0) != 0.0 || M.at<double>(2, 1) != 0.0 || M.at<double>(2, 2) != 1.0 || M.at<double>(1, 0) != 0.0)
      Fail(path, mk, "not a camera matrix [fx 0 cx; 0 fy cy; 0 0 1] (bottom row must be 0 0 1)");
    if (M.at<double>(0, 1) != 0.0) Fail(path, mk, "skew (entry 0,1) must be 0");
    const cv::Mat D = mat(dk, 0, 0);
    if (D.rows != 1 && D.cols != 1) Fail(path, dk, "must be a vector");
    PinholeCamera c;
    c.width = width;
    c.height = height;
    c.name = name;
    c.fx = M.at<double>(0, 0);
    c.fy = M.at<double>(1, 1);
    c.cx = M.at<double>(0, 2);
    c.cy = M.at<double>(1, 2);
    c.distortion.assign(D.begin<double>(), D.end<double>());
    c.model = c.distortion.size() > 5 ? DistortionModel::kRational : DistortionModel::kPlumbBob;
    if (c.distortion.size() > 8) Fail(path, dk, "more than 8 coefficients are not supported");
    return c;
  };
  Rig rig;
  rig.left = camera("M1", "D1", "left");
  rig.right = camera("M2", "D2", "right");
  const cv::Mat R = mat("R", 3, 3), T = mat("T", 0, 0);
  if (T.total() != 3) Fail(path, "T", "must have 3 entries");
  Eigen::Matrix3d Re;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) Re(r, c) = R.at<double>(r, c);
  if ((Re.transpose() * Re - Eigen::Matrix3d::Identity()).norm() > 1e-4) Fail(path, "R", "not a rotation");
  if (Re.determinant() < 0) Fail(path, "R", "not a rotation (determinant -1: a reflection)");
  Eigen::Isometry3d right_from_left = Eigen::Isometry3d::Identity();
  right_from_left.linear() = Eigen::Quaterniond(Re).normalized().toRotationMatrix();
  right_from_left.translation() = Eigen::Vector3d(T.at<double>(0), T.at<double>(1), T.at<double>(2));
  rig.right_from_left = right_from_left;
  if (!w || !h)
    Fail(path, !w ? "image_width" : "image_height",
         "missing (OpenCV's stereo_calib does not write the image size): add 'image_width: W' and 'image_height: H' "
         "to the file, or give the size (ajar calib convert --image-size WxH)");
  try {
    rig.Validate();
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(path.string() + ": " + e.what());
  }
  WarnImplausibleBaseline(rig, ext ? extrinsics : path, options, warnings);
  return rig;
}

/// stereo_calib's pair: intrinsics.<ext> -> extrinsics.<ext> beside it, when that file exists.
std::filesystem::path ExtrinsicsBeside(const std::filesystem::path& path) {
  const std::string stem = path.stem().string();
  const auto at = stem.rfind("intrinsics");
  if (at == std::string::npos) return {};
  const auto other = path.parent_path() / (stem.substr(0, at) + "extrinsics" + stem.substr(at + 10) + path.extension().string());
  std::error_code ec;
  return std::filesystem::exists(other, ec) ? other : std::filesystem::path();
}

}  // namespace

Rig LoadOpenCvStereo(const std::filesystem::path& path, const OpenCvStereoOptions& options, std::vector<std::string>* warnings) {
  const std::filesystem::path extrinsics = !options.extrinsics.empty() ? options.extrinsics : ExtrinsicsBeside(path);
  // OpenCV's FileStorage parser throws cv::Exception (failed assertions on corrupt files) and
  // std::length_error from its strings (found by fuzz/fuzz_opencv_stereo.cpp): all become errors
  // naming the file.
  try {
    if (path.extension() == ".xml" || path.extension() == ".XML")
      return ReadOpenCvStereo<FileStorageSource>(path, extrinsics, options, warnings);
    return ReadOpenCvStereo<YamlStereoSource>(path, extrinsics, options, warnings);
  } catch (const std::runtime_error&) {
    throw;
  } catch (const cv::Exception& e) {
    throw std::runtime_error(path.string() + ": not a valid OpenCV FileStorage file: " + e.msg);
  } catch (const std::exception& e) {
    throw std::runtime_error(path.string() + ": not a valid OpenCV FileStorage file: " + e.what());
  }
}

namespace {

void EmitMatrix(YAML::Emitter& out, const std::string& key, int rows, int cols, const std::vector<double>& data) {
  out << YAML::Key << key << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "rows" << YAML::Value << rows;
  out << YAML::Key << "cols" << YAML::Value << cols;
  out << YAML::Key << "data" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (double d : data) out << d;
  out << YAML::EndSeq << YAML::EndMap;
}

void EmitCamera(YAML::Emitter& out, const std::string& key, const PinholeCamera& c, const Eigen::Matrix<double, 3, 4>& P) {
  out << YAML::Key << key << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "image_width" << YAML::Value << c.width;
  out << YAML::Key << "image_height" << YAML::Value << c.height;
  out << YAML::Key << "camera_name" << YAML::Value << c.name;
  EmitMatrix(out, "camera_matrix", 3, 3, {c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1});
  out << YAML::Key << "distortion_model" << YAML::Value
      << (c.model == DistortionModel::kRational ? "rational_polynomial" : "plumb_bob");
  std::vector<double> d = c.distortion;
  d.resize(c.model == DistortionModel::kRational ? 8 : 5, 0.0);
  EmitMatrix(out, "distortion_coefficients", 1, static_cast<int>(d.size()), d);
  EmitMatrix(out, "rectification_matrix", 3, 3, {1, 0, 0, 0, 1, 0, 0, 0, 1});
  std::vector<double> prow;
  for (int r = 0; r < 3; ++r)
    for (int cc = 0; cc < 4; ++cc) prow.push_back(P(r, cc));
  EmitMatrix(out, "projection_matrix", 3, 4, prow);
  out << YAML::EndMap;
}

std::vector<double> RowMajor(const Eigen::Isometry3d& T) {
  std::vector<double> v;
  const Eigen::Matrix4d m = T.matrix();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) v.push_back(m(r, c));
  return v;
}

}  // namespace

void SaveRig(const Rig& rig, const std::filesystem::path& path) {
  rig.Validate();
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  Eigen::Matrix<double, 3, 4> P = Eigen::Matrix<double, 3, 4>::Zero();
  P.leftCols<3>() = rig.left.K();
  EmitCamera(out, "left", rig.left, P);
  if (rig.right && rig.right_from_left) {
    Eigen::Matrix<double, 3, 4> Pr = Eigen::Matrix<double, 3, 4>::Zero();
    Pr.leftCols<3>() = rig.right->K();
    // ROS convention for a rectified pair: P(0,3) = -fx * baseline.
    Pr(0, 3) = rig.right->fx * rig.right_from_left->translation().x();
    EmitCamera(out, "right", *rig.right, Pr);
    EmitMatrix(out, "right_from_left", 4, 4, RowMajor(*rig.right_from_left));
  }
  if (rig.laser_from_camera) EmitMatrix(out, "laser_from_camera", 4, 4, RowMajor(*rig.laser_from_camera));
  if (rig.camera_height_m) out << YAML::Key << "camera_height_m" << YAML::Value << *rig.camera_height_m;
  out << YAML::Key << "gravity_in_camera" << YAML::Value << YAML::Flow << YAML::BeginSeq << rig.gravity_in_camera.x()
      << rig.gravity_in_camera.y() << rig.gravity_in_camera.z() << YAML::EndSeq;
  out << YAML::EndMap;
  WriteFileAtomically(path, std::string("# ajar rig file (see README.md, 'Rig file')\n") + out.c_str() + "\n");
}

}  // namespace ajar
