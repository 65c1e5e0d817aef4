// ROS 1 bags as ajar input and output (ajar_ros/bag.hpp), on rosbag_storage (Debian librosbag-dev).
#include "ajar_ros/bag.hpp"

#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <ros/serialization.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include "ajar_ros/convert.hpp"

namespace ajar_ros {

namespace {

std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\n");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t\n") - b + 1);
}

std::string Fixed(double v, int digits = 3) {
  std::ostringstream o;
  o.setf(std::ios::fixed);
  o.precision(digits);
  o << v;
  return o.str();
}

// The header stamp of a serialised message whose first field is a std_msgs/Header (Image,
// CameraInfo, LaserScan): read from the raw bytes, so that indexing a topic does not decode its
// images (a 640x480 depth image is 600 kB).
double HeaderStamp(const rosbag::MessageInstance& m) {
  std::vector<std::uint8_t> buf(m.size());
  ros::serialization::OStream out(buf.data(), static_cast<std::uint32_t>(buf.size()));
  m.write(out);
  if (buf.size() < 12) throw std::runtime_error("message on " + m.getTopic() + " is too short for a header");
  ros::serialization::IStream in(buf.data(), static_cast<std::uint32_t>(buf.size()));
  std::uint32_t seq = 0, sec = 0, nsec = 0;
  in >> seq >> sec >> nsec;
  return static_cast<double>(sec) + 1e-9 * static_cast<double>(nsec);
}

ros::Time RosTime(double t_s) {
  ros::Time t;
  t.fromSec(t_s);
  return t;
}

}  // namespace

BagTopics BagTopics::Parse(const std::string& spec) {
  BagTopics t;
  std::set<std::string> seen;
  std::stringstream ss(spec);
  for (std::string item; std::getline(ss, item, ',');) {
    item = Trim(item);
    if (item.empty()) continue;
    const auto eq = item.find('=');
    if (eq == std::string::npos)
      throw std::invalid_argument("--topics: '" + item + "' is not KEY=/topic (keys: image, depth, right, camera_info, right_camera_info, scan)");
    const std::string key = Trim(item.substr(0, eq)), name = Trim(item.substr(eq + 1));
    if (!seen.insert(key).second) throw std::invalid_argument("--topics: '" + key + "' given twice");
    if (name.empty() || name[0] != '/') throw std::invalid_argument("--topics: " + key + " topic '" + name + "' must be a full name starting with '/'");
    if (key == "image") t.image = name;
    else if (key == "depth") t.depth = name;
    else if (key == "right") t.right = name;
    else if (key == "camera_info") t.camera_info = name;
    else if (key == "right_camera_info") t.right_camera_info = name;
    else if (key == "scan") t.scan = name;
    else throw std::invalid_argument("--topics: unknown key '" + key + "' (keys: image, depth, right, camera_info, right_camera_info, scan)");
  }
  if (t.image.empty()) throw std::invalid_argument("--topics '" + spec + "': no image=/topic");
  return t;
}

BagTopics BagTopics::Defaults() {
  BagTopics t;
  t.image = "/camera/image_raw";
  t.camera_info = "/camera/camera_info";
  t.depth = "/camera/depth/image_raw";
  t.right = "/camera/right/image_raw";
  t.right_camera_info = "/camera/right/camera_info";
  t.scan = "/scan";
  return t;
}

std::string BagTopics::ToString() const {
  std::string s;
  for (const auto& [k, v] : {std::pair{"image", image}, {"depth", depth}, {"right", right}, {"camera_info", camera_info},
                             {"right_camera_info", right_camera_info}, {"scan", scan}})
    if (!v.empty()) s += (s.empty() ? "" : ",") + std::string(k) + "=" + v;
  return s;
}

// ---------------------------------------------------------------------------------------------
// Reader

struct BagReader::Impl {
  std::filesystem::path path;
  BagTopics topics;
  BagReaderOptions options;
  rosbag::Bag bag;
  struct Indexed {
    std::vector<rosbag::MessageInstance> messages;  // record order
    std::vector<double> stamps;                     // header stamps, same order
    std::vector<std::size_t> by_stamp;              // indices sorted by stamp
  };
  Indexed images, depth, right, scan;
  std::vector<std::pair<double, ajar::PinholeCamera>> infos, right_infos;  // stamp order
  std::vector<std::string> info_errors;
  std::size_t next = 0;

  std::string Where() const { return path.string(); }

  void Index(const std::string& topic, const std::string& type, Indexed& out) {
    rosbag::View view(bag, rosbag::TopicQuery(topic));
    for (const rosbag::MessageInstance& m : view) {
      if (m.getDataType() != type)
        throw std::runtime_error(Where() + ": topic " + topic + " holds " + m.getDataType() + ", not " + type);
      out.stamps.push_back(HeaderStamp(m));
      out.messages.push_back(m);
    }
    out.by_stamp.resize(out.messages.size());
    for (std::size_t i = 0; i < out.by_stamp.size(); ++i) out.by_stamp[i] = i;
    std::stable_sort(out.by_stamp.begin(), out.by_stamp.end(), [&](std::size_t a, std::size_t b) { return out.stamps[a] < out.stamps[b]; });
  }

  void IndexInfos(const std::string& topic, std::vector<std::pair<double, ajar::PinholeCamera>>& out) {
    rosbag::View view(bag, rosbag::TopicQuery(topic));
    for (const rosbag::MessageInstance& m : view) {
      auto info = m.instantiate<sensor_msgs::CameraInfo>();
      if (!info) throw std::runtime_error(Where() + ": topic " + topic + " holds " + m.getDataType() + ", not sensor_msgs/CameraInfo");
      try {
        out.emplace_back(Seconds(info->header.stamp), CameraFromInfo(*info, Where() + ": " + topic));
      } catch (const std::exception& e) {
        info_errors.push_back(e.what());
      }
    }
    std::stable_sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  }

  // The message of `idx` nearest to t within tol; nullopt when none.
  static std::optional<std::size_t> Nearest(const Indexed& idx, double t, double tol) {
    auto it = std::lower_bound(idx.by_stamp.begin(), idx.by_stamp.end(), t,
                               [&](std::size_t i, double v) { return idx.stamps[i] < v; });
    std::optional<std::size_t> best;
    double best_d = tol;
    for (auto c : {it, it == idx.by_stamp.begin() ? idx.by_stamp.end() : std::prev(it)}) {
      if (c == idx.by_stamp.end()) continue;
      const double d = std::abs(idx.stamps[*c] - t);
      if (d <= best_d + 1e-12) {
        if (!best || d < best_d) best = *c;
        best_d = std::min(best_d, d);
      }
    }
    return best;
  }

  static std::optional<ajar::PinholeCamera> InfoAt(const std::vector<std::pair<double, ajar::PinholeCamera>>& v, double t) {
    if (v.empty()) return std::nullopt;
    std::optional<ajar::PinholeCamera> out = v.front().second;
    for (const auto& [s, c] : v)
      if (s <= t + 1e-9) out = c;
    return out;
  }
};

BagReader::BagReader(const std::filesystem::path& path, BagTopics topics, BagReaderOptions options)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.path = path;
  m.topics = std::move(topics);
  m.options = options;
  if (m.topics.image.empty()) throw std::invalid_argument(path.string() + ": no image topic given");
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw std::runtime_error(path.string() + ": no such bag file");
  try {
    m.bag.open(path.string(), rosbag::bagmode::Read);
  } catch (const rosbag::BagException& e) {
    throw std::runtime_error(path.string() + ": not a readable ROS 1 bag (" + e.what() + ")");
  }
  // Every topic asked for must be there: a typo would otherwise read as "no depth" on every frame.
  std::map<std::string, std::string> types;
  {
    rosbag::View all(m.bag);
    for (const rosbag::ConnectionInfo* c : all.getConnections()) types[c->topic] = c->datatype;
  }
  auto require = [&](const std::string& key, const std::string& topic, const std::string& type) {
    if (topic.empty()) return;
    auto it = types.find(topic);
    if (it == types.end()) {
      std::string have;
      for (const auto& [t, d] : types)
        if (d == "sensor_msgs/Image" || d == "sensor_msgs/CameraInfo" || d == "sensor_msgs/LaserScan")
          have += (have.empty() ? "" : ", ") + t + " (" + d.substr(12) + ")";
      throw std::runtime_error(path.string() + ": no topic " + topic + " (" + key + "); the bag has " + (have.empty() ? "no image, camera_info or scan topics" : have));
    }
    if (it->second != type) throw std::runtime_error(path.string() + ": topic " + topic + " (" + key + ") holds " + it->second + ", not " + type);
  };
  const BagTopics& t = m.topics;
  require("image", t.image, "sensor_msgs/Image");
  require("depth", t.depth, "sensor_msgs/Image");
  require("right", t.right, "sensor_msgs/Image");
  require("camera_info", t.camera_info, "sensor_msgs/CameraInfo");
  require("right_camera_info", t.right_camera_info, "sensor_msgs/CameraInfo");
  require("scan", t.scan, "sensor_msgs/LaserScan");
  try {
    m.Index(t.image, "sensor_msgs/Image", m.images);
    if (!t.depth.empty()) m.Index(t.depth, "sensor_msgs/Image", m.depth);
    if (!t.right.empty()) m.Index(t.right, "sensor_msgs/Image", m.right);
    if (!t.scan.empty()) m.Index(t.scan, "sensor_msgs/LaserScan", m.scan);
    if (!t.camera_info.empty()) m.IndexInfos(t.camera_info, m.infos);
    if (!t.right_camera_info.empty()) m.IndexInfos(t.right_camera_info, m.right_infos);
  } catch (const rosbag::BagException& e) {
    throw std::runtime_error(path.string() + ": " + e.what());
  } catch (const ros::Exception& e) {
    throw std::runtime_error(path.string() + ": " + e.what());
  }
}

BagReader::~BagReader() = default;
BagReader::BagReader(BagReader&&) noexcept = default;
BagReader& BagReader::operator=(BagReader&&) noexcept = default;

int BagReader::frame_count() const { return static_cast<int>(impl_->images.messages.size()); }
const std::filesystem::path& BagReader::path() const { return impl_->path; }

std::optional<BagFrame> BagReader::Next() {
  Impl& m = *impl_;
  if (m.next >= m.images.messages.size()) return std::nullopt;
  const std::size_t k = m.next++;
  const std::size_t i = m.images.by_stamp[k];  // frames in header-stamp order (a recorder may interleave)
  BagFrame f;
  f.index = static_cast<int>(k);
  f.t_s = m.images.stamps[i];
  f.frame.image = m.path.string();
  f.frame.t_s = f.t_s;
  const std::string at = m.path.string() + ": " + m.topics.image + " message " + std::to_string(i) + " (t " + Fixed(f.t_s) + " s)";
  try {
    auto img = m.images.messages[i].instantiate<sensor_msgs::Image>();
    if (!img) throw std::runtime_error("not a sensor_msgs/Image");
    f.frame_id = img->header.frame_id;
    f.frame.left_bgr = ImageToBgr(*img, "image");
    auto secondary = [&](const Impl::Indexed& idx, const std::string& topic, double tol) -> boost::shared_ptr<sensor_msgs::Image> {
      const auto j = Impl::Nearest(idx, f.t_s, tol);
      if (!j)
        throw std::runtime_error("no " + topic + " message within " + Fixed(1000 * tol, 0) + " ms of the image (sync tolerance)");
      auto msg = idx.messages[*j].instantiate<sensor_msgs::Image>();
      if (!msg) throw std::runtime_error(topic + ": not a sensor_msgs/Image");
      return msg;
    };
    if (!m.topics.depth.empty()) {
      cv::Mat d = DepthToMetres(*secondary(m.depth, m.topics.depth, m.options.sync_tolerance_s), m.topics.depth);
      if (d.size() != f.frame.left_bgr.size())
        throw std::runtime_error(m.topics.depth + ": depth " + std::to_string(d.cols) + "x" + std::to_string(d.rows) +
                                 " is not registered to the " + std::to_string(f.frame.left_bgr.cols) + "x" +
                                 std::to_string(f.frame.left_bgr.rows) + " image");
      f.frame.depth_m = std::move(d);
    }
    if (!m.topics.right.empty())
      f.frame.right_bgr = ImageToBgr(*secondary(m.right, m.topics.right, m.options.sync_tolerance_s), m.topics.right);
    if (!m.topics.scan.empty()) {
      const auto j = Impl::Nearest(m.scan, f.t_s, m.options.scan_tolerance_s);
      if (j) {
        auto s = m.scan.messages[*j].instantiate<sensor_msgs::LaserScan>();
        if (s) f.frame.scan = ScanFromMsg(*s);
      } else {
        f.frame.warnings.push_back("no " + m.topics.scan + " message within " + Fixed(1000 * m.options.scan_tolerance_s, 0) + " ms of the image");
      }
    }
    if (!m.topics.camera_info.empty()) {
      f.camera = Impl::InfoAt(m.infos, f.t_s);
      if (!f.camera)
        throw std::runtime_error(m.topics.camera_info + ": no usable camera_info" + (m.info_errors.empty() ? "" : " (" + m.info_errors.front() + ")"));
    }
    if (!m.topics.right_camera_info.empty()) f.right_camera = Impl::InfoAt(m.right_infos, f.t_s);
  } catch (const std::exception& e) {
    f.error = at + ": " + e.what();
  }
  return f;
}

namespace {

// The rig from the first camera_info (and right_camera_info) message of an open bag.
ajar::Rig RigOfBag(const rosbag::Bag& bag, const std::filesystem::path& path, const BagTopics& topics, const ajar::Rig& base) {
  if (topics.camera_info.empty())
    throw std::runtime_error(path.string() + ": no camera_info topic given (--topics camera_info=/...), and no --rig");
  auto first = [&](const std::string& topic) {
    rosbag::View view(bag, rosbag::TopicQuery(topic));
    if (view.size() == 0) throw std::runtime_error(path.string() + ": no message on " + topic);
    auto info = view.begin()->instantiate<sensor_msgs::CameraInfo>();
    if (!info) throw std::runtime_error(path.string() + ": topic " + topic + " holds " + view.begin()->getDataType() + ", not sensor_msgs/CameraInfo");
    return *info;
  };
  const sensor_msgs::CameraInfo left = first(topics.camera_info);
  std::optional<sensor_msgs::CameraInfo> right;
  if (!topics.right_camera_info.empty()) right = first(topics.right_camera_info);
  return RigFromInfo(left, right, base, path.string() + ": " + topics.camera_info);
}

}  // namespace

ajar::Rig BagReader::RigFromCameraInfo(const ajar::Rig& base) const { return RigOfBag(impl_->bag, impl_->path, impl_->topics, base); }

ajar::Rig ReadBagRig(const std::filesystem::path& path, const BagTopics& topics, const ajar::Rig& base) {
  rosbag::Bag bag;
  try {
    bag.open(path.string(), rosbag::bagmode::Read);
    return RigOfBag(bag, path, topics, base);
  } catch (const rosbag::BagException& e) {
    throw std::runtime_error(path.string() + ": not a readable ROS 1 bag (" + e.what() + ")");
  }
}

// ---------------------------------------------------------------------------------------------
// Writer

struct BagWriter::Impl {
  std::filesystem::path path;
  ajar::Rig rig;
  BagTopics topics;
  rosbag::Bag bag;
  bool open = false;
  int messages = 0;
  std::uint32_t seq = 0;
  double last_t = -1;
};

BagWriter::BagWriter(const std::filesystem::path& path, ajar::Rig rig, BagTopics topics) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.path = path;
  m.rig = std::move(rig);
  m.topics = std::move(topics);
  try {
    m.bag.open(path.string(), rosbag::bagmode::Write);
  } catch (const rosbag::BagException& e) {
    throw std::runtime_error(path.string() + ": cannot create the bag (" + e.what() + ")");
  }
  m.open = true;
}

BagWriter::~BagWriter() {
  if (impl_ && impl_->open) {
    try {
      Close();
    } catch (...) {
    }
  }
}
BagWriter::BagWriter(BagWriter&&) noexcept = default;
BagWriter& BagWriter::operator=(BagWriter&&) noexcept = default;

void BagWriter::Write(const ajar::PerceptionFrame& frame, double t_s) {
  Impl& m = *impl_;
  if (!m.open) throw std::logic_error("BagWriter::Write after Close");
  if (!(t_s > 0) || !(t_s > m.last_t)) throw std::invalid_argument("BagWriter: time " + Fixed(t_s, 6) + " s is not > 0 and after the last frame's");
  auto check = [](const cv::Mat& im, const ajar::PinholeCamera& c, const std::string& what) {
    if (im.cols != c.width || im.rows != c.height)
      throw std::invalid_argument("BagWriter: " + what + " " + std::to_string(im.cols) + "x" + std::to_string(im.rows) +
                                  " does not match the rig's " + std::to_string(c.width) + "x" + std::to_string(c.height));
  };
  check(frame.left_bgr, m.rig.left, "image");
  if (!frame.depth_m.empty()) check(frame.depth_m, m.rig.left, "depth image");
  if (!frame.right_bgr.empty()) {
    if (!m.rig.right) throw std::invalid_argument("BagWriter: a right image but the rig has no right camera");
    check(frame.right_bgr, *m.rig.right, "right image");
  }
  const ros::Time t = RosTime(t_s);
  std_msgs::Header h;
  h.seq = m.seq++;
  h.stamp = t;
  h.frame_id = m.rig.left.name;
  const BagTopics& tp = m.topics;
  try {
    m.bag.write(tp.image, t, BgrToImage(frame.left_bgr, h));
    ++m.messages;
    if (!tp.camera_info.empty()) {
      m.bag.write(tp.camera_info, t, InfoFromCamera(m.rig.left, h));
      ++m.messages;
    }
    if (!frame.depth_m.empty() && !tp.depth.empty()) {
      m.bag.write(tp.depth, t, DepthToImage16(frame.depth_m, h));
      ++m.messages;
    }
    if (!frame.right_bgr.empty() && !tp.right.empty()) {
      std_msgs::Header hr = h;
      hr.frame_id = m.rig.right->name;
      m.bag.write(tp.right, t, BgrToImage(frame.right_bgr, hr));
      ++m.messages;
      if (!tp.right_camera_info.empty()) {
        m.bag.write(tp.right_camera_info, t, RightInfoFromRig(m.rig, hr));
        ++m.messages;
      }
    }
    if (frame.scan && !tp.scan.empty()) {
      std_msgs::Header hs = h;
      hs.frame_id = "laser";
      m.bag.write(tp.scan, t, MsgFromScan(*frame.scan, hs));
      ++m.messages;
    }
  } catch (const rosbag::BagException& e) {
    throw std::runtime_error(m.path.string() + ": " + e.what());
  }
  m.last_t = t_s;
}

int BagWriter::Close() {
  Impl& m = *impl_;
  if (m.open) {
    m.bag.close();
    m.open = false;
  }
  return m.messages;
}

}  // namespace ajar_ros
