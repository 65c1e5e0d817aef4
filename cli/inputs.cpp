// `ajar inputs`: lists what a batch will see (each image with its companions and size), reading
// every file, so broken inputs show up before a long run.
#include <opencv2/core.hpp>

#include "ajar/pcd/pcd_io.hpp"
#include "ajar/core/image_io.hpp"
#include "ajar/io/image_files.hpp"
#include "ajar/core/laser.hpp"
#include "ajar/core/rig.hpp"
#include "batch.hpp"

namespace ajar::cli {

void AddInputsCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code) {
  auto args = std::make_shared<BatchArgs>();
  auto* sub = app.add_subcommand("inputs",
                                 "Read every input image and its companions (right, depth, scan) and write one ajar/1 "
                                 "line each with the image size and companion files; errors become \"error\" lines.\n\n"
                                 "Examples:\n  ajar inputs datasets/samples/mixed/frames\n"
                                 "  ajar inputs photos/ -r --out inputs.jsonl");
  AddBatchOptions(*sub, *args);
  sub->callback([args, &flags, &exit_code] {
    exit_code = RunBatch(*args, flags, "images", [](const InputItem& item) {
      FrameResult r;
      const cv::Mat img = LoadImageBgr(item.image);
      r.width = img.cols;
      r.height = img.rows;
      nlohmann::ordered_json comp = nlohmann::ordered_json::object();
      if (item.right) {
        const cv::Mat right = LoadImageBgr(*item.right);
        if (right.size() != img.size())
          throw std::runtime_error(item.right->string() + ": size " + std::to_string(right.cols) + "x" +
                                   std::to_string(right.rows) + " differs from the left image");
        comp["right"] = item.right->string();
      }
      if (item.depth) {
        const cv::Mat depth = LoadDepthMetres(*item.depth);
        if (depth.size() != img.size())
          throw std::runtime_error(item.depth->string() + ": size " + std::to_string(depth.cols) + "x" +
                                   std::to_string(depth.rows) + " differs from the image");
        comp["depth"] = item.depth->string();
      }
      if (item.scan) {
        const LaserScan scan = LoadLaserScan(*item.scan);
        comp["scan"] = item.scan->string();
        comp["scan_beams"] = scan.ranges_m.size();
      }
      if (item.gravity) {
        const Eigen::Vector3d g = LoadGravityJson(*item.gravity);
        comp["gravity"] = item.gravity->string();
        comp["gravity_in_camera"] = {g.x(), g.y(), g.z()};
      }
      if (item.cloud) {  // read like the others: a garbage .pcd is an error here, not a surprise later
        const Eigen::Matrix3Xd cloud = LoadPcd(*item.cloud);
        comp["cloud"] = item.cloud->string();
        comp["cloud_points"] = cloud.cols();
      }
      r.extra["companions"] = comp;
      return r;
    });
  });
}

}  // namespace ajar::cli
