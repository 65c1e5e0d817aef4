// The ROS 1 adapter (issue 35): message conversions (seeded property tests), bag writing and
// reading with real rosbag files, and the ajar tool on bags (--topics) against the same frames
// read from files.
#include <gtest/gtest.h>
#include <rosbag/bag.h>

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>
#include <random>

#include "ajar/io/image_files.hpp"
#include "ajar_ros/bag.hpp"
#include "ajar_ros/convert.hpp"
#include "cli/cli_util.hpp"
#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using ajar::test::RunCli;
using ajar::test::TempDir;

const fs::path kSamples = fs::path(AJAR_SOURCE_DIR) / "datasets" / "samples";

std_msgs::Header Header(double t_s, const std::string& frame = "camera") {
  std_msgs::Header h;
  h.stamp.fromSec(t_s);
  h.frame_id = frame;
  return h;
}

ajar::Rig RandomStereoRig(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  ajar::Rig rig;
  for (ajar::PinholeCamera* c : {&rig.left, &*(rig.right = ajar::PinholeCamera{})}) {
    c->width = 320 + 32 * static_cast<int>(std::abs(u(rng)) * 20);
    c->height = 240 + 24 * static_cast<int>(std::abs(u(rng)) * 20);
    c->fx = 300 + 400 * std::abs(u(rng));
    c->fy = c->fx * (1 + 0.01 * u(rng));
    c->cx = c->width / 2.0 + 10 * u(rng);
    c->cy = c->height / 2.0 + 10 * u(rng);
    c->model = ajar::DistortionModel::kPlumbBob;
    c->distortion = {0.1 * u(rng), 0.05 * u(rng), 0.001 * u(rng), 0.001 * u(rng), 0.01 * u(rng)};
  }
  rig.left.name = "left_optical";
  rig.right->name = "right_optical";
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::AngleAxisd(0.05 * u(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized()).toRotationMatrix();
  t.translation() = Eigen::Vector3d(-(0.05 + 0.4 * std::abs(u(rng))), 0.01 * u(rng), 0.01 * u(rng));
  rig.right_from_left = t;
  return rig;
}

TEST(RosConvert, CameraInfoRoundTripRecoversTheRigOnRandomRigs) {
  std::mt19937 rng(3501);
  for (int i = 0; i < 50; ++i) {
    const ajar::Rig rig = RandomStereoRig(rng);
    const auto left = ajar_ros::InfoFromCamera(rig.left, Header(1.0, rig.left.name));
    const auto right = ajar_ros::RightInfoFromRig(rig, Header(1.0, rig.right->name));
    const ajar::Rig back = ajar_ros::RigFromInfo(left, right, ajar::Rig{}, "test");
    EXPECT_EQ(back.left.name, "left_optical");
    EXPECT_EQ(back.right->name, "right_optical");
    EXPECT_EQ(back.left.width, rig.left.width);
    EXPECT_NEAR(back.left.fx, rig.left.fx, 0);
    EXPECT_NEAR(back.right->cy, rig.right->cy, 0);
    ASSERT_EQ(back.right->distortion.size(), 5u);
    EXPECT_EQ(back.right->distortion[4], rig.right->distortion[4]);
    EXPECT_TRUE(back.right_from_left->matrix().isApprox(rig.right_from_left->matrix(), 1e-12)) << i;
    EXPECT_NEAR(back.BaselineM(), rig.BaselineM(), 1e-12);
  }
}

TEST(RosConvert, RectifiedRightInfoHasTheRosBaselineConvention) {
  const ajar::Rig rig = ajar::LoadRig(kSamples / "sequence" / "rig.yaml");
  const auto right = ajar_ros::RightInfoFromRig(rig, Header(1.0));
  // P[3] = -fx * baseline (REP-104 / image_pipeline), R = I for a rectified pair.
  EXPECT_NEAR(right.P[3], -rig.right->fx * rig.BaselineM(), 1e-12);
  EXPECT_EQ(right.R[0], 1.0);
  EXPECT_EQ(right.R[1], 0.0);
}

TEST(RosConvert, BadCameraInfoIsAClearError) {
  sensor_msgs::CameraInfo info = ajar_ros::InfoFromCamera(ajar::PinholeCamera{}, Header(1.0));
  info.K[0] = 0;
  ajar::test::ExpectError([&] { ajar_ros::CameraFromInfo(info, "/cam/info"); }, {"/cam/info", "camera_info"});
  info = ajar_ros::InfoFromCamera(ajar::PinholeCamera{}, Header(1.0));
  info.distortion_model = "equidistant";
  info.D = {0.1, 0, 0, 0};
  ajar::test::ExpectError([&] { ajar_ros::CameraFromInfo(info, "/cam/info"); }, {"/cam/info", "equidistant"});
  info = ajar_ros::InfoFromCamera(ajar::PinholeCamera{}, Header(1.0));
  info.width = 0;
  ajar::test::ExpectError([&] { ajar_ros::CameraFromInfo(info, "/cam/info"); }, {"/cam/info"});
}

TEST(RosConvert, ImagesInEveryColourEncodingBecomeTheSameBgr) {
  std::mt19937 rng(7);
  cv::Mat bgr(37, 53, CV_8UC3);
  cv::randu(bgr, 0, 255);
  const std_msgs::Header h = Header(2.0);
  const sensor_msgs::Image m = ajar_ros::BgrToImage(bgr, h);
  EXPECT_EQ(m.encoding, "bgr8");
  EXPECT_EQ(cv::norm(ajar_ros::ImageToBgr(m, "t"), bgr, cv::NORM_INF), 0);
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  sensor_msgs::Image mr;
  cv_bridge::CvImage(h, "rgb8", rgb).toImageMsg(mr);
  EXPECT_EQ(cv::norm(ajar_ros::ImageToBgr(mr, "t"), bgr, cv::NORM_INF), 0);
  cv::Mat grey(10, 12, CV_8UC1, cv::Scalar(77));
  sensor_msgs::Image mg;
  cv_bridge::CvImage(h, "mono8", grey).toImageMsg(mg);
  const cv::Mat g = ajar_ros::ImageToBgr(mg, "t");
  EXPECT_EQ(g.type(), CV_8UC3);
  EXPECT_EQ(g.at<cv::Vec3b>(3, 4), cv::Vec3b(77, 77, 77));
}

TEST(RosConvert, WrongEncodingsAndShortDataAreClearErrors) {
  const std_msgs::Header h = Header(2.0);
  sensor_msgs::Image depth;
  cv_bridge::CvImage(h, "32FC1", cv::Mat(4, 4, CV_32F, cv::Scalar(1.f))).toImageMsg(depth);
  ajar::test::ExpectError([&] { ajar_ros::ImageToBgr(depth, "/camera/image_raw"); }, {"/camera/image_raw", "32FC1", "not a colour"});
  const sensor_msgs::Image colour = ajar_ros::BgrToImage(cv::Mat(4, 4, CV_8UC3, cv::Scalar(1, 2, 3)), h);
  ajar::test::ExpectError([&] { ajar_ros::DepthToMetres(colour, "/depth"); }, {"/depth", "bgr8", "16UC1"});
  sensor_msgs::Image cut = colour;
  cut.data.resize(cut.data.size() / 2);
  ajar::test::ExpectError([&] { ajar_ros::ImageToBgr(cut, "/camera/image_raw"); }, {"/camera/image_raw", "bytes"});
  sensor_msgs::Image empty = colour;
  empty.width = 0;
  ajar::test::ExpectError([&] { ajar_ros::ImageToBgr(empty, "/camera/image_raw"); }, {"empty image"});
}

TEST(RosConvert, DepthRoundTripsAsTheDepthPngFilesDo) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(0.0f, 12.0f);
  cv::Mat d(31, 29, CV_32F);
  for (int r = 0; r < d.rows; ++r)
    for (int c = 0; c < d.cols; ++c) d.at<float>(r, c) = (r * 7 + c) % 9 == 0 ? std::nanf("") : u(rng);
  const fs::path dir = TempDir("ros_depth");
  ajar::SaveDepthPngMm(d, dir / "d.png");
  const cv::Mat from_file = ajar::LoadDepthMetres(dir / "d.png");
  const cv::Mat from_msg = ajar_ros::DepthToMetres(ajar_ros::DepthToImage16(d, Header(1.0)), "/depth");
  ASSERT_EQ(from_msg.type(), CV_32F);
  for (int r = 0; r < d.rows; ++r)
    for (int c = 0; c < d.cols; ++c) {
      const float a = from_file.at<float>(r, c), b = from_msg.at<float>(r, c);
      EXPECT_TRUE((std::isnan(a) && std::isnan(b)) || a == b) << r << "," << c << ": " << a << " vs " << b;
    }
  sensor_msgs::Image f32;
  cv_bridge::CvImage(Header(1.0), "32FC1", from_file).toImageMsg(f32);
  const cv::Mat again = ajar_ros::DepthToMetres(f32, "/depth");
  EXPECT_EQ(cv::countNonZero(again == again), cv::countNonZero(from_file == from_file));  // NaNs kept
}

TEST(RosConvert, PoseMessagesCarryPoseCovarianceStampAndFrame) {
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0, 1);
  for (int i = 0; i < 20; ++i) {
    ajar::PoseWithCovariance p;
    p.frame_id = "head_camera_optical";
    p.position = Eigen::Vector3d(n(rng), n(rng), n(rng));
    p.orientation = Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized();
    Eigen::Matrix<double, 6, 6> a = Eigen::Matrix<double, 6, 6>::NullaryExpr([&] { return n(rng); });
    p.covariance = a * a.transpose();
    const auto m = ajar_ros::PoseMsg(p, Header(3.25, "ignored"));
    EXPECT_EQ(m.header.frame_id, "head_camera_optical");
    EXPECT_DOUBLE_EQ(m.header.stamp.toSec(), 3.25);
    EXPECT_EQ(m.pose.pose.position.y, p.position.y());
    EXPECT_DOUBLE_EQ(m.pose.pose.orientation.w, p.orientation.w());
    EXPECT_DOUBLE_EQ(m.pose.pose.orientation.x, p.orientation.x());
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 6; ++c) EXPECT_EQ(m.pose.covariance[6 * r + c], (*p.covariance)(r, c));
  }
  ajar::PoseWithCovariance unknown;
  const auto m = ajar_ros::PoseMsg(unknown, Header(1.0));
  EXPECT_EQ(m.pose.covariance[0], -1.0);
}

TEST(RosConvert, MarkersClearTheLastFrameAndDrawEachTaskFrame) {
  ajar::FrameResult f;
  ajar::ObjectResult o;
  o.p1 = Eigen::Vector3d(0.1, 0.2, 1.5);
  o.p2 = Eigen::Vector3d(0.2, 0.2, 1.5);
  o.v1 = Eigen::Vector3d(0, 0, -1);
  o.type = "lever";
  o.turn = "clockwise";
  o.status = "measured";
  o.task_frame = ajar::PoseWithCovariance::FromIsometry(Eigen::Isometry3d(Eigen::Translation3d(*o.p1)), "cam");
  ajar::ObjectResult door;
  door.class_name = "door";
  f.objects = std::vector<ajar::ObjectResult>{o, door};
  const auto arr = ajar_ros::MarkersFor(f, Header(1.0, "cam"));
  ASSERT_FALSE(arr.markers.empty());
  EXPECT_EQ(arr.markers[0].action, visualization_msgs::Marker::DELETEALL);
  int arrows = 0, spheres = 0, texts = 0;
  for (const auto& m : arr.markers) {
    if (m.action != visualization_msgs::Marker::ADD) continue;
    arrows += m.type == visualization_msgs::Marker::ARROW;
    spheres += m.type == visualization_msgs::Marker::SPHERE;
    if (m.type == visualization_msgs::Marker::TEXT_VIEW_FACING) {
      ++texts;
      EXPECT_EQ(m.text, "lever clockwise measured");
    }
    EXPECT_EQ(m.header.frame_id, "cam");
  }
  EXPECT_EQ(arrows, 4);  // x y z axes and v1
  EXPECT_EQ(spheres, 2);
  EXPECT_EQ(texts, 1);
  ajar::FrameResult none;
  EXPECT_EQ(ajar_ros::MarkersFor(none, Header(1.0)).markers.size(), 1u);
}

TEST(RosBag, TopicSpecsParseAndRefuseMistakes) {
  const auto t = ajar_ros::BagTopics::Parse(" image=/a/b , depth=/d,camera_info=/i ");
  EXPECT_EQ(t.image, "/a/b");
  EXPECT_EQ(t.depth, "/d");
  EXPECT_EQ(t.camera_info, "/i");
  EXPECT_EQ(ajar_ros::BagTopics::Parse(t.ToString()).ToString(), t.ToString());
  for (const char* bad : {"depth=/d", "image=/a,image=/b", "image=a", "image=/a,colour=/c", "image"}) {
    EXPECT_THROW(ajar_ros::BagTopics::Parse(bad), std::invalid_argument) << bad;
  }
}

TEST(RosBag, WrittenFramesReadBackExactly) {
  std::mt19937 rng(35);
  const ajar::Rig rig = ajar::LoadRig(kSamples / "mixed" / "rig.yaml");
  const fs::path bag = TempDir("ros_bag") / "frames.bag";
  std::vector<ajar::PerceptionFrame> frames;
  {
    ajar_ros::BagWriter w(bag, rig);
    for (int k = 0; k < 5; ++k) {
      ajar::PerceptionFrame f;
      f.left_bgr = cv::Mat(rig.left.height, rig.left.width, CV_8UC3);
      f.right_bgr = cv::Mat(rig.left.height, rig.left.width, CV_8UC3);
      cv::randu(f.left_bgr, 0, 255);
      cv::randu(f.right_bgr, 0, 255);
      f.depth_m = cv::Mat(rig.left.height, rig.left.width, CV_32F, cv::Scalar(1.234f + 0.001f * k));
      ajar::LaserScan s;
      s.angle_min_rad = -1.0;
      s.angle_increment_rad = 0.01;
      s.range_max_m = 30;
      for (int i = 0; i < 200; ++i) s.ranges_m.push_back(i == 7 ? std::nan("") : 0.5 + 0.01 * i);
      f.scan = s;
      w.Write(f, 10.0 + k / 30.0);
      frames.push_back(f);
    }
    EXPECT_THROW(w.Write(frames[0], 10.0), std::invalid_argument);  // not after the last time
    EXPECT_EQ(w.Close(), 5 * 6);
  }
  ajar_ros::BagTopics topics = ajar_ros::BagTopics::Defaults();
  ajar_ros::BagReader r(bag, topics);
  EXPECT_EQ(r.frame_count(), 5);
  const ajar::Rig back = r.RigFromCameraInfo(rig);
  EXPECT_TRUE(back.right_from_left->matrix().isApprox(rig.right_from_left->matrix(), 1e-12));
  EXPECT_EQ(*back.camera_height_m, *rig.camera_height_m);
  for (int k = 0; k < 5; ++k) {
    auto f = r.Next();
    ASSERT_TRUE(f);
    ASSERT_FALSE(f->error) << *f->error;
    EXPECT_EQ(f->index, k);
    EXPECT_NEAR(f->t_s, 10.0 + k / 30.0, 1e-9);
    EXPECT_EQ(f->frame_id, "camera");
    EXPECT_EQ(cv::norm(f->frame.left_bgr, frames[k].left_bgr, cv::NORM_INF), 0);
    EXPECT_EQ(cv::norm(f->frame.right_bgr, frames[k].right_bgr, cv::NORM_INF), 0);
    EXPECT_FLOAT_EQ(f->frame.depth_m.at<float>(10, 10), std::round((1.234f + 0.001f * k) * 1000) / 1000);
    ASSERT_TRUE(f->frame.scan);
    EXPECT_EQ(f->frame.scan->ranges_m.size(), 200u);
    EXPECT_TRUE(std::isnan(f->frame.scan->ranges_m[7]));
    EXPECT_FLOAT_EQ(static_cast<float>(f->frame.scan->ranges_m[8]), static_cast<float>(0.58));
    ASSERT_TRUE(f->camera);
    EXPECT_EQ(f->camera->fx, rig.left.fx);
  }
  EXPECT_FALSE(r.Next());
}

TEST(RosBag, UnsynchronisedAndUnreadableMessagesFailTheirFrameOnly) {
  const fs::path dir = TempDir("ros_bag_sync");
  const fs::path bag = dir / "sync.bag";
  {
    rosbag::Bag b(bag.string(), rosbag::bagmode::Write);
    const cv::Mat img(48, 64, CV_8UC3, cv::Scalar(10, 20, 30));
    const cv::Mat d(48, 64, CV_32F, cv::Scalar(2.0f));
    for (int k = 0; k < 4; ++k) {
      const double t = 5.0 + k * 0.1;
      b.write("/img", ros::Time(t), ajar_ros::BgrToImage(img, Header(t)));
      // Frame 0: depth 4 ms after (matched); frame 1: 30 ms after (no match at 10 ms);
      // frame 2: a bgr8 "depth" (wrong encoding); frame 3: on time.
      const double dt = k == 0 ? 0.004 : k == 1 ? 0.030 : 0.0;
      if (k == 2) b.write("/depth", ros::Time(t), ajar_ros::BgrToImage(img, Header(t)));
      else b.write("/depth", ros::Time(t + dt), ajar_ros::DepthToImage16(d, Header(t + dt)));
    }
  }
  ajar_ros::BagReader r(bag, ajar_ros::BagTopics::Parse("image=/img,depth=/depth"));
  std::vector<std::optional<std::string>> errors;
  while (auto f = r.Next()) errors.push_back(f->error);
  ASSERT_EQ(errors.size(), 4u);
  EXPECT_FALSE(errors[0]);
  ASSERT_TRUE(errors[1]);
  EXPECT_NE(errors[1]->find("no /depth message within 10 ms"), std::string::npos) << *errors[1];
  ASSERT_TRUE(errors[2]);
  EXPECT_NE(errors[2]->find("bgr8"), std::string::npos) << *errors[2];
  EXPECT_FALSE(errors[3]);
  // With a looser tolerance frame 1 matches.
  ajar_ros::BagReaderOptions loose;
  loose.sync_tolerance_s = 0.05;
  ajar_ros::BagReader r2(bag, ajar_ros::BagTopics::Parse("image=/img,depth=/depth"), loose);
  r2.Next();
  EXPECT_FALSE(r2.Next()->error);
}

TEST(RosBag, FramesComeInStampOrderWhateverTheRecordOrder) {
  const fs::path bag = TempDir("ros_bag_order") / "order.bag";
  {
    rosbag::Bag b(bag.string(), rosbag::bagmode::Write);
    for (int k = 0; k < 4; ++k) {
      const double stamp = std::vector<double>{3.0, 1.0, 4.0, 2.0}[k];
      const cv::Mat img(8, 8, CV_8UC3, cv::Scalar(10 * k, 0, 0));
      b.write("/img", ros::Time(10.0 + k), ajar_ros::BgrToImage(img, Header(stamp)));  // recorded in k order
    }
  }
  ajar_ros::BagReader r(bag, ajar_ros::BagTopics::Parse("image=/img"));
  std::vector<double> t;
  std::vector<int> idx;
  while (auto f = r.Next()) {
    ASSERT_FALSE(f->error);
    t.push_back(f->t_s);
    idx.push_back(f->index);
  }
  EXPECT_EQ(t, (std::vector<double>{1.0, 2.0, 3.0, 4.0}));
  EXPECT_EQ(idx, (std::vector<int>{0, 1, 2, 3}));
}

TEST(RosBag, BadBagsAndTopicsAreClearErrors) {
  const fs::path dir = TempDir("ros_bag_bad");
  const fs::path junk = ajar::test::WriteFile(dir / "junk.bag", "#ROSBAG V2.0\nthis is not a bag\n");
  ajar::test::ExpectError([&] { ajar_ros::BagReader(junk, ajar_ros::BagTopics::Parse("image=/a")); }, {"junk.bag", "not a readable ROS 1 bag"});
  ajar::test::ExpectError([&] { ajar_ros::BagReader(dir / "none.bag", ajar_ros::BagTopics::Parse("image=/a")); }, {"none.bag", "no such bag"});
  const fs::path bag = dir / "one.bag";
  {
    ajar_ros::BagWriter w(bag, ajar::LoadRig(kSamples / "mixed" / "rig.yaml"));
    ajar::PerceptionFrame f;
    f.left_bgr = cv::Mat(480, 640, CV_8UC3, cv::Scalar(0));
    w.Write(f, 1.0);
  }
  ajar::test::ExpectError([&] { ajar_ros::BagReader(bag, ajar_ros::BagTopics::Parse("image=/camera/rgb")); },
                                 {"one.bag", "no topic /camera/rgb", "/camera/image_raw (Image)", "/camera/camera_info (CameraInfo)"});
  ajar::test::ExpectError([&] { ajar_ros::BagReader(bag, ajar_ros::BagTopics::Parse("image=/camera/camera_info")); },
                                 {"holds sensor_msgs/CameraInfo, not sensor_msgs/Image"});
  // A bag cut in the middle (a recorder killed): an error naming the file, not a crash.
  std::ifstream in(bag, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  std::ofstream(dir / "cut.bag", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  ajar::test::ExpectError([&] { ajar_ros::BagReader(dir / "cut.bag", ajar_ros::BagTopics::Parse("image=/camera/image_raw")); }, {"cut.bag"});
}

// The ajar tool on a bag made from the mixed sample equals the tool on the sample's files.
TEST(RosCli, BagInputsGiveTheLinesOfTheSameFiles) {
  const fs::path dir = TempDir("ros_cli");
  const fs::path mixed = kSamples / "mixed";
  const std::string bag = (dir / "mixed.bag").string();
  ASSERT_EQ(RunCli("-q bag write " + (mixed / "frames").string() + " --rig " + (mixed / "rig.yaml").string() + " --bag " + bag).code, 0);
  const std::string rig = " --rig " + (mixed / "rig.yaml").string();
  const auto files = RunCli("-q features " + (mixed / "frames").string() + rig + " --sensor depth");
  const auto bagged = RunCli("-q features " + bag + rig + " --sensor depth --topics image=/camera/image_raw,depth=/camera/depth/image_raw");
  ASSERT_EQ(files.code, 0) << files.err;
  ASSERT_EQ(bagged.code, 0) << bagged.err;
  std::vector<nlohmann::json> a, b;
  std::istringstream fa(files.out), fb(bagged.out);
  for (std::string l; std::getline(fa, l);) a.push_back(nlohmann::json::parse(l));
  for (std::string l; std::getline(fb, l);) b.push_back(nlohmann::json::parse(l));
  ASSERT_EQ(a.size(), b.size());
  int frames_with_tf = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(b[k]["frame"], static_cast<int>(k));
    EXPECT_NEAR(b[k]["t_s"].get<double>(), 1.0 + k / 15.0, 1e-9);
    EXPECT_EQ(b[k]["image"], bag);
    EXPECT_EQ(a[k]["objects"], b[k]["objects"]) << k;  // the same numbers, bit for bit
    frames_with_tf += !a[k]["objects"].empty();
  }
  EXPECT_GT(frames_with_tf, 8);
  // detect on the bag equals detect on the files.
  const auto d_files = RunCli("-q detect " + (mixed / "frames").string());
  const auto d_bag = RunCli("-q detect " + bag + " --topics image=/camera/image_raw");
  ASSERT_EQ(d_bag.code, 0) << d_bag.err;
  std::istringstream sa(d_files.out), sb(d_bag.out);
  for (std::string la, lb; std::getline(sa, la) && std::getline(sb, lb);)
    EXPECT_EQ(nlohmann::json::parse(la)["detections"], nlohmann::json::parse(lb)["detections"]);
}

TEST(RosCli, TrackReadsAStereoBagWithTheRigFromCameraInfo) {
  const fs::path dir = TempDir("ros_cli_track");
  const fs::path seq = kSamples / "sequence";
  const std::string bag = (dir / "seq.bag").string();
  ASSERT_EQ(RunCli("-q bag write " + (seq / "frames").string() + " --rig " + (seq / "rig.yaml").string() + " --bag " + bag + " --no-depth").code, 0);
  const auto files = RunCli("-q track " + (seq / "frames").string());
  const auto bagged = RunCli("-q track " + bag + " --topics image=/camera/image_raw,right=/camera/right/image_raw,"
                             "camera_info=/camera/camera_info,right_camera_info=/camera/right/camera_info");
  ASSERT_EQ(bagged.code, 0) << bagged.err;
  std::istringstream sa(files.out), sb(bagged.out);
  int n = 0;
  for (std::string la, lb; std::getline(sa, la) && std::getline(sb, lb); ++n) {
    const auto ja = nlohmann::json::parse(la), jb = nlohmann::json::parse(lb);
    ASSERT_EQ(ja["objects"].size(), jb["objects"].size()) << n;
    for (std::size_t i = 0; i < ja["objects"].size(); ++i) {
      if (ja["objects"][i].contains("task_frame")) {
        EXPECT_EQ(ja["objects"][i]["task_frame"]["position"], jb["objects"][i]["task_frame"]["position"]) << n;
      }
    }
  }
  EXPECT_EQ(n, 24);
}

TEST(RosCli, BadBagsFailTheirLineAndTheBatchGoesOn) {
  const fs::path dir = TempDir("ros_cli_bad");
  ajar::test::WriteFile(dir / "broken.bag", "not a bag at all");
  const fs::path img = kSamples / "mixed" / "frames" / "000000.png";
  const auto r = RunCli("-q detect " + (dir / "broken.bag").string() + " " + img.string() + " --topics image=/camera/image_raw");
  EXPECT_EQ(r.code, 1);
  std::istringstream s(r.out);
  std::vector<nlohmann::json> lines;
  for (std::string l; std::getline(s, l);) lines.push_back(nlohmann::json::parse(l));
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_NE(lines[0]["error"].get<std::string>().find("broken.bag: not a readable ROS 1 bag"), std::string::npos) << lines[0];
  EXPECT_TRUE(lines[1]["error"].is_null());
  const auto no_topics = RunCli("-q detect " + (dir / "broken.bag").string());
  EXPECT_NE(no_topics.out.find("needs --topics image=/topic"), std::string::npos) << no_topics.out;
  const auto bad_spec = RunCli("-q detect " + (dir / "broken.bag").string() + " --topics depth=/d");
  EXPECT_NE(bad_spec.out.find("no image=/topic"), std::string::npos) << bad_spec.out;
}

}  // namespace
