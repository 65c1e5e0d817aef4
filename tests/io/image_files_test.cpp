// The image readers of ajar::io and the header checks of ajar::core on real files written by OpenCV.
#include "ajar/core/image_io.hpp"
#include "ajar/io/image_files.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <iterator>
#include <opencv2/imgproc.hpp>
#include <opencv2/imgcodecs.hpp>

#include "test_util.hpp"

namespace ajar {
namespace {

TEST(ImageIo, GreyAnd16BitBecomeBgr8) {
  const auto dir = test::TempDir("imgio");
  cv::Mat grey(10, 12, CV_8UC1, cv::Scalar(77));
  cv::imwrite((dir / "g.png").string(), grey);
  const cv::Mat g = LoadImageBgr(dir / "g.png");
  EXPECT_EQ(g.type(), CV_8UC3);
  EXPECT_EQ(g.at<cv::Vec3b>(3, 3)[2], 77);
  cv::Mat w16(4, 4, CV_16UC3, cv::Scalar(65535, 0, 257 * 100));
  cv::imwrite((dir / "w.png").string(), w16);
  const cv::Mat w = LoadImageBgr(dir / "w.png");
  EXPECT_EQ(w.type(), CV_8UC3);
  EXPECT_EQ(w.at<cv::Vec3b>(0, 0)[0], 255);
  EXPECT_EQ(w.at<cv::Vec3b>(0, 0)[2], 100);
  test::WriteFile(dir / "bad.png", "\x89PNG garbage");
  EXPECT_THROW(LoadImageBgr(dir / "bad.png"), std::runtime_error);
}

TEST(ImageIo, DepthPngMillimetresAndFloatMetres) {
  const auto dir = test::TempDir("depth");
  cv::Mat mm(3, 4, CV_16UC1, cv::Scalar(1500));
  mm.at<std::uint16_t>(1, 2) = 0;
  cv::imwrite((dir / "d_depth.png").string(), mm);
  const cv::Mat d = LoadDepthMetres(dir / "d_depth.png");
  ASSERT_EQ(d.type(), CV_32FC1);
  EXPECT_FLOAT_EQ(d.at<float>(0, 0), 1.5f);
  EXPECT_TRUE(std::isnan(d.at<float>(1, 2)));

  cv::Mat m(3, 4, CV_32FC1, cv::Scalar(2.25f));
  m.at<float>(0, 1) = std::nanf("");
  m.at<float>(0, 2) = -1.0f;
  ASSERT_TRUE(cv::imwrite((dir / "f_depth.tiff").string(), m));
  const cv::Mat f = LoadDepthMetres(dir / "f_depth.tiff");
  EXPECT_FLOAT_EQ(f.at<float>(2, 3), 2.25f);
  EXPECT_TRUE(std::isnan(f.at<float>(0, 1)));
  EXPECT_TRUE(std::isnan(f.at<float>(0, 2)));

  SaveDepthPngMm(f, dir / "rt_depth.png");
  const cv::Mat rt = LoadDepthMetres(dir / "rt_depth.png");
  EXPECT_FLOAT_EQ(rt.at<float>(2, 3), 2.25f);
  EXPECT_TRUE(std::isnan(rt.at<float>(0, 1)));

  cv::Mat eight(3, 4, CV_8UC1, cv::Scalar(5));
  cv::imwrite((dir / "e_depth.png").string(), eight);
  try {
    LoadDepthMetres(dir / "e_depth.png");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("8-bit"), std::string::npos) << e.what();
  }
}

namespace {
std::string FileBytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}
void ExpectErrorWith(const std::function<void()>& f, const std::vector<std::string>& parts) {
  try {
    f();
    ADD_FAILURE() << "expected an error containing " << parts.front();
  } catch (const std::runtime_error& e) {
    for (const auto& p : parts) EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
  }
}
}  // namespace

// A JPEG cut short (700 bytes, half the file) was decoded with a grey remainder and no error
// (issue 37); now it is an error naming the file. The whole file, and one with bytes after its end
// marker, still load.
TEST(ImageIo, TruncatedJpegIsAnErrorAndACompleteOneLoads) {
  const auto dir = test::TempDir("imgio_jpeg");
  cv::Mat img(240, 320, CV_8UC3);
  cv::randu(img, cv::Scalar::all(0), cv::Scalar::all(255));
  cv::GaussianBlur(img, img, cv::Size(5, 5), 0);
  ASSERT_TRUE(cv::imwrite((dir / "full.jpg").string(), img));
  const std::string bytes = FileBytes(dir / "full.jpg");
  ASSERT_GT(bytes.size(), 2000u);
  EXPECT_EQ(LoadImageBgr(dir / "full.jpg").size(), img.size());
  test::WriteFile(dir / "trailing.jpg", bytes + std::string(100, '\0'));
  EXPECT_EQ(LoadImageBgr(dir / "trailing.jpg").size(), img.size());
  for (const std::size_t n : {std::size_t{700}, bytes.size() / 2, bytes.size() - 2}) {
    const auto p = test::WriteFile(dir / ("cut" + std::to_string(n) + ".jpg"), bytes.substr(0, n));
    ExpectErrorWith([&] { LoadImageBgr(p); }, {p.string(), "truncated JPEG"});
  }
  EXPECT_TRUE(JpegIsComplete({0x89, 'P', 'N', 'G'}));  // not a JPEG: not judged
}

// A decompression bomb (issue 36/37): a small PNG whose header declares 20000 x 20000 pixels took
// 1.3 GB; now it is refused from the header, before decoding. The limit is an argument (and
// $AJAR_MAX_IMAGE_PIXELS); the header reader knows PNG, JPEG and BMP.
TEST(ImageIo, ImagesAboveThePixelLimitAreRefusedFromTheirHeader) {
  const auto dir = test::TempDir("imgio_bomb");
  cv::Mat img(300, 400, CV_8UC3, cv::Scalar(10, 20, 30));
  for (const char* ext : {".png", ".jpg", ".bmp"}) {
    const auto p = dir / (std::string("img") + ext);
    ASSERT_TRUE(cv::imwrite(p.string(), img));
    std::ifstream in(p, std::ios::binary);
    const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const auto wh = ImageHeaderSize(bytes);
    ASSERT_TRUE(wh) << ext;
    EXPECT_EQ(wh->first, 400) << ext;
    EXPECT_EQ(wh->second, 300) << ext;
    EXPECT_EQ(LoadImageBgr(p).size(), img.size()) << ext;
    ExpectErrorWith([&] { LoadImageBgr(p, 400 * 300 - 1); }, {p.string(), "above the limit of 119999 pixels"});
  }
  // A real 16 x 16 PNG with its IHDR rewritten to 20000 x 20000 (CRC left stale: refused before decoding).
  ASSERT_TRUE(cv::imwrite((dir / "small.png").string(), cv::Mat(16, 16, CV_8UC1, cv::Scalar(0))));
  std::string png = FileBytes(dir / "small.png");
  for (int k : {16, 20}) png[k] = 0, png[k + 1] = 0, png[k + 2] = static_cast<char>(0x4E), png[k + 3] = static_cast<char>(0x20);
  const auto bomb = test::WriteFile(dir / "bomb.png", png);
  ExpectErrorWith([&] { LoadImageBgr(bomb); }, {bomb.string(), "20000x20000", "AJAR_MAX_IMAGE_PIXELS"});
  EXPECT_FALSE(ImageHeaderSize({'G', 'I', 'F', '8'}));
}

// Depth that OpenCV reads but that is no depth (issue 37): a 16-bit RGB PNG was averaged into grey;
// 65535 mm everywhere became a handle at 65.5 m.
TEST(ImageIo, ColourDepthIsAnErrorAndOutOfRangeDepthIsInvalid) {
  const auto dir = test::TempDir("imgio_depth_bad");
  ASSERT_TRUE(cv::imwrite((dir / "rgb16.png").string(), cv::Mat(8, 8, CV_16UC3, cv::Scalar(1000, 1000, 1000))));
  ExpectErrorWith([&] { LoadDepthMetres(dir / "rgb16.png"); }, {"rgb16.png", "single-channel", "3 channels"});
  cv::Mat mm(4, 4, CV_16UC1, cv::Scalar(65535));
  mm.at<std::uint16_t>(1, 1) = 1500;
  mm.at<std::uint16_t>(2, 2) = 19999;
  ASSERT_TRUE(cv::imwrite((dir / "sat.png").string(), mm));
  const cv::Mat d = LoadDepthMetres(dir / "sat.png");
  EXPECT_FLOAT_EQ(d.at<float>(1, 1), 1.5f);
  EXPECT_FLOAT_EQ(d.at<float>(2, 2), 19.999f);
  EXPECT_TRUE(std::isnan(d.at<float>(0, 0)));  // 65.535 m: beyond DepthLimits::max_m
  const cv::Mat near = LoadDepthMetres(dir / "sat.png", DepthLimits{0.0, 5.0});
  EXPECT_TRUE(std::isnan(near.at<float>(2, 2)));
  EXPECT_FLOAT_EQ(near.at<float>(1, 1), 1.5f);
  EXPECT_THROW(LoadDepthMetres(dir / "sat.png", DepthLimits{2.0, 1.0}), std::invalid_argument);
}

TEST(ImageIo, RequireImageSizeNamesBothSizes) {
  const cv::Mat img(24, 32, CV_8UC3);
  EXPECT_NO_THROW(RequireImageSize(img, 32, 24, "x", "y"));
  try {
    RequireImageSize(img, 640, 480, "a.png: depth image", "the colour image", "registered");
    ADD_FAILURE() << "a 32x24 image is not 640x480";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "a.png: depth image is 32x24 but the colour image is 640x480 (registered)");
  }
}

}  // namespace
}  // namespace ajar
