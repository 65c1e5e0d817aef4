// `ajar bag write`: a ROS 1 bag from a folder of frames (image + _depth / _right / _scan
// companions, camera_info from the rig), for the ROS node (ajar_ros_node) and for replaying
// recorded folders into ROS. Needs the ROS adapter (cmake/ajarRos.cmake).
#include <iostream>
#include <memory>

#include "ajar/core/inputs.hpp"
#include "ajar/perception/door_perception.hpp"
#include "batch.hpp"

#ifdef AJAR_HAVE_ROS
#include "ajar_ros/bag.hpp"
#endif

namespace ajar::cli {

namespace {

struct BagWriteArgs {
  std::vector<std::string> inputs;
  bool recursive = false;
  std::string rig, bag, topics;
  double rate_hz = 15.0, start_s = 1.0;
  int loop = 1;
  bool no_depth = false, no_right = false, no_scan = false;
};

}  // namespace

void AddBagCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code) {
  auto* bag = app.add_subcommand("bag", "ROS 1 bags: write one from a folder of frames (reading bags: --topics on detect, "
                                        "features and track)");
  bag->require_subcommand(1);
  auto a = std::make_shared<BagWriteArgs>();
  auto* w = bag->add_subcommand(
      "write",
      "Write the frames of INPUTs (images with their <stem>_depth / _right / _scan companions) into a new ROS 1 bag: "
      "sensor_msgs/Image (bgr8; depth 16UC1 mm), sensor_msgs/CameraInfo from the rig, sensor_msgs/LaserScan; frame k "
      "stamped --start + k / --rate, header.frame_id = the rig's camera names.\n\n"
      "Examples:\n  ajar bag write datasets/samples/mixed/frames --rig datasets/samples/mixed/rig.yaml --bag out/mixed.bag\n"
      "  ajar bag write datasets/samples/sequence/frames --rig datasets/samples/sequence/rig.yaml --bag seq.bag --no-depth\n"
      "  ajar bag write frames/ --rig rig.yaml --bag rgbd30.bag --rate 30 --loop 25 --no-right --no-scan\n"
      "  rosbag play out/mixed.bag   # then: ajar_ros_node image:=/camera/image_raw depth:=/camera/depth/image_raw "
      "camera_info:=/camera/camera_info");
  w->add_option("INPUT", a->inputs, "Image files and/or folders")->required();
  w->add_flag("-r,--recursive", a->recursive, "Descend into sub-folders");
  w->add_option("--rig", a->rig, "Rig file: the cameras' camera_info and frame names")->required();
  w->add_option("--bag", a->bag, "The bag to write (replaced if it exists)")->required();
  w->add_option("--topics", a->topics, "Topic names, KEY=/topic,... (keys image, depth, right, camera_info, "
                                       "right_camera_info, scan; the others keep their defaults: " +
#ifdef AJAR_HAVE_ROS
                                           ajar_ros::BagTopics::Defaults().ToString() +
#else
                                           std::string("(built without ROS)") +
#endif
                                           ")")
      ->type_name("SPEC");
  w->add_option("--rate", a->rate_hz, "Frames per second of the stamps")->check(FiniteRange(0.01, 10000))->capture_default_str();
  w->add_option("--start", a->start_s, "Stamp of the first frame, seconds (> 0: ROS time 0 means unset)")
      ->check(FiniteRange(1e-3, 4e9))
      ->capture_default_str();
  w->add_option("--loop", a->loop, "Write the frames this many times in a row (long test bags)")->check(CLI::Range(1, 100000))->capture_default_str();
  w->add_flag("--no-depth", a->no_depth, "Leave the depth images out");
  w->add_flag("--no-right", a->no_right, "Leave the right images out");
  w->add_flag("--no-scan", a->no_scan, "Leave the laser scans out");
  w->callback([a, &flags, &exit_code] {
#ifdef AJAR_HAVE_ROS
    const Rig rig = LoadRigWarning(a->rig, flags);
    ajar_ros::BagTopics topics = ajar_ros::BagTopics::Defaults();
    if (!a->topics.empty()) {
      // Only the keys given replace the defaults (Parse requires image: add the default for it).
      const std::string spec = a->topics.find("image=") == std::string::npos ? "image=" + topics.image + "," + a->topics : a->topics;
      const ajar_ros::BagTopics given = ajar_ros::BagTopics::Parse(spec);
      for (const auto& [mine, theirs] : {std::pair{&topics.image, &given.image}, {&topics.depth, &given.depth},
                                         {&topics.right, &given.right}, {&topics.camera_info, &given.camera_info},
                                         {&topics.right_camera_info, &given.right_camera_info}, {&topics.scan, &given.scan}})
        if (!theirs->empty()) *mine = *theirs;
    }
    if (a->no_depth) topics.depth.clear();
    if (a->no_right) topics.right.clear(), topics.right_camera_info.clear();
    if (a->no_scan) topics.scan.clear();
    InputOptions io;
    io.recursive = a->recursive;
    const std::vector<InputItem> items = CollectInputs(std::vector<std::filesystem::path>(a->inputs.begin(), a->inputs.end()), io);
    if (items.empty()) throw std::runtime_error("no images found in the given inputs");
    ajar_ros::BagWriter writer(a->bag, rig, topics);
    PerceptionFrameLoad load;
    load.right = !a->no_right && rig.right.has_value();
    load.depth = !a->no_depth;
    load.scan = !a->no_scan;
    load.tolerate_one_sensor = false;
    Progress progress(items.size() * static_cast<std::size_t>(a->loop), "frames", !flags.quiet);
    int frames = 0, failed = 0;
    for (int l = 0; l < a->loop; ++l)
      for (const InputItem& item : items) {
        try {
          const PerceptionFrame f = LoadPerceptionFrame(item, load);
          writer.Write(f, a->start_s + frames / a->rate_hz);
          ++frames;
        } catch (const std::exception& e) {
          if (l == 0) std::cerr << "error: " << e.what() << "\n";
          ++failed;
        }
        progress.Tick(false);
      }
    progress.Finish();
    const int messages = writer.Close();
    if (!flags.quiet)
      std::cerr << "bag write: " << frames << " frames, " << messages << " messages (" << topics.ToString() << ") to "
                << a->bag << (failed ? ", " + std::to_string(failed) + " inputs failed" : "") << "\n";
    exit_code = failed ? 1 : 0;
#else
    (void)flags;
    throw std::runtime_error("ajar bag write: this ajar was built without the ROS 1 adapter (scripts/install-deps installs "
                             "ROS 1 from Debian; then rebuild)");
#endif
  });
}

}  // namespace ajar::cli
