// ajar/1 writer and reader (DESIGN §5).
#include "ajar/core/output.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <random>

#include "test_util.hpp"

namespace ajar {
namespace {

FrameResult Example() {
  FrameResult f;
  f.image = "frames/000001.png";
  f.width = 640;
  f.height = 480;
  f.detections = std::vector<Detection>{{"handle", 0.91, {10, 20, 30, 12}}, {"door", 0.5, {0, 0, 300, 470}}};
  ObjectResult o;
  o.score = 0.93;
  o.box = Box2d{10, 20, 30, 12};
  o.p1_img = Eigen::Vector2d(12.5, 26);
  o.p2_img = Eigen::Vector2d(35, 26);
  o.turn = "clockwise";
  o.p1 = Eigen::Vector3d(0.1, 0.2, 1.3);
  o.v1 = Eigen::Vector3d(0, 0, -1);
  o.source = "depth";
  o.status = "measured";
  PoseWithCovariance tf;
  tf.position = *o.p1;
  tf.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()));
  Eigen::Matrix<double, 6, 6> cov = Eigen::Matrix<double, 6, 6>::Identity() * 1e-4;
  cov(0, 1) = cov(1, 0) = 2e-5;
  tf.covariance = cov;
  o.task_frame = tf;
  o.extra["custom"] = 7;
  f.objects = std::vector<ObjectResult>{o};
  DoorResult d;
  d.hinge_point = Eigen::Vector3d(-0.4, 0, 2);
  d.hinge_direction = Eigen::Vector3d(0, -1, 0);
  d.plane = Eigen::Vector4d(0, 0, -1, 2);
  d.angle_rad = 0.2;
  f.door = d;
  return f;
}

TEST(Output, SchemaFieldNames) {
  const auto j = ToJson(Example());
  EXPECT_EQ(j["schema"], "ajar/1");
  EXPECT_TRUE(j["error"].is_null());
  EXPECT_EQ(j["detections"][0]["class"], "handle");
  EXPECT_EQ(j["detections"][0]["box"].size(), 4u);
  const auto& o = j["objects"][0];
  for (const char* key : {"class", "score", "box", "p1_img", "p2_img", "turn", "p1", "v1", "source", "status", "task_frame"})
    EXPECT_TRUE(o.contains(key)) << key;
  EXPECT_FALSE(o.contains("p2")) << "a field no stage computed is left out";
  EXPECT_EQ(o["task_frame"]["frame_id"], "camera");
  EXPECT_EQ(o["task_frame"]["covariance"].size(), 36u);
  EXPECT_EQ(o["task_frame"]["orientation"].size(), 4u);
  EXPECT_EQ(j["door"]["plane"].size(), 4u);
  EXPECT_EQ(j.begin().key(), "schema") << "schema comes first for people reading the file";
}

TEST(Output, NonFiniteBecomesNull) {
  ObjectResult o;
  o.p1 = Eigen::Vector3d(1, std::nan(""), 2);
  const auto j = ToJson(o);
  EXPECT_TRUE(j["p1"][1].is_null());
  FrameResult f;
  f.image = "x";
  f.error = "x: broken";
  EXPECT_EQ(ToJson(f)["error"], "x: broken");
}

TEST(Output, JsonlRoundTrip) {
  const auto dir = test::TempDir("jsonl");
  {
    JsonlWriter w(dir / "sub" / "out.jsonl");
    w.Write(Example());
    FrameResult bad;
    bad.image = "broken.jpg";
    bad.error = "broken.jpg: cannot decode";
    w.Write(bad);
  }
  const auto frames = ReadJsonl(dir / "sub" / "out.jsonl");
  ASSERT_EQ(frames.size(), 2u);
  const FrameResult& f = frames[0];
  const FrameResult e = Example();
  EXPECT_EQ(f.image, e.image);
  ASSERT_TRUE(f.detections && f.objects && f.door);
  EXPECT_EQ(f.detections->size(), 2u);
  EXPECT_DOUBLE_EQ((*f.detections)[1].box.h, 470);
  const ObjectResult& o = (*f.objects)[0];
  EXPECT_EQ(*o.turn, "clockwise");
  EXPECT_NEAR((*o.p1 - *(*e.objects)[0].p1).norm(), 0.0, 1e-15);
  EXPECT_NEAR(o.task_frame->orientation.angularDistance((*e.objects)[0].task_frame->orientation), 0.0, 1e-12);
  EXPECT_DOUBLE_EQ((*o.task_frame->covariance)(1, 0), 2e-5);
  EXPECT_EQ(o.extra["custom"], 7);
  EXPECT_DOUBLE_EQ(*f.door->angle_rad, 0.2);
  EXPECT_EQ(*frames[1].error, "broken.jpg: cannot decode");
}

// File names that are not UTF-8 keep their bytes (issue 37): written as \udcXX escapes (Python's
// surrogateescape), read back to the same bytes; valid UTF-8 (also the private-use code points
// the escaping uses internally) is unchanged. Seeded random byte strings.
TEST(Output, NonUtf8NamesRoundTripByteForByte) {
  const auto dir = test::TempDir("jsonl_bytes");
  std::mt19937 rng(36);
  std::vector<std::string> names = {"caf\xe9.png", "\xff\xfe", "ok_\xc3\xa9.png", "\xf4\x8f\xbe\x80 pua.png",
                                    "\xed\xa0\x80 surrogate", "back\\slash \\udc80 \"q\".png", "\xc0\xaf overlong"};
  for (int i = 0; i < 200; ++i) {
    std::string s(1 + rng() % 24, '\0');
    for (char& c : s) c = static_cast<char>(1 + rng() % 255);
    names.push_back(s);
  }
  {
    JsonlWriter w(dir / "names.jsonl");
    for (const auto& n : names) {
      FrameResult f;
      f.image = n;
      f.error = n + ": cannot decode";
      w.Write(f);
    }
  }
  std::ifstream in(dir / "names.jsonl", std::ios::binary);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("caf\\udce9.png"), std::string::npos);
  EXPECT_NE(text.find("ok_\xc3\xa9.png"), std::string::npos) << "valid UTF-8 is written as it is";
  EXPECT_EQ(text.find("\xef\xbf\xbd"), std::string::npos) << "no U+FFFD replacement character";
  const auto frames = ReadJsonl(dir / "names.jsonl");
  ASSERT_EQ(frames.size(), names.size());
  for (std::size_t i = 0; i < names.size(); ++i) {
    EXPECT_EQ(frames[i].image, names[i]) << i;
    EXPECT_EQ(*frames[i].error, names[i] + ": cannot decode") << i;
  }
}

TEST(Output, ReaderNamesLineAndField) {
  const auto dir = test::TempDir("jsonl_bad");
  const auto p = test::WriteFile(dir / "bad.jsonl",
                                 "{\"schema\":\"ajar/1\",\"image\":\"a\",\"error\":null}\n"
                                 "{\"schema\":\"ajar/1\",\"image\":\"b\",\"error\":null,\"objects\":[{\"p1\":[1,2]}]}\n");
  try {
    ReadJsonl(p);
    FAIL();
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("bad.jsonl: line 2"), std::string::npos) << m;
    EXPECT_NE(m.find("objects[0].p1"), std::string::npos) << m;
  }
  const auto p2 = test::WriteFile(dir / "schema.jsonl", "{\"schema\":\"ajar/0\",\"image\":\"a\"}\n");
  EXPECT_THROW(ReadJsonl(p2), std::runtime_error);
}

TEST(Output, IoUProperties) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, 100), s(1, 50);
  for (int i = 0; i < 200; ++i) {
    const Box2d a{u(rng), u(rng), s(rng), s(rng)}, b{u(rng), u(rng), s(rng), s(rng)};
    const double iou = IoU(a, b);
    EXPECT_GE(iou, 0.0);
    EXPECT_LE(iou, 1.0);
    EXPECT_DOUBLE_EQ(iou, IoU(b, a));
    EXPECT_NEAR(IoU(a, a), 1.0, 1e-12);
  }
  EXPECT_DOUBLE_EQ(IoU({0, 0, 10, 10}, {5, 0, 10, 10}), 50.0 / 150.0);
}

}  // namespace
}  // namespace ajar
