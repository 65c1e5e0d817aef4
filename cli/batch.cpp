#include "batch.hpp"
#include "ajar/io/image_files.hpp"

#include "ajar/core/models.hpp"

#ifdef AJAR_HAVE_ROS
#include "ajar_ros/bag.hpp"
#endif

#include <fstream>
#include <CLI/CLI.hpp>
#include <iostream>
#include <opencv2/imgcodecs.hpp>

namespace ajar::cli {

std::string FindModelFile(const std::string& given, const std::string& name, const GlobalFlags& flags) {
  if (!given.empty()) return given;
  const auto p = FindModel(name, flags.model_dir);
  return p ? p->string() : "";
}


namespace {
#ifndef AJAR_HAVE_ROS
std::string NoRosMessage(const std::filesystem::path& bag) {
  return bag.string() + ": this ajar was built without the ROS 1 adapter, so it reads no bags (scripts/install-deps "
         "installs ROS 1 from Debian: ros-core-dev librosbag-dev libcv-bridge-dev libmessage-filters-dev; then rebuild)";
}
#endif

int g_picture_failures = 0;  // pictures that could not be written during the current RunBatch

bool SameFile(const std::filesystem::path& a, const std::filesystem::path& b) {
  std::error_code ec;
  const auto ca = std::filesystem::weakly_canonical(a, ec);
  if (ec) return false;
  const auto cb = std::filesystem::weakly_canonical(b, ec);
  return !ec && ca == cb;
}
}  // namespace

void PrepareDrawDir(const std::filesystem::path& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw std::runtime_error(dir.string() + ": cannot create the --draw folder: " + ec.message());
  if (!std::filesystem::is_directory(dir, ec)) throw std::runtime_error(dir.string() + ": --draw is not a folder");
  const auto probe = dir / ".ajar_write_probe";
  {
    std::ofstream f(probe);
    if (!(f << "x")) throw std::runtime_error(dir.string() + ": cannot write pictures into the --draw folder (permission?)");
  }
  std::filesystem::remove(probe, ec);
}

bool WritePicture(const std::filesystem::path& path, const cv::Mat& picture, FrameResult& r) {
  bool ok = true;
  try {
    if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path());  // mirrored sub-folders
    WriteImageFile(path, picture);
  } catch (const std::exception&) {
    ok = false;
  }
  if (!ok) {
    ++g_picture_failures;
    if (!r.extra.contains("warnings")) r.extra["warnings"] = nlohmann::ordered_json::array();
    r.extra["warnings"].push_back(path.string() + ": cannot write picture");
  }
  return ok;
}

void AddBatchOptions(CLI::App& sub, BatchArgs& args) {
  sub.add_option("INPUT", args.inputs, "Image files and/or folders (companions <stem>_right/_depth/_scan are found by stem)");
  sub.add_flag("-r,--recursive", args.recursive, "Descend into sub-folders");
  sub.add_option("-o,--out", args.out, "Output JSON Lines file ('-' = stdout)")->capture_default_str();
}

Rig LoadRigWarning(const std::filesystem::path& path, const GlobalFlags& flags) {
  std::vector<std::string> warnings;
  Rig rig = LoadRig(path, &warnings);
  if (!flags.quiet)
    for (const auto& w : warnings) std::cerr << "warning: " << w << "\n";
  return rig;
}

std::filesystem::path MirroredPath(const BatchArgs& args, const InputItem& item, const std::filesystem::path& dir,
                                   const std::string& suffix, std::set<std::filesystem::path>& taken) {
  namespace fs = std::filesystem;
  fs::path rel = item.image.filename();
  std::error_code ec;
  for (const std::string& in : args.inputs) {
    if (!fs::is_directory(in, ec)) continue;
    const fs::path r = item.image.lexically_normal().lexically_relative(fs::path(in).lexically_normal());
    if (!r.empty() && *r.begin() != "..") {
      rel = r;
      break;
    }
  }
  const fs::path out = dir / rel.parent_path() / (rel.stem().string() + suffix);
  if (!taken.insert(out).second)
    throw std::runtime_error(item.image.string() + ": its output " + out.string() +
                             " was already written for another input (same name in two inputs: give one folder)");
  return out;
}

bool IsBagFile(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".bag";
}

bool HaveRos() {
#ifdef AJAR_HAVE_ROS
  return true;
#else
  return false;
#endif
}

void AddBagOptions(CLI::App& sub, BatchArgs& args) {
  sub.add_option("--topics", args.topics,
                 "ROS 1 bag inputs (<name>.bag): which topics carry what, KEY=/topic,... with keys image (required), "
                 "depth, right, camera_info, right_camera_info, scan; each line's t_s is the image's header stamp")
      ->type_name("SPEC");
}

Rig RigFromBag(const BatchArgs& args, const Rig& base) {
  for (const std::string& in : args.inputs) {
    if (!IsBagFile(in)) continue;
#ifdef AJAR_HAVE_ROS
    if (args.topics.empty()) throw std::runtime_error(in + ": no --rig, and no --topics camera_info=/topic to take the cameras from");
    return ajar_ros::ReadBagRig(in, ajar_ros::BagTopics::Parse(args.topics), base);
#else
    (void)base;
    throw std::runtime_error(NoRosMessage(in));
#endif
  }
  throw std::runtime_error("--rig is required (no .bag input with a camera_info topic to take the cameras from)");
}

void AddVideoOptions(CLI::App& sub, BatchArgs& args) {
  sub.add_option("--camera", args.camera, "Also read frames from camera N (/dev/videoN), after the INPUTs; stop with "
                                          "--max-frames or Ctrl-C (every finished line is kept)")
      ->check(CLI::Range(0, 1000));
  sub.add_option("--max-frames", args.max_frames, "Video files and --camera: at most this many frames each (0 = all)")
      ->check(CLI::Range(0, 100000000))
      ->capture_default_str();
}

namespace {

/// One frame of a video, camera or bag, for RunFrames.
struct SourceFrame {
  int index = 0;
  double t_s = 0;
  std::function<FrameResult()> process;  ///< the frame's line (throws: an error line)
};

/// One line per frame of a frame source (video, camera, bag): `next` gives the frames in order,
/// std::nullopt at the end; at most args.max_frames of them.
void RunFrames(const BatchArgs& args, const GlobalFlags& flags, std::size_t total, const std::string& name,
               const std::function<std::optional<SourceFrame>()>& next, JsonlWriter* writer, BatchReport& report,
               const InputItem& item) {
  Progress progress(total, "frames of " + name, !flags.quiet);
  for (int n = 0; args.max_frames <= 0 || n < args.max_frames; ++n) {
    std::optional<SourceFrame> f = next();
    if (!f) break;
    FrameResult result;
    const std::string where = name + ": frame " + std::to_string(f->index);
    try {
      result = f->process();
    } catch (const std::exception& e) {
      result = FrameResult{};
      result.error = where + ": " + e.what();
    }
    result.image = name;
    result.frame = f->index;
    if (!result.error && !result.extra.contains("t_s")) result.extra["t_s"] = f->t_s;
    if (args.sink && !result.error) {
      try {
        args.sink(item, result);
      } catch (const std::exception& e) {
        result.error = where + ": " + e.what();
      }
    }
    if (writer) writer->Write(result);
    report.Add(where, result.error);
    progress.Tick(result.error.has_value());
  }
  progress.Finish();
}

/// The frames of one video (or camera) through args.video_process, one line each.
void RunVideo(const BatchArgs& args, const GlobalFlags& flags, VideoReader& video, std::optional<VideoReader>& right,
              JsonlWriter* writer, BatchReport& report, const InputItem& item) {
  const std::size_t total = video.frame_count() > 0 ? static_cast<std::size_t>(video.frame_count()) : 0;
  RunFrames(args, flags, total, video.name(), [&]() -> std::optional<SourceFrame> {
    std::optional<VideoFrame> f = video.Next();
    if (!f) return std::nullopt;
    SourceFrame s;
    s.index = f->index;
    s.t_s = f->t_s;
    s.process = [&, f] {
      std::vector<cv::Mat> frames{f->bgr};
      if (right) {
        std::optional<VideoFrame> r = right->Next();
        if (!r) throw std::runtime_error("the right video " + right->name() + " has no frame " + std::to_string(f->index));
        frames.push_back(r->bgr);
      }
      return args.video_process(item, frames, *f);
    };
    return s;
  }, writer, report, item);
}

/// The frames of one ROS 1 bag through args.bag_process, one line each.
void RunBag(const BatchArgs& args, const GlobalFlags& flags, JsonlWriter* writer, BatchReport& report, const InputItem& item) {
#ifdef AJAR_HAVE_ROS
  if (args.topics.empty())
    throw std::runtime_error(item.image.string() + ": a ROS bag needs --topics image=/topic[,depth=/topic,camera_info=/topic,...]");
  ajar_ros::BagReader bag(item.image, ajar_ros::BagTopics::Parse(args.topics));
  std::optional<ajar_ros::BagFrame> current;
  RunFrames(args, flags, static_cast<std::size_t>(bag.frame_count()), item.image.string(), [&]() -> std::optional<SourceFrame> {
    current = bag.Next();
    if (!current) return std::nullopt;
    SourceFrame s;
    s.index = current->index;
    s.t_s = current->t_s;
    s.process = [&] {
      if (current->error) throw std::runtime_error(*current->error);
      return args.bag_process(item, current->frame, current->index);
    };
    return s;
  }, writer, report, item);
#else
  (void)args, (void)flags, (void)writer, (void)report;
  throw std::runtime_error(NoRosMessage(item.image));
#endif
}

}  // namespace

int RunBatch(const BatchArgs& args, const GlobalFlags& flags, const std::string& what,
             const std::function<FrameResult(const InputItem&)>& process) {
  std::vector<std::filesystem::path> paths(args.inputs.begin(), args.inputs.end());
  InputOptions opts;
  opts.recursive = args.recursive;
  if (paths.empty() && !args.camera) throw CLI::RequiredError("INPUT (or --camera)");
  const std::vector<InputItem> items = CollectInputs(paths, opts);
  if (items.empty() && !args.camera) {
    std::cerr << "no " << what << " found in the given inputs\n";
    return 1;
  }
  if (args.out != "-") {
    for (const auto& item : items)
      for (const auto& p : {std::optional<std::filesystem::path>(item.image), item.right, item.depth, item.scan, item.cloud})
        if (p && SameFile(*p, args.out))
          throw std::runtime_error("--out " + args.out + " is one of the inputs (" + p->string() +
                                   "); writing it would destroy that input: choose another file");
  }
  g_picture_failures = 0;
  std::optional<JsonlWriter> writer;
  if (args.jsonl) writer.emplace(args.out);
  BatchReport report;
  Progress progress(items.size(), what, !flags.quiet);
  auto video_error = [&](const InputItem& item, const std::string& why) {
    FrameResult r;
    r.image = item.image.string();
    r.error = why;
    if (writer) writer->Write(r);
    report.Add(item.image.string(), r.error);
  };
  for (const auto& item : items) {
    if (!item.error && IsBagFile(item.image)) {
      if (!args.bag_process) {
        video_error(item, item.image.string() + ": a ROS bag (`ajar detect`, `features` and `track` read bags with --topics)");
      } else {
        try {
          RunBag(args, flags, writer ? &*writer : nullptr, report, item);
        } catch (const std::exception& e) {
          video_error(item, e.what());
        }
      }
      progress.Tick(false);
      continue;
    }
    if (!item.error && IsVideoFile(item.image)) {
      if (!args.video_process) {
        video_error(item, item.image.string() + ": a video file (`ajar detect` and `ajar track` read videos)");
      } else {
        try {
          VideoReader video(item.image);
          std::optional<VideoReader> right;
          if (args.video_stereo) {
            const auto r = item.image.parent_path() / (item.image.stem().string() + "_right" + item.image.extension().string());
            std::error_code ec;
            if (!std::filesystem::exists(r, ec))
              throw std::runtime_error(item.image.string() + ": no right video " + r.string() + " (stereo needs <stem>_right" +
                                       item.image.extension().string() + ")");
            right.emplace(r);
          }
          RunVideo(args, flags, video, right, writer ? &*writer : nullptr, report, item);
        } catch (const std::exception& e) {
          video_error(item, e.what());
        }
      }
      progress.Tick(false);
      continue;
    }
    FrameResult result;
    if (item.error) {
      result.image = item.image.string();
      result.error = *item.error;
    } else {
      try {
        result = process(item);
      } catch (const std::exception& e) {
        result = FrameResult{};
        result.error = e.what();
      }
      result.image = item.image.string();
    }
    if (args.sink && !result.error) {
      try {
        args.sink(item, result);
      } catch (const std::exception& e) {
        result.error = e.what();
      }
    }
    if (writer) writer->Write(result);
    report.Add(item.image.string(), result.error);
    progress.Tick(result.error.has_value());
  }
  progress.Finish();
  if (args.camera) {
    InputItem cam;
    cam.image = "camera " + std::to_string(*args.camera);
    cam.stem = "camera" + std::to_string(*args.camera);
    try {
      if (!args.video_process) throw std::runtime_error("this command does not read cameras");
      if (args.video_stereo) throw std::runtime_error("a stereo camera pair is not supported (record two videos: left.mp4, left_right.mp4)");
      VideoReader video(*args.camera);
      std::optional<VideoReader> none;
      RunVideo(args, flags, video, none, writer ? &*writer : nullptr, report, cam);
    } catch (const std::exception& e) {
      video_error(cam, e.what());
    }
  }
  int code = report.Summarise(what);
  if (g_picture_failures > 0) {
    std::cerr << g_picture_failures << " picture(s) could not be written (see \"warnings\" on their lines)\n";
    code = std::max(code, 1);
  }
  return code;
}

}  // namespace ajar::cli
