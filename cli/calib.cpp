// `ajar calib show RIG`: loads a rig / camera_info / OpenCV stereo file and prints it.
#include <Eigen/Geometry>
#include <cmath>
#include <fstream>
#include <sstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>

#include "ajar/core/rig.hpp"
#include "batch.hpp"
#include "commands.hpp"

namespace ajar::cli {

namespace {

void PrintCamera(const std::string& label, const PinholeCamera& c) {
  std::cout << label << " '" << c.name << "': " << c.width << "x" << c.height << " px, fx " << c.fx << " fy " << c.fy
            << " cx " << c.cx << " cy " << c.cy << ", " << DistortionModelName(c.model);
  if (!c.distortion.empty()) {
    std::cout << " [";
    for (std::size_t i = 0; i < c.distortion.size(); ++i) std::cout << (i ? " " : "") << c.distortion[i];
    std::cout << "]";
  }
  const double hfov = 2.0 * std::atan2(0.5 * c.width, c.fx) * 180.0 / M_PI;
  const double vfov = 2.0 * std::atan2(0.5 * c.height, c.fy) * 180.0 / M_PI;
  std::cout << ", fov " << std::setprecision(4) << hfov << "x" << vfov << " deg\n" << std::setprecision(6);
}

void PrintTransform(const std::string& label, const Eigen::Isometry3d& T) {
  const Eigen::Quaterniond q(T.linear());
  const Eigen::AngleAxisd aa(T.linear());
  std::cout << label << ": t [" << T.translation().transpose() << "] m, q (x y z w) [" << q.x() << " " << q.y() << " "
            << q.z() << " " << q.w() << "], rotation " << aa.angle() * 180.0 / M_PI << " deg\n";
}

nlohmann::ordered_json CameraJson(const PinholeCamera& c) {
  return {{"name", c.name}, {"width", c.width}, {"height", c.height}, {"fx", c.fx}, {"fy", c.fy}, {"cx", c.cx},
          {"cy", c.cy}, {"distortion_model", DistortionModelName(c.model)}, {"distortion", c.distortion}};
}

nlohmann::ordered_json TransformJson(const Eigen::Isometry3d& T) {
  const Eigen::Quaterniond q(T.linear());
  return {{"position", {T.translation().x(), T.translation().y(), T.translation().z()}},
          {"orientation", {q.x(), q.y(), q.z(), q.w()}}};
}

}  // namespace

void AddCalibCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code) {
  auto* calib = app.add_subcommand("calib", "Calibration files: rigs, camera_info, OpenCV stereo");
  calib->require_subcommand(1);
  auto* show = calib->add_subcommand("show",
                                     "Load a rig file (or ROS camera_info, or OpenCV M1 D1 M2 D2 R T stereo file) and "
                                     "print it.\n\nExamples:\n  ajar calib show rig.yaml\n  ajar calib show "
                                     "left_camera_info.yaml\n  ajar calib show stereo.yml --json");
  auto path = std::make_shared<std::string>();
  auto as_json = std::make_shared<bool>(false);
  show->add_option("RIG", *path, "Rig / camera_info / OpenCV stereo file")->required();
  show->add_flag("--json", *as_json, "Print as JSON instead of text");
  show->callback([path, as_json, &flags, &exit_code] {
    try {
      const Rig rig = LoadRigWarning(*path, flags);
      if (*as_json) {
        nlohmann::ordered_json j;
        j["left"] = CameraJson(rig.left);
        if (rig.right) j["right"] = CameraJson(*rig.right);
        if (rig.right_from_left) j["right_from_left"] = TransformJson(*rig.right_from_left);
        if (rig.laser_from_camera) j["laser_from_camera"] = TransformJson(*rig.laser_from_camera);
        j["camera_height_m"] = rig.camera_height_m ? nlohmann::ordered_json(*rig.camera_height_m) : nullptr;
        j["gravity_in_camera"] = {rig.gravity_in_camera.x(), rig.gravity_in_camera.y(), rig.gravity_in_camera.z()};
        j["baseline_m"] = rig.BaselineM();
        std::cout << j.dump(2) << '\n';
      } else {
        std::cout << "rig " << *path << "\n";
        PrintCamera("  left ", rig.left);
        if (rig.right) PrintCamera("  right", *rig.right);
        if (rig.right_from_left) {
          PrintTransform("  right_from_left  ", *rig.right_from_left);
          std::cout << "  baseline " << rig.BaselineM() << " m\n";
        }
        if (rig.laser_from_camera) PrintTransform("  laser_from_camera", *rig.laser_from_camera);
        std::cout << "  camera height " << (rig.camera_height_m ? std::to_string(*rig.camera_height_m) + " m" : "unknown")
                  << "\n  gravity in camera [" << rig.gravity_in_camera.transpose() << "]\n";
      }
      exit_code = 0;
    } catch (const std::exception& e) {
      std::cerr << "ajar calib show: error: " << e.what() << '\n';
      exit_code = 1;
    }
  });

  struct ConvertArgs {
    std::string in, extrinsics, image_size, out;
  };
  auto c = std::make_shared<ConvertArgs>();
  auto* convert = calib->add_subcommand(
      "convert",
      "Write any calibration ajar reads (rig, camera_info, OpenCV stereo file, or OpenCV stereo_calib's\n"
      "intrinsics.yml + extrinsics.yml) as an ajar rig.yaml, with the image size the OpenCV files lack.\n\n"
      "Examples:\n"
      "  ajar calib convert intrinsics.yml --image-size 640x480 --out rig.yaml   # extrinsics.yml found beside it\n"
      "  ajar calib convert cam.yml --extrinsics ext.yml --image-size 1280x720 --out rig.yaml\n"
      "  ajar calib convert left_camera_info.yaml --out rig.yaml");
  convert->add_option("IN", c->in, "Calibration file (for stereo_calib: intrinsics.yml)")->required()->check(CLI::ExistingFile);
  convert->add_option("--extrinsics", c->extrinsics, "OpenCV file with R and T (default: extrinsics.<ext> beside an intrinsics.<ext>)")
      ->check(CLI::ExistingFile);
  convert->add_option("--image-size", c->image_size, "WxH in pixels, for OpenCV files without image_width / image_height");
  convert->add_option("-o,--out", c->out, "The rig file to write (atomically)")->required();
  convert->callback([c, &flags, &exit_code] {
    OpenCvStereoOptions o;
    o.extrinsics = c->extrinsics;
    if (!c->image_size.empty()) {
      int w = 0, h = 0;
      char x = 0, rest = 0;
      std::istringstream ss(c->image_size);
      if (!(ss >> w >> x >> h) || (x != 'x' && x != 'X') || (ss >> rest) || w < 1 || h < 1 || w > kMaxImageSidePx || h > kMaxImageSidePx)
        throw CLI::ValidationError("--image-size", "expected WxH with 1..32768 pixels each, e.g. 640x480, got '" + c->image_size + "'");
      o.image_size = std::make_pair(w, h);
    }
    std::vector<std::string> warnings;
    std::ifstream first_line(c->in);
    std::string line;
    std::getline(first_line, line);
    const bool opencv = line.rfind("%YAML", 0) == 0 || std::filesystem::path(c->in).extension() == ".xml";
    if (!opencv && (o.image_size || !o.extrinsics.empty()))
      throw CLI::ValidationError("--image-size/--extrinsics", "only for OpenCV calibration files; " + c->in + " is not one");
    const Rig rig = opencv ? LoadOpenCvStereo(c->in, o, &warnings) : LoadRig(c->in, &warnings);
    if (!flags.quiet)
      for (const auto& w : warnings) std::cerr << "warning: " << w << "\n";
    SaveRig(rig, c->out);
    if (!flags.quiet)
      std::cerr << "calib convert: " << (rig.right ? "stereo" : "mono") << " rig " << rig.left.width << "x" << rig.left.height
                << (rig.right ? ", baseline " + std::to_string(rig.BaselineM()) + " m" : std::string()) << " -> " << c->out << "\n";
    exit_code = 0;
  });
}

}  // namespace ajar::cli
