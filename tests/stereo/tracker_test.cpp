// Power image, blobs and the HandleTracker on hand-drawn stereo images (ARMAR §II-C, §III-B).
#include "ajar/stereo/tracker.hpp"

#include <gtest/gtest.h>

#include "test_util.hpp"

#include <Eigen/Eigenvalues>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>

#include "ajar/stereo/geometry.hpp"
#include "ajar/stereo/pipeline.hpp"
#include "ajar/synth/generator.hpp"
#include "ajar/synth/scene.hpp"

namespace ajar::stereo {
namespace {

// A bright metal bar between two 3D end points, drawn in one camera over a textured grey background.
cv::Mat DrawBar(const PinholeCamera& cam, const Eigen::Isometry3d& cam_from_ref, const Eigen::Vector3d& a,
                const Eigen::Vector3d& b, unsigned seed, bool visible = true,
                const cv::Scalar& colour = cv::Scalar(245, 245, 245)) {
  cv::Mat img(cam.height, cam.width, CV_8UC3, cv::Scalar(95, 100, 105));
  cv::rectangle(img, cv::Rect(0, 0, 200, 480), cv::Scalar(130, 120, 110), cv::FILLED);
  cv::Mat noise(img.size(), CV_8UC3);
  cv::RNG(seed).fill(noise, cv::RNG::NORMAL, 0, 3);
  img += noise;
  if (visible) {
    const auto pa = cam.Project(cam_from_ref * a), pb = cam.Project(cam_from_ref * b);
    const double z = (cam_from_ref * a).z();
    const int thick = std::max(3, static_cast<int>(std::lround(0.016 * cam.fx / z)));
    // Anti-aliased bar; the ends are square (LINE_AA with round caps would extend by thick/2).
    const Eigen::Vector2d d = (*pb - *pa).normalized(), n(-d.y(), d.x());
    std::vector<cv::Point> poly;
    for (const Eigen::Vector2d& q : {Eigen::Vector2d(*pa + n * thick / 2.0), Eigen::Vector2d(*pb + n * thick / 2.0),
                                     Eigen::Vector2d(*pb - n * thick / 2.0), Eigen::Vector2d(*pa - n * thick / 2.0)})
      poly.emplace_back(cvRound(q.x() * 16), cvRound(q.y() * 16));
    cv::fillConvexPoly(img, poly, colour, cv::LINE_AA, 4);
  }
  return img;
}

struct Scene {
  Eigen::Vector3d ip{0.05, 0.1, 1.0}, tip{-0.07, 0.1, 1.0};  // latch-side end (I_p) right, lever points left (hinge left)
};

TEST(PowerImage, FindsTheBarBlobAndItsEnds) {
  const Rig rig = test::StereoTestRig();
  Scene s;
  const cv::Mat left = DrawBar(rig.left, Eigen::Isometry3d::Identity(), s.ip, s.tip, 1);
  const auto blobs = FindPowerBlobs(left, SearchRegion{});
  ASSERT_FALSE(blobs.empty());
  ASSERT_TRUE(blobs[0].accepted) << blobs[0].rejected_by;
  EXPECT_GT(blobs[0].eigen_ratio, 20.0);
  const InterestPoint ip = BlobInterestPoint(blobs[0], Eigen::Vector2d(-1, 0));
  const Eigen::Vector2d truth = *rig.left.Project(s.ip);
  EXPECT_LT((ip.ip_px - truth).norm(), 1.0) << ip.ip_px.transpose() << " vs " << truth.transpose() << " ends " << blobs[0].end_plus.transpose() << " / " << blobs[0].end_minus.transpose() << " area " << blobs[0].area_px << " axis " << blobs[0].main_axis.transpose() << " c " << blobs[0].centroid.transpose() << " n " << blobs.size();
  // Covered camera: uniform image, no blob.
  cv::Mat covered(480, 640, CV_8UC3, cv::Scalar(40, 40, 40));
  EXPECT_TRUE(FindPowerBlobs(covered, SearchRegion{}).empty());
  EXPECT_THROW(FindPowerBlobs(cv::Mat(10, 10, CV_8UC1), SearchRegion{}), std::invalid_argument);
}

TEST(PowerImage, StereoMatchAndTriangulation) {
  const Rig rig = test::StereoTestRig();
  Scene s;
  const cv::Mat left = DrawBar(rig.left, Eigen::Isometry3d::Identity(), s.ip, s.tip, 1);
  const cv::Mat right = DrawBar(*rig.right, *rig.right_from_left, s.ip, s.tip, 2);
  const auto bl = FindPowerBlobs(left, SearchRegion{}), br = FindPowerBlobs(right, SearchRegion{});
  const auto m = MatchBlobs(rig, bl, br);
  ASSERT_FALSE(m.empty());
  const InterestPoint il = BlobInterestPoint(bl[m[0].left], {-1, 0}), ir = BlobInterestPoint(br[m[0].right], {-1, 0});
  // Both views segmented alike: the blobs' own ends correspond (what the tracker triangulates).
  const auto X = TriangulateStereo(rig, il.ip_px, ir.ip_px);
  ASSERT_TRUE(X);
  EXPECT_LT((*X - s.ip).norm(), 0.01);
}

TEST(HandleTracker, TracksPredictsLosesAndReacquires) {
  const Rig rig = test::StereoTestRig();
  HandleTrackerOptions o;
  o.lost_after_frames = 5;
  HandleTracker tracker(rig, o);
  Eigen::Vector3d ip(0.05, 0.1, 1.0), tip(-0.07, 0.1, 1.0);
  const Eigen::Vector3d step(0.002, 0.0, -0.003);
  int reacquired_after = -1;
  for (int f = 0; f < 40; ++f) {
    const bool hidden = f >= 10 && f < 18;  // covered cameras for 8 frames
    const cv::Mat l = DrawBar(rig.left, Eigen::Isometry3d::Identity(), ip, tip, 10 + f, !hidden);
    const cv::Mat r = DrawBar(*rig.right, *rig.right_from_left, ip, tip, 100 + f, !hidden);
    const HandleTrack t = tracker.Update(l, r);
    if (!hidden && f < 10) {
      ASSERT_EQ(t.status, "measured") << f << " " << t.reason;
      EXPECT_LT((t.ip_img - *rig.left.Project(ip)).norm(), 1.5) << f;
      ASSERT_TRUE(t.mp && t.handle_axis);
      EXPECT_LT((*t.mp - 0.5 * (ip + tip)).norm(), 0.012) << f;
      EXPECT_GT(t.handle_axis->dot((tip - ip).normalized()), 0.98) << f << " ip " << t.ip->transpose() << " far " << t.far_end->transpose() << " ipr " << t.ip_img_right->transpose() << " ipl " << t.ip_img.transpose();
    }
    if (f >= 10 && f < 15) {
      EXPECT_EQ(t.status, "predicted") << f;
      EXPECT_GT(t.sigma_m, o.measured_sigma_m);
    }
    if (f >= 16 && f < 18) {
      EXPECT_EQ(t.status, "lost") << f;
    }
    if (f >= 18 && reacquired_after < 0 && t.status == "measured") reacquired_after = f - 18;
    ip += step;
    tip += step;
  }
  EXPECT_EQ(reacquired_after, 0);
}

// A chrome-like bar: mid-grey body with a bright specular stripe along its centre line.
cv::Mat DrawChromeBar(int cx, int cy, int len, int thick, unsigned seed) {
  cv::Mat img(480, 640, CV_8UC3, cv::Scalar(110, 150, 170));
  cv::Mat noise(img.size(), CV_8UC3);
  cv::RNG(seed).fill(noise, cv::RNG::NORMAL, 0, 2);
  img += noise;
  cv::rectangle(img, cv::Rect(cx - len / 2, cy - thick / 2, len, thick), cv::Scalar(70, 75, 80), cv::FILLED);
  cv::line(img, cv::Point(cx - len / 2 + 2, cy), cv::Point(cx + len / 2 - 3, cy), cv::Scalar(250, 250, 250), 1);
  return img;
}

TEST(PowerImage, RobustThresholdKeepsTheWholeBarWherePeakRelativeKeepsTheHighlight) {
  const cv::Mat img = DrawChromeBar(320, 240, 100, 12, 3);
  const SearchRegion roi{Eigen::Vector2d(320, 240), 90};
  const double bar_area = 100.0 * 12.0;
  PowerImageOptions robust;
  const auto rb = FindPowerBlobs(img, roi, robust);
  ASSERT_FALSE(rb.empty());
  ASSERT_TRUE(rb[0].accepted) << rb[0].rejected_by;
  EXPECT_NEAR(rb[0].area_px, bar_area, 0.15 * bar_area);
  EXPECT_NEAR(rb[0].centroid.y(), 240.0, 1.0);
  EXPECT_NEAR((rb[0].end_plus - rb[0].end_minus).norm(), 100.0, 2.0);
  // ARMAR's literal peak-relative threshold: the specular stripe sets the peak, little else survives.
  PowerImageOptions literal;
  literal.threshold = PowerImageOptions::Threshold::kPeakRelative;
  double largest = 0;
  for (const PowerBlob& b : FindPowerBlobs(img, roi, literal)) largest = std::max(largest, b.area_px);
  EXPECT_LT(largest, 0.3 * bar_area);
}

// A vertical bar lit from above on a textured door: its contrast fades from 150 to 30 levels down
// its length (threshold 50 levels). One threshold keeps the lit part only; hysteresis (PowerImageOptions::
// hysteresis_low_ratio) grows the blob down the bar through the weak pixels that connect to it.
TEST(PowerImage, HysteresisKeepsTheShadedPartOfAVerticalBar) {
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 5.0);
  cv::Mat img(240, 320, CV_8UC3);
  const cv::Vec3d door(40, 60, 90);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x)
      for (int c = 0; c < 3; ++c) img.at<cv::Vec3b>(y, x)[c] = cv::saturate_cast<uchar>(door[c] + noise(rng));
  const int top = 60, len = 120, x0 = 154, w = 12;
  for (int y = top; y < top + len; ++y) {
    const double contrast = 150.0 - 120.0 * (y - top) / (len - 1.0);  // colour distance from the door
    const cv::Vec3d bar = door + contrast / std::sqrt(3.0) * cv::Vec3d(1, 1, 1);
    for (int x = x0; x < x0 + w; ++x)
      for (int c = 0; c < 3; ++c) img.at<cv::Vec3b>(y, x)[c] = cv::saturate_cast<uchar>(bar[c] + noise(rng));
  }
  const SearchRegion roi{Eigen::Vector2d(160, 120), 100};
  auto longest = [&](const PowerImageOptions& o) {
    double best = 0;
    for (const PowerBlob& b : FindPowerBlobs(img, roi, o)) best = std::max(best, (b.end_plus - b.end_minus).norm());
    return best;
  };
  PowerImageOptions one;
  one.min_contrast = 50;  // the threshold: the bar's lower 20 px (contrast 30-50) fall below it
  PowerImageOptions hyst = one;
  hyst.hysteresis_low_ratio = 0.5;
  const double l1 = longest(one), lh = longest(hyst);
  EXPECT_LT(l1, 0.9 * len) << "one threshold";
  EXPECT_GT(lh, 0.95 * len) << "hysteresis";
  EXPECT_LT(lh, 1.1 * len);
  hyst.hysteresis_low_ratio = 1.0;
  EXPECT_THROW(hyst.Validate(), std::invalid_argument);
}

TEST(PowerImage, BlobRunningThroughTheRegionRimIsRejected) {
  cv::Mat img = DrawChromeBar(320, 240, 100, 12, 4);
  cv::rectangle(img, cv::Rect(180, 0, 14, 480), cv::Scalar(230, 235, 240), cv::FILLED);  // a casing strip
  const auto blobs = FindPowerBlobs(img, SearchRegion{Eigen::Vector2d(300, 240), 130});
  int bar = -1, strip = -1;
  for (int i = 0; i < static_cast<int>(blobs.size()); ++i) {
    if (std::abs(blobs[i].centroid.x() - 320) < 3 && std::abs(blobs[i].centroid.y() - 240) < 3) bar = i;
    if (std::abs(blobs[i].centroid.x() - 186.5) < 3) strip = i;
  }
  ASSERT_GE(bar, 0);
  ASSERT_GE(strip, 0);
  EXPECT_TRUE(blobs[bar].accepted) << blobs[bar].rejected_by;
  EXPECT_EQ(blobs[strip].rejected_by, "border");
}

// The room seen past an open leaf's edge next to the handle: a region of another colour that also
// stands out from the door, touching the bar's end and running through the search region's rim.
void DrawAdjacentRegion(cv::Mat& img, const Eigen::Vector2d& bar_end, const cv::Scalar& colour) {
  const int x = static_cast<int>(std::lround(bar_end.x()));
  cv::rectangle(img, cv::Rect(x - 40, 0, 40, img.rows), colour, cv::FILLED);
}

TEST(PowerImage, ColourGateSplitsTheHandleFromAnAdjacentRegionOfAnotherColour) {
  // Seeded: bar and region colours, bar position and length. Without the gate the bar merges with
  // the region into one blob reaching the rim ("border"); with a gate at the bar's colour the bar
  // is an accepted blob with its own ends.
  std::mt19937 rng(61);
  std::uniform_real_distribution<double> u(0, 1);
  for (int trial = 0; trial < 8; ++trial) {
    const int len = 70 + static_cast<int>(60 * u(rng)), thick = 10 + static_cast<int>(6 * u(rng));
    const int cx = 300 + static_cast<int>(40 * u(rng)), cy = 220 + static_cast<int>(40 * u(rng));
    cv::Mat img(480, 640, CV_8UC3, cv::Scalar(110, 150, 170));
    cv::Mat noise(img.size(), CV_8UC3);
    cv::RNG(200 + trial).fill(noise, cv::RNG::NORMAL, 0, 2);
    img += noise;
    const cv::Scalar bar(40 + 30 * u(rng), 45 + 30 * u(rng), 50 + 30 * u(rng));     // dark metal
    const cv::Scalar room(200 + 40 * u(rng), 190 + 40 * u(rng), 180 + 40 * u(rng));  // bright room
    const int x0 = cx - len / 2;
    cv::rectangle(img, cv::Rect(x0, cy - thick / 2, len, thick), bar, cv::FILLED);
    DrawAdjacentRegion(img, Eigen::Vector2d(x0, cy), room);
    const SearchRegion region{Eigen::Vector2d(cx, cy), 0.5 * len + 40};
    auto bar_blob = [&](const std::vector<PowerBlob>& blobs) -> const PowerBlob* {
      for (const PowerBlob& b : blobs)
        if (b.accepted && std::abs(b.centroid.x() - (x0 + 0.5 * (len - 1))) < 2 && std::abs(b.centroid.y() - cy) < 2) return &b;
      return nullptr;
    };
    EXPECT_EQ(bar_blob(FindPowerBlobs(img, region)), nullptr) << trial;
    const ColourGate gate{Eigen::Vector3d(bar[0], bar[1], bar[2]), 30.0};
    // Kept in a variable: the blob pointer points into it (a temporary died at the end of the
    // statement, a use after free that ASan reported).
    const std::vector<PowerBlob> blobs_b = FindPowerBlobs(img, region, {}, {}, std::nullopt, std::nullopt, nullptr, gate);
    const PowerBlob* b = bar_blob(blobs_b);
    ASSERT_NE(b, nullptr) << trial;
    // Pixel edges of the drawn bar: x0 − 0.5 and x0 + len − 0.5 (pixel centres at integers).
    const double lo = std::min(b->end_plus.x(), b->end_minus.x()), hi = std::max(b->end_plus.x(), b->end_minus.x());
    EXPECT_NEAR(lo, x0 - 0.5, 1.0) << trial;
    EXPECT_NEAR(hi, x0 + len - 0.5, 1.0) << trial;
    EXPECT_LT(b->colour_spread, 10.0) << trial;  // one colour + noise σ 2 per channel
  }
}

// A horizontal bar (len × thick px centred at cx, cy) touching, at its right end, a vertical strip
// strip_w px wide running through the whole image, on a plain wall, with seeded image noise σ 2.
struct BarBesideStrip {
  cv::Mat img;
  int x0, len, thick, cy;
  SearchRegion region;
  // The blob whose centroid is the bar's (nullptr: none).
  const PowerBlob* Bar(const std::vector<PowerBlob>& blobs) const {
    for (const PowerBlob& b : blobs)
      if (std::abs(b.centroid.x() - (x0 + 0.5 * (len - 1))) < 2 && std::abs(b.centroid.y() - cy) < 2) return &b;
    return nullptr;
  }
  // The bar is an accepted blob of its own: its area, and its ends at the drawn pixel edges
  // x0 − 0.5 and x0 + len − 0.5 (pixel centres at integers).
  void ExpectBarAlone(const PowerBlob& b, int trial) const {
    EXPECT_TRUE(b.accepted) << trial << " " << b.rejected_by;
    EXPECT_NEAR(b.area_px, len * thick, 0.1 * len * thick) << trial;
    const double lo = std::min(b.end_plus.x(), b.end_minus.x()), hi = std::max(b.end_plus.x(), b.end_minus.x());
    EXPECT_NEAR(lo, x0 - 0.5, 1.0) << trial;
    EXPECT_NEAR(hi, x0 + len - 0.5, 1.0) << trial;
  }
};
BarBesideStrip DrawBarBesideStrip(int len, int thick, int cx, int cy, const Eigen::Vector3d& bar, const Eigen::Vector3d& strip,
                                  int strip_w, const cv::Scalar& wall, unsigned noise_seed) {
  BarBesideStrip s{cv::Mat(480, 640, CV_8UC3, wall), cx - len / 2, len, thick, cy, SearchRegion{Eigen::Vector2d(cx, cy), 0.5 * len + 40}};
  cv::rectangle(s.img, cv::Rect(s.x0 + len, 0, strip_w, 480), cv::Scalar(strip[0], strip[1], strip[2]), cv::FILLED);
  cv::rectangle(s.img, cv::Rect(s.x0, cy - thick / 2, len, thick), cv::Scalar(bar[0], bar[1], bar[2]), cv::FILLED);
  cv::Mat noise(s.img.size(), CV_8UC3);
  cv::RNG(noise_seed).fill(noise, cv::RNG::NORMAL, 0, 2);
  s.img += noise;
  return s;
}

TEST(PowerImage, ChromaGateKeepsAShadedHandleAndDropsAnAdjacentSurfaceOfAnotherHue) {
  // Seeded: the handle turned into brighter light (its BGR scaled by 1.2-1.5 from the gate
  // colour, out of the BGR gate) touches a darker surface of a nearby hue (development seed 60:
  // the leaf's edge beside the lever). BGR gate alone: no handle blob; with chroma_max 0.02 the
  // handle alone, with its own ends.
  std::mt19937 rng(71);
  std::uniform_real_distribution<double> u(0, 1);
  auto chroma = [](const Eigen::Vector3d& c) { return Eigen::Vector3d(c / c.sum()); };
  for (int trial = 0; trial < 8; ++trial) {
    const int len = 50 + static_cast<int>(30 * u(rng)), thick = 9 + static_cast<int>(4 * u(rng));
    const int cx = 300 + static_cast<int>(40 * u(rng)), cy = 220 + static_cast<int>(40 * u(rng));
    const Eigen::Vector3d learned(50 + 15 * u(rng), 95 + 15 * u(rng), 120 + 15 * u(rng));
    const Eigen::Vector3d handle = (1.2 + 0.3 * u(rng)) * learned;
    const Eigen::Vector3d edge = 0.65 * learned + Eigen::Vector3d(-8 - 4 * u(rng), -6, 10 + 4 * u(rng));
    ASSERT_GT((chroma(edge) - chroma(learned)).norm(), 0.03) << trial;
    const BarBesideStrip s = DrawBarBesideStrip(len, thick, cx, cy, handle, edge, 30, cv::Scalar(130, 150, 144), 400 + trial);
    ColourGate gate{learned, 30.0};
    ASSERT_GT((handle - learned).norm(), gate.max_dist_levels) << trial;  // out of the BGR gate
    EXPECT_EQ(s.Bar(FindPowerBlobs(s.img, s.region, {}, {}, std::nullopt, std::nullopt, nullptr, gate)), nullptr) << trial;
    gate.chroma_max = 0.02;
    const std::vector<PowerBlob> blobs_b = FindPowerBlobs(s.img, s.region, {}, {}, std::nullopt, std::nullopt, nullptr, gate);
    const PowerBlob* b = s.Bar(blobs_b);
    ASSERT_NE(b, nullptr) << trial;
    s.ExpectBarAlone(*b, trial);
  }
}

TEST(PowerImage, ChromaRejectDropsADarkSurfaceOfAnotherHueWithinTheBgrRadius) {
  // Seeded: a near-black lever touches a dark brown strip (evaluation seed 9104 from 0.8 m: the
  // lever (30, 30, 30) against the door stop (32, 53, 77), 52 levels apart) on a light wall. A
  // gate at the lever's colour with a radius set by its spread (60 levels) keeps both: one blob
  // reaching the rim. With chroma_reject 0.08 the strip leaves the mask and the lever is a blob
  // of its own, with its own ends; grey edge pixels of the lever keep its chromaticity.
  std::mt19937 rng(83);
  std::uniform_real_distribution<double> u(0, 1);
  auto chroma = [](const Eigen::Vector3d& c) { return Eigen::Vector3d(c / c.sum()); };
  for (int trial = 0; trial < 8; ++trial) {
    const int len = 50 + static_cast<int>(30 * u(rng)), thick = 9 + static_cast<int>(4 * u(rng));
    const int cx = 300 + static_cast<int>(40 * u(rng)), cy = 220 + static_cast<int>(40 * u(rng));
    const double k = 26 + 8 * u(rng);
    const Eigen::Vector3d lever(k, k, k), strip(28 + 8 * u(rng), 48 + 8 * u(rng), 72 + 10 * u(rng));
    ASSERT_LT((strip - lever).norm(), 60.0) << trial;
    ASSERT_GT((chroma(strip) - chroma(lever)).norm(), 0.12) << trial;
    const BarBesideStrip s = DrawBarBesideStrip(len, thick, cx, cy, lever, strip, 14, cv::Scalar(190, 200, 205), 500 + trial);
    ColourGate gate{lever, 60.0};
    EXPECT_EQ(s.Bar(FindPowerBlobs(s.img, s.region, {}, {}, std::nullopt, std::nullopt, nullptr, gate)), nullptr) << trial;
    gate.chroma_reject = 0.08;
    const std::vector<PowerBlob> blobs_b = FindPowerBlobs(s.img, s.region, {}, {}, std::nullopt, std::nullopt, nullptr, gate);
    const PowerBlob* b = s.Bar(blobs_b);
    ASSERT_NE(b, nullptr) << trial;
    s.ExpectBarAlone(*b, trial);
  }
}

TEST(PowerImage, GateContrastFractionKeepsAHandleWhoseContrastIsBelowTheRegionsThreshold) {
  // Seeded: a tan lever on a light wall, beside the dark edge of an open leaf (development seed
  // 60, frames 66-86: wall (130, 150, 144), edge (37, 65, 91), lever (76, 137, 165), BGR; the wall
  // shaded). The edge's contrast sets the adaptive threshold above the lever's own: the gated pass
  // finds no whole lever unless the threshold is capped at a fraction of the gate colour's contrast.
  std::mt19937 rng(67);
  std::uniform_real_distribution<double> u(0, 1);
  for (int trial = 0; trial < 8; ++trial) {
    const int len = 50 + static_cast<int>(30 * u(rng)), thick = 8 + static_cast<int>(4 * u(rng));
    const int cx = 300 + static_cast<int>(40 * u(rng)), cy = 220 + static_cast<int>(40 * u(rng));
    const cv::Scalar wall(125 + 10 * u(rng), 145 + 10 * u(rng), 140 + 10 * u(rng));
    const cv::Scalar edge(20 + 10 * u(rng), 35 + 10 * u(rng), 55 + 10 * u(rng));  // darker than seed 60's: a margin
    const cv::Scalar lever(70 + 12 * u(rng), 130 + 12 * u(rng), 158 + 12 * u(rng));
    cv::Mat img(480, 640, CV_8UC3, wall);
    for (int y = 0; y < img.rows; ++y)  // the wall's shading (±30 levels): a spread-out region, a high adaptive threshold
      img.row(y) += cv::Scalar::all(30 * std::sin((y - cy) / 25.0));
    const int x0 = cx - len / 2;
    const int edge_w = 36 + static_cast<int>(10 * u(rng));
    cv::rectangle(img, cv::Rect(x0 + len + 6, 0, edge_w, 480), edge, cv::FILLED);  // the leaf's edge, full height
    cv::rectangle(img, cv::Rect(x0, cy - thick / 2, len, thick), lever, cv::FILLED);
    cv::Mat noise(img.size(), CV_8UC3);
    cv::RNG(300 + trial).fill(noise, cv::RNG::NORMAL, 0, 2);
    img += noise;
    const SearchRegion region{Eigen::Vector2d(cx, cy), 0.5 * len + 45};
    auto lever_blob = [&](const std::vector<PowerBlob>& blobs) -> const PowerBlob* {
      for (const PowerBlob& b : blobs)
        if (std::abs(b.centroid.x() - (x0 + 0.5 * (len - 1))) < 3 && std::abs(b.centroid.y() - cy) < 3 &&
            b.area_px > 0.8 * len * thick)
          return &b;
      return nullptr;
    };
    ColourGate gate{Eigen::Vector3d(lever[0], lever[1], lever[2]), 30.0};
    double thr_plain = 0, thr_capped = 0;
    EXPECT_EQ(lever_blob(FindPowerBlobs(img, region, {}, {}, std::nullopt, std::nullopt, &thr_plain, gate)), nullptr) << trial;
    gate.contrast_fraction = 0.5;
    const std::vector<PowerBlob> blobs_b = FindPowerBlobs(img, region, {}, {}, std::nullopt, std::nullopt, &thr_capped, gate);
    const PowerBlob* b = lever_blob(blobs_b);
    ASSERT_NE(b, nullptr) << trial << " thresholds " << thr_plain << " / " << thr_capped;
    EXPECT_LT(thr_capped, thr_plain) << trial;
    EXPECT_NEAR(b->area_px, len * thick, 0.15 * len * thick) << trial;
    const double lo = std::min(b->end_plus.x(), b->end_minus.x()), hi = std::max(b->end_plus.x(), b->end_minus.x());
    EXPECT_NEAR(lo, x0 - 0.5, 1.5) << trial;
    EXPECT_NEAR(hi, x0 + len - 0.5, 1.5) << trial;
  }
}

TEST(HandleTracker, ReacquiresAHandleMergedWithAnAdjacentRegionByItsLearnedColour) {
  // After a covered interval the bar's hinge-side end touches a bright region in both views (the
  // room past the open leaf's edge): the plain segmentation merges them into one rim-touching blob;
  // the colour-gated segmentation (learned colour) re-acquires the bar at once. Off: not measured.
  const Rig rig = test::StereoTestRig();
  for (const bool gate : {true, false}) {
    HandleTrackerOptions o;
    o.reacquire_by_colour = gate;
    HandleTracker tracker(rig, o);
    const Eigen::Vector3d ip(0.05, 0.1, 1.0), tip(-0.07, 0.1, 1.0);
    int measured_after = 0;
    for (int f = 0; f < 22; ++f) {
      const bool hidden = f >= 10 && f < 16;
      cv::Mat l = DrawBar(rig.left, Eigen::Isometry3d::Identity(), ip, tip, 10 + f, !hidden);
      cv::Mat r = DrawBar(*rig.right, *rig.right_from_left, ip, tip, 100 + f, !hidden);
      if (f >= 16) {
        // The bar's tip (thick/2 wider than the end point) touches the region.
        DrawAdjacentRegion(l, *rig.left.Project(tip), cv::Scalar(60, 90, 200));
        DrawAdjacentRegion(r, *rig.right->Project(*rig.right_from_left * tip), cv::Scalar(60, 90, 200));
      }
      const HandleTrack t = tracker.Update(l, r);
      if (f < 10) ASSERT_EQ(t.status, "measured") << f << " " << t.reason;
      if (f >= 16 && t.status == "measured") {
        ++measured_after;
        if (gate) {
          ASSERT_TRUE(t.mp);
          EXPECT_LT((*t.mp - 0.5 * (ip + tip)).norm(), 0.015) << f;
        }
      }
      if (gate && f == 16) EXPECT_EQ(t.status, "measured") << t.reason;
    }
    if (gate) EXPECT_EQ(measured_after, 6);
    else EXPECT_EQ(measured_after, 0) << "the plain segmentation should merge the bar with the region";
  }
}

TEST(HandleTracker, ColourGatedMeasurementGetsTheGateTermInItsCovariance) {
  // Seeded bar positions and noise. Four trackers see the same learning frames; on the last frame
  // `gated` (gate term on) and `gated_off` (gate term 0) see the bar merged with an adjacent region
  // (measured through the colour gate), `plain` (gate term on) and `reference` (gate term 0) the
  // same bar geometry alone (ungated). The gated covariance is the one without the term plus
  // σ_g² I + (fraction · L)² a aᵀ and larger than the ungated one; the ungated one does not depend
  // on the gate options.
  const Rig rig = test::StereoTestRig();
  std::mt19937 rng(73);
  std::uniform_real_distribution<double> u(-1, 1);
  const HandleTrackerOptions with_term;  // defaults: the fitted gate term
  ASSERT_GT(with_term.gated_sigma_m, 0.0);
  ASSERT_GT(with_term.gated_axial_length_fraction, 0.0);
  HandleTrackerOptions without_term;
  without_term.gated_sigma_m = 0;
  without_term.gated_axial_length_fraction = 0;
  for (int trial = 0; trial < 4; ++trial) {
    const Eigen::Vector3d ip(0.05 + 0.03 * u(rng), 0.1 + 0.04 * u(rng), 1.0 + 0.1 * u(rng));
    const Eigen::Vector3d tip = ip + Eigen::Vector3d(-0.12 - 0.02 * u(rng), 0.01 * u(rng), 0.02 * u(rng));
    HandleTracker gated(rig, with_term), gated_off(rig, without_term), plain(rig, with_term), reference(rig, without_term);
    HandleTrack tg, tg0, tp, tr;
    for (int f = 0; f < 11; ++f) {
      const unsigned sd = 1000 * trial + 10 * f;
      const cv::Mat l = DrawBar(rig.left, Eigen::Isometry3d::Identity(), ip, tip, sd);
      const cv::Mat r = DrawBar(*rig.right, *rig.right_from_left, ip, tip, sd + 1);
      cv::Mat lg = l.clone(), rg = r.clone();
      if (f == 10) {
        DrawAdjacentRegion(lg, *rig.left.Project(tip), cv::Scalar(60, 90, 200));
        DrawAdjacentRegion(rg, *rig.right->Project(*rig.right_from_left * tip), cv::Scalar(60, 90, 200));
      }
      tg = gated.Update(lg, rg);
      tg0 = gated_off.Update(lg, rg);
      tp = plain.Update(l, r);
      tr = reference.Update(l, r);
      ASSERT_EQ(tp.status, "measured") << trial << " " << f << " " << tp.reason;
      ASSERT_EQ(tg.status, "measured") << trial << " " << f << " " << tg.reason;
    }
    ASSERT_TRUE(tg.colour_gated) << trial;
    ASSERT_TRUE(tg0.colour_gated) << trial;
    EXPECT_FALSE(tp.colour_gated) << trial;
    EXPECT_EQ(tg.gate_sigma_m, with_term.gated_sigma_m);
    EXPECT_EQ(tp.gate_sigma_m, 0.0);
    EXPECT_EQ(tp.gated_axial_sigma_m, 0.0);
    // Along the handle: the fraction of the learned silhouette length (≈ the bar's length).
    const double bar = (tip - ip).norm();
    EXPECT_NEAR(tg.gated_axial_sigma_m, with_term.gated_axial_length_fraction * bar, 0.25 * with_term.gated_axial_length_fraction * bar) << trial;
    ASSERT_TRUE(tg.handle_axis && tg.mp && tg0.mp);
    EXPECT_EQ(*tg.mp, *tg0.mp);  // the term changes the covariance only
    const Eigen::Vector3d a = *tg.handle_axis;
    const Eigen::Matrix3d term = tg.gate_sigma_m * tg.gate_sigma_m * Eigen::Matrix3d::Identity() +
                                 tg.gated_axial_sigma_m * tg.gated_axial_sigma_m * a * a.transpose();
    EXPECT_TRUE((tg.position_covariance - tg0.position_covariance).isApprox(term, 1e-9)) << trial;
    EXPECT_TRUE((tg.far_end_covariance - tg0.far_end_covariance).isApprox(term, 1e-9)) << trial;
    // Larger than the ungated measurement of the same bar: by at least most of the term.
    ASSERT_GT(tp.position_covariance.trace(), 0) << trial;
    EXPECT_GT(tg.position_covariance.trace(), tp.position_covariance.trace() + 0.8 * term.trace()) << trial;
    EXPECT_GT(a.dot(tg.position_covariance * a), a.dot(tp.position_covariance * a) + 0.8 * a.dot(term * a)) << trial;
    EXPECT_GT(tg.sigma_m, tp.sigma_m) << trial;
    // The ajar/1 object marks the gated measurement.
    StereoFrame fg, fp;
    fg.track = tg;
    fp.track = tp;
    const ObjectResult og = ToObjectResult(fg), op = ToObjectResult(fp);
    ASSERT_TRUE(og.extra.contains("colour_gated"));
    EXPECT_TRUE(og.extra["colour_gated"].get<bool>());
    EXPECT_DOUBLE_EQ(og.extra["gated_axial_sigma_m"].get<double>(), tg.gated_axial_sigma_m);
    EXPECT_FALSE(op.extra.contains("colour_gated"));
    // Ungated: the gate options change nothing.
    EXPECT_FALSE(tr.colour_gated);
    EXPECT_EQ(tp.position_covariance, tr.position_covariance) << trial;
    EXPECT_EQ(tp.far_end_covariance, tr.far_end_covariance) << trial;
    ASSERT_TRUE(tp.mp && tr.mp);
    EXPECT_EQ(*tp.mp, *tr.mp);
  }
}

TEST(PowerImage, DimFaceOfATwoToneBarCountsForItsEndsAndWidth) {
  // A flat lever seen from above: a lit top face (high contrast) over a shaded front face (low
  // contrast, but above the threshold). Seeded sizes and contrasts. Its ends lie on the centre line
  // of the whole bar and its end width is the whole height; leaving out every pixel below half the
  // mean contrast (half_contrast_boundary_only = false) puts them on the lit face.
  std::mt19937 rng(83);
  std::uniform_real_distribution<double> u(0, 1);
  for (int trial = 0; trial < 6; ++trial) {
    const int len = 80 + static_cast<int>(40 * u(rng)), top = 4 + static_cast<int>(3 * u(rng)), front = 6 + static_cast<int>(4 * u(rng));
    const int x0 = 280, y0 = 230;
    cv::Mat img(480, 640, CV_8UC3, cv::Scalar(48, 75, 114));
    cv::Mat noise(img.size(), CV_8UC3);
    cv::RNG(300 + trial).fill(noise, cv::RNG::NORMAL, 0, 2);
    img += noise;
    const double dim = 22 + 6 * u(rng);  // the shaded face's colour distance from the door, levels
    cv::rectangle(img, cv::Rect(x0, y0, len, top), cv::Scalar(76, 137, 168), cv::FILLED);
    cv::rectangle(img, cv::Rect(x0, y0 + top, len, front), cv::Scalar(48, 75 + dim, 114), cv::FILLED);
    const double centre_y = y0 + 0.5 * (top + front) - 0.5, height = top + front;
    const SearchRegion region{Eigen::Vector2d(x0 + len / 2, y0 + 5), 0.5 * len + 40};
    for (const bool boundary_only : {true, false}) {
      PowerImageOptions po;
      po.half_contrast_boundary_only = boundary_only;
      const auto blobs = FindPowerBlobs(img, region, po);
      ASSERT_FALSE(blobs.empty());
      const PowerBlob& b = blobs.front();
      ASSERT_TRUE(b.accepted) << b.rejected_by;
      ASSERT_GT(b.area_px, 0.9 * len * height) << trial;  // the dim face is in the mask either way
      const double err = std::max(std::abs(b.end_plus.y() - centre_y), std::abs(b.end_minus.y() - centre_y));
      if (boundary_only) {
        EXPECT_LT(err, 1.0) << trial;
        EXPECT_NEAR(b.width_plus_px, height, 1.5) << trial;
      } else {
        EXPECT_GT(err, 0.25 * front) << trial;  // on the lit face
      }
    }
  }
}

TEST(HandleTracker, RangeAwareSearchRadiusKeepsItsMetricSize) {
  // roi_radius_m: the search circle's radius (without the handle's half length) is the metric
  // radius at the measured depth when that exceeds the fixed pixel radius; 0 = the fixed radius.
  const Rig rig = test::StereoTestRig();
  for (const double z : {0.6, 1.0}) {
    for (const double radius_m : {0.0, 0.1}) {
      HandleTrackerOptions o;
      o.roi_radius_m = radius_m;
      HandleTracker tracker(rig, o);
      const Eigen::Vector3d ip(0.05 * z, 0.1 * z, z), tip(-0.07 * z, 0.1 * z, z);
      HandleTrack t;
      for (int f = 0; f < 2; ++f)
        t = tracker.Update(DrawBar(rig.left, Eigen::Isometry3d::Identity(), ip, tip, 10 + f),
                           DrawBar(*rig.right, *rig.right_from_left, ip, tip, 100 + f));
      ASSERT_EQ(t.status, "measured") << t.reason;
      const double half_length = 0.5 * (*t.other_end_img - t.ip_img).norm();
      const double expected = std::max(o.roi_radius_px, radius_m * rig.left.fx / t.mp->z());
      EXPECT_NEAR(t.searched.radius_px - half_length, expected, 0.5) << "z " << z << " radius_m " << radius_m;
    }
  }
}

TEST(HandleTracker, ReacquiresByWholeImageSearchAfterTheHandleMoved) {
  const Rig rig = test::StereoTestRig();
  HandleTrackerOptions o;
  HandleTracker tracker(rig, o);
  Eigen::Vector3d ip(0.05, 0.1, 1.0), tip(-0.07, 0.1, 1.0);
  int first_after = -1;
  for (int f = 0; f < 16; ++f) {
    const bool hidden = f >= 5 && f < 10;  // covered for 5 frames (> full_search_after_frames)
    if (f == 10) {  // the handle reappears 25 cm to the side (about 130 px): outside the grown ROI
      ip.x() += 0.25;
      tip.x() += 0.25;
    }
    const cv::Mat l = DrawBar(rig.left, Eigen::Isometry3d::Identity(), ip, tip, 200 + f, !hidden);
    const cv::Mat r = DrawBar(*rig.right, *rig.right_from_left, ip, tip, 300 + f, !hidden);
    const HandleTrack t = tracker.Update(l, r);
    if (hidden) EXPECT_NE(t.status, "measured") << f;
    if (f >= 10 && first_after < 0 && t.status == "measured") {
      first_after = f - 10;
      EXPECT_LT((t.ip_img - *rig.left.Project(ip)).norm(), 2.0);
      ASSERT_TRUE(t.mp);
      EXPECT_LT((*t.mp - 0.5 * (ip + tip)).norm(), 0.015);
    }
  }
  EXPECT_GE(first_after, 0);
  EXPECT_LE(first_after, 2);
}

// Prediction-gated re-acquisition (HandleTrackerOptions::predicted_gate): a bar tracked just
// above the bottom image border moves during a cover so that the border cuts it along its length
// (rim pixels on the image border: the ordinary and colour-gated passes reject it as "border").
// Seeded: the bar's height, its jump during the cover and the image noise vary.
TEST(HandleTracker, ReacquiresABarCutByTheImageBorderNearThePrediction) {
  const Rig rig = test::StereoTestRig();
  std::mt19937 rng(606);
  for (int trial = 0; trial < 3; ++trial) {
    std::uniform_real_distribution<double> v0(466.0, 469.0), jump(6.0, 9.0), dx(-0.01, 0.01);
    const double z = 1.0, row0 = v0(rng), row1 = row0 + jump(rng);  // bar centre rows before / after
    const double shift = dx(rng);
    auto bar_at = [&](double row, Eigen::Vector3d& ip, Eigen::Vector3d& tip) {
      const double y = (row - rig.left.cy) / rig.left.fy * z;
      ip = Eigen::Vector3d(0.05 + shift, y, z);
      tip = Eigen::Vector3d(-0.07 + shift, y, z);
    };
    for (const bool on : {true, false}) {
      HandleTrackerOptions o;
      o.predicted_gate = on;
      HandleTracker tracker(rig, o);
      int first_after = -1;
      for (int f = 0; f < 20; ++f) {
        const bool hidden = f >= 10 && f < 16;  // covered cameras for 6 frames
        Eigen::Vector3d ip, tip;
        bar_at(f < 10 ? row0 : row1, ip, tip);
        const cv::Mat l = DrawBar(rig.left, Eigen::Isometry3d::Identity(), ip, tip, 700 + 31 * trial + f, !hidden);
        const cv::Mat r = DrawBar(*rig.right, *rig.right_from_left, ip, tip, 800 + 31 * trial + f, !hidden);
        const HandleTrack t = tracker.Update(l, r);
        if (f < 10) ASSERT_EQ(t.status, "measured") << trial << " " << f << " " << t.reason;
        if (f >= 16 && first_after < 0 && t.status == "measured") {
          first_after = f - 16;
          EXPECT_TRUE(t.prediction_gated) << trial;
          EXPECT_GE(t.prediction_d2, 0.0);
          EXPECT_LE(t.prediction_d2, o.predicted_gate_chi2);
          ASSERT_TRUE(t.mp);
          EXPECT_LT((*t.mp - 0.5 * (ip + tip)).norm(), 0.02) << trial << " " << t.mp->transpose();
        }
      }
      if (on) {
        EXPECT_GE(first_after, 0) << trial;
        EXPECT_LE(first_after, 2) << trial;
      } else {
        EXPECT_EQ(first_after, -1) << trial << ": the border rejection should have kept the cut bar out";
      }
    }
  }
}

// Tracks a bar (ends a0, b0) for `shown` frames, covers both cameras for `hidden` frames, then
// shows a look-alike (ends a1, b1) for `after` frames. Every frame before the cover must be
// measured; returns how many frames after the cover were measured and the last reason of one
// that was not. Seeded image noise (left_seed + frame, right_seed + frame).
struct AfterCover {
  int measured = 0;
  std::string reason;
};
AfterCover TrackCoverAndSwap(const Rig& rig, const HandleTrackerOptions& o, const Eigen::Vector3d& a0, const Eigen::Vector3d& b0,
                             const Eigen::Vector3d& a1, const Eigen::Vector3d& b1, int shown, int hidden, int after,
                             unsigned left_seed, unsigned right_seed,
                             const cv::Scalar& colour_after = cv::Scalar(245, 245, 245)) {
  HandleTracker tracker(rig, o);
  AfterCover res;
  for (int f = 0; f < shown + hidden + after; ++f) {
    const bool before = f < shown, covered = !before && f < shown + hidden;
    const Eigen::Vector3d& a = before ? a0 : a1;
    const Eigen::Vector3d& b = before ? b0 : b1;
    const cv::Scalar colour = before ? cv::Scalar(245, 245, 245) : colour_after;
    const cv::Mat l = DrawBar(rig.left, Eigen::Isometry3d::Identity(), a, b, left_seed + f, !covered, colour);
    const cv::Mat r = DrawBar(*rig.right, *rig.right_from_left, a, b, right_seed + f, !covered, colour);
    const HandleTrack t = tracker.Update(l, r);
    if (before) EXPECT_EQ(t.status, "measured") << f << " " << t.reason;
    if (f >= shown + hidden) {
      res.measured += t.status == "measured";
      if (t.status != "measured") res.reason = t.reason;
    }
  }
  return res;
}

// Image-axis continuity (HandleTrackerOptions::max_image_axis_change_rad): a horizontal lever is
// tracked, hidden for a frame (a hand), and then only a vertical plate of the same colour stands
// at its latch end (a rosette the hand left in view): same depth, area within the learned factor,
// next to the prediction. With the check it is not taken and the reason names the direction;
// without it, it is. Seeded image noise.
TEST(HandleTracker, ImageAxisContinuityRejectsABlobAcrossTheLastDirection) {
  const Rig rig = test::StereoTestRig();
  const Eigen::Vector3d ip(0.05, 0.1, 1.0), tip(-0.07, 0.1, 1.0);
  const Eigen::Vector3d plate_top(0.055, 0.06, 1.0), plate_bottom(0.055, 0.14, 1.0);
  for (unsigned trial = 0; trial < 3; ++trial) {
    for (const double bound : {HandleTrackerOptions{}.max_image_axis_change_rad, 0.0}) {
      HandleTrackerOptions o;
      o.max_image_axis_change_rad = bound;
      const AfterCover r = TrackCoverAndSwap(rig, o, ip, tip, plate_top, plate_bottom, 8, 1, 3, 1700 + 31 * trial, 1800 + 31 * trial);
      if (bound > 0) {
        EXPECT_EQ(r.measured, 0) << trial;
        EXPECT_NE(r.reason.find("by image direction"), std::string::npos) << r.reason;
      } else {
        EXPECT_GT(r.measured, 0) << trial << ": without the check the plate should be taken (the test would not test it)";
      }
    }
  }
  HandleTrackerOptions bad;
  bad.image_axis_growth_rad_per_frame = -0.1;
  EXPECT_THROW(bad.Validate(), std::invalid_argument);
  bad = HandleTrackerOptions{};
  bad.image_axis_min_eigen_ratio = 0.5;
  EXPECT_THROW(bad.Validate(), std::invalid_argument);
}

// The same cover, but afterwards only a look-alike bar cut by the top image border is in view,
// about 0.9 m from the predicted handle: the prediction gate rejects it (with an unbounded χ² it
// would be taken).
TEST(HandleTracker, PredictionGateRejectsABlobFarFromThePrediction) {
  const Rig rig = test::StereoTestRig();
  const double z = 1.0;
  auto bar_at = [&](double row, Eigen::Vector3d& ip, Eigen::Vector3d& tip) {
    const double y = (row - rig.left.cy) / rig.left.fy * z;
    ip = Eigen::Vector3d(0.05, y, z);
    tip = Eigen::Vector3d(-0.07, y, z);
  };
  for (const double chi2 : {HandleTrackerOptions{}.predicted_gate_chi2, 1e12}) {
    HandleTrackerOptions o;
    o.predicted_gate_chi2 = chi2;
    o.motion_gate_radius_m = 0;  // the prediction gate alone (the motion bound would also reject the look-alike)
    Eigen::Vector3d ip0, tip0, ip1, tip1;
    bar_at(468.0, ip0, tip0);
    bar_at(1.5, ip1, tip1);  // after the cover: the distractor at the top border
    const AfterCover r = TrackCoverAndSwap(rig, o, ip0, tip0, ip1, tip1, 10, 6, 4, 900, 950);
    const int measured_after = r.measured;
    const std::string& reason = r.reason;
    if (chi2 < 1e6) {
      EXPECT_EQ(measured_after, 0);
      EXPECT_NE(reason.find("consistent with the prediction"), std::string::npos) << reason;
    } else {
      EXPECT_GT(measured_after, 0) << "without the χ² bound the look-alike should pass (the test would not test the gate)";
    }
  }
}

// A long cover (25 frames): without a cap the gate's covariance grows by sigma_growth_m_per_frame
// per frame (±0.5 m at χ² 16.27), so a look-alike cut by the top image border 0.28–0.40 m from the
// predicted handle passes it; with predicted_gate_max_sigma_m (±0.22 m at the default) it does not.
// Seeded: the distractor's distance and the image noise vary.
TEST(HandleTracker, CappedPredictionGateRejectsADistractorAfterALongCover) {
  const Rig rig = test::StereoTestRig();
  const double z = 1.0;
  std::mt19937 rng(909);
  std::uniform_real_distribution<double> dist(0.28, 0.40);
  auto bar_at = [&](double row, Eigen::Vector3d& ip, Eigen::Vector3d& tip) {
    const double y = (row - rig.left.cy) / rig.left.fy * z;
    ip = Eigen::Vector3d(0.05, y, z);
    tip = Eigen::Vector3d(-0.07, y, z);
  };
  for (int trial = 0; trial < 3; ++trial) {
    const double d = dist(rng), row_distractor = 1.5, row_handle = row_distractor + d * rig.left.fy / z;
    for (const double cap : {HandleTrackerOptions{}.predicted_gate_max_sigma_m, 0.0}) {
      HandleTrackerOptions o;
      o.predicted_gate_max_sigma_m = cap;
      Eigen::Vector3d ip0, tip0, ip1, tip1;
      bar_at(row_handle, ip0, tip0);
      bar_at(row_distractor, ip1, tip1);
      const AfterCover r = TrackCoverAndSwap(rig, o, ip0, tip0, ip1, tip1, 10, 25, 5, 1100 + 53 * trial, 1200 + 53 * trial);
      const int measured_after = r.measured;
      const std::string& reason = r.reason;
      if (cap > 0) {
        EXPECT_EQ(measured_after, 0) << trial << " d " << d;
        EXPECT_NE(reason.find("consistent with the prediction"), std::string::npos) << reason;
      } else {
        EXPECT_GT(measured_after, 0) << trial << " d " << d << ": without the cap the look-alike should pass (the test would not test the cap)";
      }
    }
  }
}

// Chromaticity gate (HandleTrackerOptions::reacquire_chroma_dist): after a cover, where the grey
// bar was, a bar of another material (warm tint, as bright) is in view. Its BGR distance from the
// learned colour (≈ 55 levels) fails the ordinary pass (45) but passes the prediction-gated one
// (90), so without the gate it is taken; its chromaticity lies ≈ 0.07 from grey, beyond the 0.05
// gate. A grey bar darker by a fifth (shading: BGR distance ≈ 78, the same chromaticity) passes it. Seeded image noise.
TEST(HandleTracker, ChromaticityGateRejectsAnotherMaterialButNotShading) {
  const Rig rig = test::StereoTestRig();
  Eigen::Vector3d ip(0.05, 0.1, 1.0), tip(-0.07, 0.1, 1.0);
  for (const double gate : {0.05, 0.0}) {
    HandleTrackerOptions o;
    o.reacquire_chroma_dist = gate;
    const AfterCover tinted = TrackCoverAndSwap(rig, o, ip, tip, ip, tip, 10, 4, 4, 1300, 1400, cv::Scalar(190, 235, 255));
    if (gate > 0) {
      EXPECT_EQ(tinted.measured, 0) << "a warm-tinted bar must not pass the chromaticity gate";
      EXPECT_NE(tinted.reason.find("learned appearance"), std::string::npos) << tinted.reason;
    } else {
      EXPECT_GT(tinted.measured, 0) << "without the gate the tinted bar should pass the prediction-gated pass (the test would not test the gate)";
    }
    const AfterCover shaded = TrackCoverAndSwap(rig, o, ip, tip, ip, tip, 10, 4, 4, 1500, 1600, cv::Scalar(200, 200, 200));
    EXPECT_EQ(shaded.measured, 4) << "gate " << gate << ": " << shaded.reason;
  }
  HandleTrackerOptions bad;
  bad.reacquire_chroma_dist = -0.1;
  EXPECT_THROW(bad.Validate(), std::invalid_argument);
}

// Motion bound (HandleTrackerOptions::motion_gate_radius_m): after a cover the handle is gone and
// a look-alike bar appears where it was in the image but 0.4–0.6 m farther away (the whole-image
// search after the cover bounds nothing along the viewing ray). It lies beyond the bound (0.1 m +
// 30 mm per frame over 7 frames = 0.31 m) and is not taken; without the bound it is. Seeded: the
// look-alike's depth and the image noise vary.
TEST(HandleTracker, MotionBoundRejectsALookAlikeFarAlongTheRay) {
  const Rig rig = test::StereoTestRig();
  std::mt19937 rng(1313);
  std::uniform_real_distribution<double> depth(1.4, 1.6);
  const Eigen::Vector3d ip0(0.05, 0.1, 1.0), tip0(-0.07, 0.1, 1.0);
  for (int trial = 0; trial < 3; ++trial) {
    const double z = depth(rng);
    const Eigen::Vector3d ip = ip0 * z, tip = tip0 * z;  // same image position, z metres away
    for (const double radius : {HandleTrackerOptions{}.motion_gate_radius_m, 0.0}) {
      HandleTrackerOptions o;
      o.motion_gate_radius_m = radius;
      const AfterCover r = TrackCoverAndSwap(rig, o, ip0, tip0, ip, tip, 10, 6, 4, 1500 + 41 * trial, 1600 + 41 * trial);
      const int measured_after = r.measured;
      const std::string& reason = r.reason;
      if (radius > 0) {
        EXPECT_EQ(measured_after, 0) << trial << " z " << z;
        EXPECT_NE(reason.find("motion bound"), std::string::npos) << reason;
      } else {
        EXPECT_GT(measured_after, 0) << trial << " z " << z << ": without the bound the look-alike should pass (the test would not test the bound)";
      }
    }
  }
}

// Tracks a bar from ip to tip for 7 frames; from frame 5 the right view's bar is cut short at its
// tip by the fraction `cut` of its length (a hand over it in one view). The uncut frames must be
// measured; `check(track, frame)` judges each cut frame. Image noise seeds: left_seed + f and
// right_seed + f.
template <typename Check>
void TrackWithRightTipCut(const Rig& rig, const HandleTrackerOptions& o, const Eigen::Vector3d& ip, const Eigen::Vector3d& tip,
                          double cut, int left_seed, int right_seed, const Check& check) {
  HandleTracker tracker(rig, o);
  for (int f = 0; f < 7; ++f) {
    const bool cut_right = f >= 5;
    const Eigen::Vector3d tip_r = cut_right ? Eigen::Vector3d(tip + cut * (ip - tip)) : tip;
    const cv::Mat l = DrawBar(rig.left, Eigen::Isometry3d::Identity(), ip, tip, left_seed + f);
    const cv::Mat r = DrawBar(*rig.right, *rig.right_from_left, ip, tip_r, right_seed + f);
    const HandleTrack t = tracker.Update(l, r);
    if (!cut_right) {
      ASSERT_EQ(t.status, "measured") << "frame " << f << " " << t.reason;
      continue;
    }
    check(t, f);
  }
}

// A pair whose ends do not correspond (here the right view's bar is cut short at the tip by
// 40–50 % of its length: the tip's disparity is 20–25 px too small, ≈ 1–2 m too far at 1 m) is
// not a measurement: the far end would triangulate more than max_handle_length_m from the pair's
// centroid. Seeded: the cut and the image noise vary.
TEST(HandleTracker, PairWithMismatchedEndsIsNotAMeasurement) {
  const Rig rig = test::StereoTestRig();
  std::mt19937 rng(2121);
  std::uniform_real_distribution<double> cut(0.4, 0.5);
  const Eigen::Vector3d ip(0.05, 0.1, 1.0), tip(-0.07, 0.1, 1.0);
  for (int trial = 0; trial < 3; ++trial) {
    const double c = cut(rng);
    HandleTrackerOptions o;
    o.motion_gate_radius_m = 0;  // the centroid also moves ≈ 0.4 m in depth: the motion bound alone would reject it
    SCOPED_TRACE("trial " + std::to_string(trial));
    TrackWithRightTipCut(rig, o, ip, tip, c, 2200 + 29 * trial, 2300 + 29 * trial, [&](const HandleTrack& t, int f) {
      if (t.status == "measured") {
        ASSERT_TRUE(t.far_end);
        EXPECT_LT((*t.far_end - tip).norm(), 0.1) << trial << " " << f << ": far end " << t.far_end->transpose();
      } else {
        EXPECT_NE(t.reason.find("mismatched ends"), std::string::npos) << trial << " " << f << " " << t.reason;
      }
    });
  }
}

// HandleTrackerOptions::max_length_factor: the right view's bar is cut 16-20 % short at its tip
// (a hand over it in one view): the far end triangulates 0.3-0.4 m behind the handle, within
// max_handle_length_m of I_p and the centroid but more than twice the learned length (12 cm)
// from I_p. Not a measurement, with the reason naming the learned length; without the check it
// is one, its far end that far off (the control). Seeded cut and image noise.
TEST(HandleTracker, PairLongerThanTheLearnedLengthIsNotAMeasurement) {
  const Rig rig = test::StereoTestRig();
  std::mt19937 rng(2525);
  std::uniform_real_distribution<double> cut(0.16, 0.2);
  const Eigen::Vector3d ip(0.05, 0.1, 1.0), tip(-0.07, 0.1, 1.0);
  for (int trial = 0; trial < 3; ++trial) {
    const double c = cut(rng);
    for (const double factor : {HandleTrackerOptions{}.max_length_factor, 0.0}) {
      HandleTrackerOptions o;
      o.max_length_factor = factor;
      o.motion_gate_radius_m = 0;  // the centroid moves in depth too: the motion bound alone might reject it
      SCOPED_TRACE("trial " + std::to_string(trial) + ", factor " + std::to_string(factor));
      TrackWithRightTipCut(rig, o, ip, tip, c, 2600 + 29 * trial, 2700 + 29 * trial, [&](const HandleTrack& t, int f) {
        if (factor > 0) {
          EXPECT_NE(t.status, "measured") << trial << " " << f;
          EXPECT_NE(t.reason.find("learned handle length"), std::string::npos) << trial << " " << f << " " << t.reason;
        } else {
          ASSERT_EQ(t.status, "measured") << trial << " " << f << ": without the check the pair should be taken (the test would not test it): " << t.reason;
          ASSERT_TRUE(t.far_end && t.ip);
          EXPECT_GT((*t.far_end - *t.ip).norm(), 2.0 * (tip - ip).norm()) << trial << " " << f;
          EXPECT_LT((*t.far_end - *t.ip).norm(), o.max_handle_length_m) << trial << " " << f;
        }
      });
    }
  }
  HandleTrackerOptions bad;
  bad.max_length_factor = 0.5;
  EXPECT_THROW(bad.Validate(), std::invalid_argument);
}

// HandleTrackerOptions::require_far_end: the right view's bar is cut 80-85 % short at its tip,
// so its far end lies beyond the left one's column (negative disparity: no triangulation). Not a
// measurement, with the reason naming the far end; without the requirement that reason is gone
// (the control). Seeded cut and image noise.
TEST(HandleTracker, ElongatedPairWhoseFarEndDoesNotTriangulateIsNotAMeasurement) {
  const Rig rig = test::StereoTestRig();
  std::mt19937 rng(2727);
  std::uniform_real_distribution<double> cut(0.8, 0.85);
  const Eigen::Vector3d ip(0.05, 0.1, 1.0), tip(-0.07, 0.1, 1.0);
  for (int trial = 0; trial < 3; ++trial) {
    const double c = cut(rng);
    for (const bool require : {true, false}) {
      HandleTrackerOptions o;
      o.require_far_end = require;
      o.motion_gate_radius_m = 0;
      o.match.max_area_ratio = 10.0;  // the cut right blob is a fifth of the left one: let the pair form
      SCOPED_TRACE("trial " + std::to_string(trial) + (require ? ", required" : ", not required"));
      TrackWithRightTipCut(rig, o, ip, tip, c, 2800 + 29 * trial, 2900 + 29 * trial, [&](const HandleTrack& t, int f) {
        if (require) {
          EXPECT_NE(t.status, "measured") << trial << " " << f;
          EXPECT_NE(t.reason.find("far end does not triangulate"), std::string::npos) << trial << " " << f << " " << t.reason;
        } else {
          // The control: the reason comes from the requirement (here a later check, the centroid's
          // depth against the ends, refuses the pair; a pair it passes would be taken with M_p = I_p).
          EXPECT_EQ(t.reason.find("far end does not triangulate"), std::string::npos) << trial << " " << f << " " << t.reason;
          if (t.status == "measured") {
            EXPECT_FALSE(t.far_end) << trial << " " << f;
          }
        }
      });
    }
  }
}

TEST(HandleTracker, VerticalBarMidpointIsTheMiddleOfItsEnds) {
  Rig rig = test::StereoTestRig();
  rig.gravity_in_camera = Eigen::Vector3d(0, 1, 0);
  HandleTracker tracker(rig);
  const Eigen::Vector3d bottom(0.05, 0.15, 1.0), top(0.05, -0.05, 1.0);
  const HandleTrack t = tracker.Update(DrawBar(rig.left, Eigen::Isometry3d::Identity(), bottom, top, 7),
                                       DrawBar(*rig.right, *rig.right_from_left, bottom, top, 8));
  ASSERT_EQ(t.status, "measured") << t.reason;
  EXPECT_TRUE(t.vertical_bar);
  ASSERT_TRUE(t.mp);
  EXPECT_LT((*t.mp - 0.5 * (bottom + top)).norm(), 0.01) << t.mp->transpose();
}

// A bright casing (the lever's colour) far behind the lever runs from the top to the bottom image border with a faint
// rim (its soft edge, 3 px at about 16 levels above the background). Parallax puts it 3 px from
// the lever's end in the right view and 34 px in the left, so at the left region's threshold the
// right view merges the lever with the casing into one border-touching blob and the pair fails.
// Segmenting both views again at a raised threshold (pair_retry_threshold_factor) drops the rim
// and pairs the lever (in the pass checked against the prediction, so the lever is tracked for
// five frames first); without the retry it is not measured (the control). Seeded image noise.
TEST(HandleTracker, PairRetrySplitsAHandleMergedWithABrightRegionInOneView) {
  const Rig rig = test::StereoTestRig();
  const Eigen::Vector3d ip(0.10, 0.1, 1.0), tip(-0.02, 0.1, 1.0);
  const double far_disparity_px = rig.left.fx * rig.BaselineM() / 3.0;  // the casing 3 m away
  const double tip_right_x = rig.right->Project(*rig.right_from_left * tip)->x() - 1.0;  // the rim ends at the lever
  auto add_casing = [](cv::Mat& img, double rim_end_x) {
    const int x1 = static_cast<int>(std::lround(rim_end_x));
    cv::rectangle(img, cv::Rect(x1 - 43, 0, 40, img.rows), cv::Scalar(245, 245, 245), cv::FILLED);
    cv::Mat rim = img(cv::Rect(x1 - 3, 0, 3, img.rows));
    rim += cv::Scalar(9, 9, 9);
  };
  for (unsigned trial = 0; trial < 3; ++trial) {
    for (const int steps : {HandleTrackerOptions{}.pair_retry_steps, 0}) {
      HandleTrackerOptions o;
      o.pair_retry_steps = steps;
      HandleTracker tracker(rig, o);
      int measured_with_casing = 0;
      for (int f = 0; f < 8; ++f) {
        cv::Mat l = DrawBar(rig.left, Eigen::Isometry3d::Identity(), ip, tip, 2300 + 10 * trial + f);
        cv::Mat r = DrawBar(*rig.right, *rig.right_from_left, ip, tip, 2400 + 10 * trial + f);
        const bool casing = f >= 5;  // the lever is learned first
        if (casing) {
          add_casing(r, tip_right_x);
          add_casing(l, tip_right_x + far_disparity_px);
        }
        const HandleTrack t = tracker.Update(l, r);
        if (!casing) {
          ASSERT_EQ(t.status, "measured") << trial << " " << f << " " << t.reason;
          continue;
        }
        if (t.status != "measured") continue;
        ++measured_with_casing;
        ASSERT_TRUE(t.far_end);
        EXPECT_LT((*t.far_end - tip).norm(), 0.02) << trial << " " << f << " " << t.far_end->transpose();
      }
      if (steps > 0)
        EXPECT_EQ(measured_with_casing, 3) << trial;
      else
        EXPECT_EQ(measured_with_casing, 0) << trial << ": without the retry the pair should fail (the test would not test it)";
    }
  }
  HandleTrackerOptions bad;
  bad.pair_retry_threshold_factor = 0.9;
  EXPECT_THROW(bad.Validate(), std::invalid_argument);
}

// A bar tracked for five frames jumps about 10 cm along its length (52 px): the search circle
// around the prediction (ARMAR's ROI, radius roi_radius_px + the learned half-length) then cuts
// it 8-16 px short, and the thin cut passes the rim range. The right view's circle is larger by
// the disparity span and holds the bar whole, so the cut end takes another end's disparity.
// Segmenting the cut blob again around its own centroid (recentre_cut_blobs) measures the whole
// bar: both ends within 1.5 cm. Without it the pair is refused or its cut end is off (the
// control). Seeded jump (size and direction) and image noise.
TEST(HandleTracker, BlobCutByTheSearchCircleIsSegmentedAgainAroundItself) {
  const Rig rig = test::StereoTestRig();
  std::mt19937 rng(4242);
  std::uniform_real_distribution<double> jump(0.095, 0.11);
  for (unsigned trial = 0; trial < 4; ++trial) {
    const double j = (trial % 2 ? -1.0 : 1.0) * jump(rng);
    for (const bool recentre : {true, false}) {
      HandleTrackerOptions o;
      o.recentre_cut_blobs = recentre;
      HandleTracker tracker(rig, o);
      Eigen::Vector3d ip(0.05, 0.1, 1.0), tip(-0.07, 0.1, 1.0);
      for (int f = 0; f < 6; ++f) {
        if (f == 5) ip.x() += j, tip.x() += j;
        const cv::Mat l = DrawBar(rig.left, Eigen::Isometry3d::Identity(), ip, tip, 4300 + 10 * trial + f);
        const cv::Mat r = DrawBar(*rig.right, *rig.right_from_left, ip, tip, 4400 + 10 * trial + f);
        const HandleTrack t = tracker.Update(l, r);
        if (f < 5) {
          ASSERT_EQ(t.status, "measured") << trial << " " << f << " " << t.reason;
          continue;
        }
        const bool whole = t.status == "measured" && t.ip && t.far_end && (*t.ip - ip).norm() < 0.015 && (*t.far_end - tip).norm() < 0.015;
        if (recentre) {
          EXPECT_TRUE(whole) << trial << " jump " << j << ": " << t.status << " " << t.reason;
        } else {
          EXPECT_FALSE(whole) << trial << " jump " << j << ": the circle should cut the bar (the test would not test it)";
        }
      }
    }
  }
}

// A lever pointing at the camera, seen from above, crosses the image rows like a vertical bar
// (HandleTrackerOptions::vertical_blob_axis_y) while its depth changes by 20 cm along it. The
// row-wise disparity line (vertical_row_disparity) keeps that change: the measured direction I_p
// → far end lies within 10° of the lever. With the centroid disparity for both ends it lies
// across the viewing ray, more than 45° off (the control). Seeded image noise, three placements.
TEST(HandleTracker, LeverTowardTheCameraKeepsItsDepthChangeAlongTheRows) {
  const Rig rig = test::StereoTestRig();
  for (unsigned trial = 0; trial < 3; ++trial) {
    const double x = -0.04 + 0.04 * trial;
    const Eigen::Vector3d near(x, 0.30, 0.90), far(x, 0.30, 1.10);
    for (const bool rows : {true, false}) {
      HandleTrackerOptions o;
      o.vertical_row_disparity = rows;
      HandleTracker tracker(rig, o);
      const HandleTrack t = tracker.Update(DrawBar(rig.left, Eigen::Isometry3d::Identity(), near, far, 2100 + trial),
                                           DrawBar(*rig.right, *rig.right_from_left, near, far, 2200 + trial));
      ASSERT_EQ(t.status, "measured") << trial << " " << t.reason;
      ASSERT_TRUE(t.ip && t.far_end);
      const Eigen::Vector3d dir = (*t.far_end - *t.ip).normalized(), truth = (far - near).normalized();
      const double deg = std::acos(std::min(1.0, std::abs(dir.dot(truth)))) * 180.0 / M_PI;
      if (rows)
        EXPECT_LT(deg, 10.0) << trial << " " << dir.transpose();
      else
        EXPECT_GT(deg, 45.0) << trial << ": the centroid disparity should flatten the lever (the test would not test it)";
    }
  }
  HandleTrackerOptions bad;
  bad.vertical_row_disparity_min_rows = 2;
  EXPECT_THROW(bad.Validate(), std::invalid_argument);
}

// The M_p covariance is propagated from the end pixels through the triangulation: its main axis is
// the viewing ray (depth), its depth σ grows with z² (disparity), and predicted frames add the
// growth in quadrature to the last measurement's covariance.
TEST(HandleTracker, MidpointCovarianceFollowsTheTriangulation) {
  const Rig rig = test::StereoTestRig();
  HandleTrackerOptions o;
  o.measured_sigma_m = 1e-6;  // propagation alone
  o.shape_sigma_factor = 0.0;
  o.pixel_sigma_px = 1.0;
  std::mt19937 rng(77);
  std::uniform_real_distribution<double> ux(-0.1, 0.1);
  for (int trial = 0; trial < 4; ++trial) {
    const Eigen::Vector3d off(ux(rng), 0.5 * ux(rng), 0.0);
    double sigma[2] = {0, 0};
    for (int k = 0; k < 2; ++k) {
      const double z = k == 0 ? 1.0 : 2.0;
      const Eigen::Vector3d ip = Eigen::Vector3d(0.06, 0.1, z) + off, tip = Eigen::Vector3d(-0.06, 0.1, z) + off;
      HandleTracker tracker(rig, o);
      HandleTrack t;
      for (int f = 0; f < 3; ++f)
        t = tracker.Update(DrawBar(rig.left, Eigen::Isometry3d::Identity(), ip, tip, 10 + f),
                           DrawBar(*rig.right, *rig.right_from_left, ip, tip, 20 + f));
      ASSERT_EQ(t.status, "measured") << t.reason << " trial " << trial << " z " << z;
      ASSERT_TRUE(t.mp);
      const Eigen::Matrix3d C = t.position_covariance;
      EXPECT_LT((C - C.transpose()).norm(), 1e-12 * C.norm());
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
      ASSERT_GT(es.eigenvalues()(0), 0.0);
      EXPECT_GT(std::abs(es.eigenvectors().col(2).dot(t.mp->normalized())), 0.95) << "main axis = viewing ray";
      EXPECT_NEAR(t.sigma_m, std::sqrt(es.eigenvalues()(2)), 1e-12);
      EXPECT_EQ((t.Covariance().topLeftCorner<3, 3>() - C).norm(), 0.0);
      sigma[k] = t.sigma_m;
      // Cameras covered: predicted, covariance = last + (growth · frames)² I.
      const cv::Mat dark(rig.left.height, rig.left.width, CV_8UC3, cv::Scalar(30, 30, 30));
      for (int f = 1; f <= 3; ++f) {
        const HandleTrack p = tracker.Update(dark, dark);
        ASSERT_EQ(p.status, "predicted");
        const double g = o.sigma_growth_m_per_frame * f;
        EXPECT_LT((p.position_covariance - (C + g * g * Eigen::Matrix3d::Identity())).norm(), 1e-12);
      }
    }
    // Depth from disparity: σ_z ∝ z², so twice the distance gives four times the σ.
    EXPECT_NEAR(sigma[1] / sigma[0], 4.0, 1.0) << sigma[0] << " " << sigma[1];
  }
}

// A bar with a disc (the rosette) hanging off one end: the far end stays on the bar's own centre
// line (seeded positions), while the main axis through the whole blob's centroid misses it.
TEST(PowerImage, EndsLieOnTheLocalCentreLineNotOnTheMainAxis) {
  std::mt19937 rng(61);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  for (int trial = 0; trial < 5; ++trial) {
    const double y0 = 240.0 + u(rng) * 40.0, x0 = 200.0 + u(rng) * 40.0, len = 120.0 + u(rng) * 20.0, half = 4.0;
    auto draw = [&](bool disc) {
      cv::Mat img(480, 640, CV_8UC3, cv::Scalar(90, 100, 110));
      std::vector<cv::Point> poly;
      for (const auto& q : {cv::Point2d(x0, y0 - half), cv::Point2d(x0 + len, y0 - half), cv::Point2d(x0 + len, y0 + half),
                            cv::Point2d(x0, y0 + half)})
        poly.emplace_back(cvRound(q.x * 16), cvRound(q.y * 16));  // OpenCV and DESIGN §2: pixel centres at integers
      cv::fillConvexPoly(img, poly, cv::Scalar(240, 240, 240), cv::LINE_AA, 4);
      if (disc) cv::circle(img, cv::Point(cvRound((x0 + 6) * 16), cvRound((y0 + 12) * 16)), 16 * 15, cv::Scalar(240, 240, 240), cv::FILLED, cv::LINE_AA, 4);
      return img;
    };
    for (bool local : {true, false}) {
      PowerImageOptions po;
      po.ends_on_local_centre_line = local;
      const auto blobs = FindPowerBlobs(draw(true), SearchRegion{}, po);
      ASSERT_FALSE(blobs.empty());
      ASSERT_TRUE(blobs[0].accepted) << blobs[0].rejected_by;
      const Eigen::Vector2d tip = blobs[0].end_plus.x() > blobs[0].end_minus.x() ? blobs[0].end_plus : blobs[0].end_minus;
      if (local) {
        EXPECT_NEAR(tip.y(), y0, 0.5) << "trial " << trial;
        EXPECT_NEAR(tip.x(), x0 + len, 1.0) << "trial " << trial;
      } else {
        EXPECT_GT(std::abs(tip.y() - y0), 1.0) << "trial " << trial << ": the main axis through the centroid";
      }
    }
  }
}

// Shape consistency: once the bar's length and tip radius are learned, a measurement of a bar cut
// short (a leaf edge over its tip) carries a covariance grown by (shape_sigma_factor · ΔL)².
TEST(HandleTracker, ShortenedBarGetsTheShapeTermInItsCovariance) {
  const Rig rig = test::StereoTestRig();
  HandleTrackerOptions o;
  Scene s;
  HandleTracker tracker(rig, o);
  HandleTrack t;
  for (int f = 0; f < 6; ++f)
    t = tracker.Update(DrawBar(rig.left, Eigen::Isometry3d::Identity(), s.ip, s.tip, 30 + f),
                       DrawBar(*rig.right, *rig.right_from_left, s.ip, s.tip, 40 + f));
  ASSERT_EQ(t.status, "measured") << t.reason;
  EXPECT_LT(t.shape_sigma_m, 0.002) << "consistent frames: no shape term to speak of";
  const Eigen::Vector3d cut = s.ip + 0.7 * (s.tip - s.ip);  // 30 % of the bar hidden
  const HandleTrack c = tracker.Update(DrawBar(rig.left, Eigen::Isometry3d::Identity(), s.ip, cut, 50),
                                       DrawBar(*rig.right, *rig.right_from_left, s.ip, cut, 51));
  ASSERT_EQ(c.status, "measured") << c.reason;
  const double dl = 0.3 * (s.tip - s.ip).norm();
  EXPECT_NEAR(c.shape_sigma_m, o.shape_sigma_factor * dl, 0.3 * o.shape_sigma_factor * dl);
  EXPECT_GT(c.position_covariance.trace(), t.position_covariance.trace() + 2.5 * std::pow(0.7 * o.shape_sigma_factor * dl, 2));
  EXPECT_GT(c.far_end_covariance.trace(), 2.5 * std::pow(0.7 * o.shape_sigma_factor * dl, 2));
}

// area_disparity: one view's bar is cut short at the tip (the leaf hides it in that view only),
// so the silhouette tip of the right blob is another physical point than the left one's and
// its disparity is biased; the area disparity of the bar's halves is not. Oblique bars, 23–37°
// from the rows (the rows alone do not fix the disparity of a horizontal, uniform bar; above
// ≈ 45° the tracker takes the vertical-bar path), seeded poses.
TEST(HandleTracker, AreaDisparityIsUnbiasedWhenTheRightViewCutsTheTip) {
  const Rig rig = test::StereoTestRig();
  std::mt19937 rng(20261212);
  std::uniform_real_distribution<double> depth(0.8, 1.2), tilt(0.4, 0.65), length(0.10, 0.14), slope(-0.4, 0.4),
      cut(0.65, 0.8);
  for (int trial = 0; trial < 8; ++trial) {
    const double z = depth(rng), a = tilt(rng), len = length(rng);
    const Eigen::Vector3d ip(0.05, 0.05, z);
    const Eigen::Vector3d dir = Eigen::Vector3d(-std::cos(a), std::sin(a), slope(rng)).normalized();
    // Odd trials: the left view is the one cut short (the far end is then its visible end).
    const bool cut_left = trial % 2 == 1;
    const Eigen::Vector3d full = ip + len * dir, short_tip = ip + cut(rng) * len * dir;
    const Eigen::Vector3d tip = cut_left ? short_tip : full;
    const cv::Mat l = DrawBar(rig.left, Eigen::Isometry3d::Identity(), ip, tip, 200 + trial);
    const cv::Mat r = DrawBar(*rig.right, *rig.right_from_left, ip, cut_left ? full : short_tip, 300 + trial);
    // The depth error of a 1 px disparity error at a point: z² / (f·B).
    auto px1 = [&](const Eigen::Vector3d& p) { return p.z() * p.z() / (rig.left.fx * rig.BaselineM()); };
    double err[2] = {0, 0};
    for (int on = 0; on < 2; ++on) {
      HandleTrackerOptions o;
      o.area_disparity = on == 1;
      HandleTracker tracker(rig, o);
      const HandleTrack t = tracker.Update(l, r);
      ASSERT_EQ(t.status, "measured") << trial << " " << on << " " << t.reason;
      ASSERT_TRUE(t.far_end && t.ip) << trial;
      // Depth error of the far end (the rim correction moves it by the bar's radius at most).
      err[on] = std::abs(t.far_end->z() - tip.z());
      if (on == 1) {
        EXPECT_LT(std::abs(t.ip->z() - ip.z()), px1(ip)) << trial;
      }
    }
    EXPECT_GT(err[0], 3.0 * px1(tip)) << trial << ": the silhouette ends should be biased here";
    EXPECT_LT(err[1], px1(tip)) << trial << " (silhouette ends: " << err[0] << " m)";
  }
}

// RefineLastMidpoint: predictions through a covered interval continue from the refined M_p, with
// the refined covariance plus the growth.
TEST(HandleTracker, PredictionsContinueFromTheRefinedMidpoint) {
  const Rig rig = test::StereoTestRig();
  HandleTrackerOptions o;
  Scene s;
  HandleTracker tracker(rig, o);
  HandleTrack t;
  // As the StereoPipeline does: every measurement refined (here by a fixed offset).
  const Eigen::Vector3d delta(0.01, -0.004, 0.02);
  const Eigen::Matrix3d cov = Eigen::Vector3d(1e-5, 2e-5, 4e-5).asDiagonal();
  Eigen::Vector3d refined = Eigen::Vector3d::Zero();
  for (int f = 0; f < 3; ++f) {
    t = tracker.Update(DrawBar(rig.left, Eigen::Isometry3d::Identity(), s.ip, s.tip, 60 + f),
                       DrawBar(*rig.right, *rig.right_from_left, s.ip, s.tip, 70 + f));
    ASSERT_EQ(t.status, "measured") << t.reason;
    ASSERT_TRUE(t.mp);
    refined = *t.mp + delta;
    tracker.RefineLastMidpoint(refined, cov);
  }
  const cv::Mat dark(rig.left.height, rig.left.width, CV_8UC3, cv::Scalar(30, 30, 30));
  const HandleTrack p = tracker.Update(dark, dark);
  ASSERT_EQ(p.status, "predicted");
  ASSERT_TRUE(p.mp);
  // Static bar: the velocity is the frame-to-frame noise of the measurement (well below 1 mm).
  EXPECT_LT((*p.mp - refined).norm(), 0.002);
  const double g = o.sigma_growth_m_per_frame;
  EXPECT_LT((p.position_covariance - (cov + g * g * Eigen::Matrix3d::Identity())).norm(), 1e-12);
  // Not right after a measurement: ignored.
  tracker.RefineLastMidpoint(Eigen::Vector3d::Zero(), Eigen::Matrix3d::Identity());
  const HandleTrack p2 = tracker.Update(dark, dark);
  EXPECT_GT(p2.mp->norm(), 0.5);
}

// A bar on a leaf turning about a vertical hinge at a constant rate, measured for 8 frames, then
// hidden for 8 (a cover): with the hinge axis known, the prediction turns with the leaf.
struct SwingRun {
  double worst_predicted_error_m = 0;  // largest |predicted M_p − true M_p| over the hidden frames
  int reacquired_after = -1;           // frames after the cover until the next measurement
  double worst_after_blink_m = 0;      // with `blink`: the same over the 7 frames hidden again after one measured frame
};

// How a swing run departs from the plain one (named fields: RunSwing's callers set one or two).
struct SwingVariant {
  bool drawer = false;         // a drawer pulled toward the camera instead of a turning leaf
  double radial_jitter_m = 0;  // the visible bar moved away from / toward the hinge by ± this, alternating
                               // frame to frame (a measurement's depth error: a real tracker's M_p jitters by 1–2 cm)
  HandleTrackerOptions options;  // the tracker's options (hinge_prediction is set by RunSwing's argument)
  bool blink = false;          // only one frame in view after the cover, then hidden again for 7
  int cover_frames = 8;        // length of the cover (from frame 8)
};

SwingRun RunSwing(bool hinge_model, double rate_rad_per_frame, double hinge_x_m, unsigned seed, const SwingVariant& v = {}) {
  const Rig rig = test::StereoTestRig();
  HandleTrackerOptions o = v.options;
  o.hinge_prediction = hinge_model;
  HandleTracker tracker(rig, o);
  // Leaf plane z = 1.1 m when closed; hinge on the left at x = hinge_x_m; the lever lies 6 cm in
  // front of the leaf (toward the camera), its latch-side end (I_p) at x = 0.05, its tip toward the hinge.
  // A drawer is given an axis behind it: its pull toward the camera is radial to that axis.
  const Eigen::Vector3d hinge = v.drawer ? Eigen::Vector3d(0.01, 0.0, 1.6) : Eigen::Vector3d(hinge_x_m, 0.0, 1.1), up(0, -1, 0);
  const Eigen::Vector3d ip0(0.05, 0.1, 1.04), tip0(-0.07, 0.1, 1.04);
  tracker.SetHingeAxis(Line3d{hinge, up});
  SwingRun run;
  const int cover_end = 8 + v.cover_frames;
  for (int f = 0; f < cover_end + 8; ++f) {
    Eigen::Vector3d ip, tip;
    if (v.drawer) {  // a drawer pulled straight toward the camera: no rotation about the axis
      const Eigen::Vector3d d(0, 0, -0.012 * f);
      ip = ip0 + d, tip = tip0 + d;
    } else {
      // Opening toward the camera: the latch side comes closer (rotation about up by −angle).
      const Eigen::AngleAxisd R(-rate_rad_per_frame * f, up);
      ip = hinge + R * (ip0 - hinge), tip = hinge + R * (tip0 - hinge);
      if (v.radial_jitter_m > 0) {
        Eigen::Vector3d radial = 0.5 * (ip + tip) - hinge;
        radial = (radial - radial.dot(up) * up).normalized();
        const Eigen::Vector3d shift = (f % 2 == 0 ? v.radial_jitter_m : -v.radial_jitter_m) * radial;
        ip += shift, tip += shift;
      }
    }
    const bool hidden = f >= 8 && f < cover_end, blinked = v.blink && f > cover_end;  // blink: only one frame in view after the cover
    const cv::Mat l = DrawBar(rig.left, Eigen::Isometry3d::Identity(), ip, tip, seed + f, !hidden && !blinked);
    const cv::Mat r = DrawBar(*rig.right, *rig.right_from_left, ip, tip, seed + 100 + f, !hidden && !blinked);
    const HandleTrack t = tracker.Update(l, r);
    if (blinked && t.mp) run.worst_after_blink_m = std::max(run.worst_after_blink_m, (*t.mp - 0.5 * (ip + tip)).norm());
    if (f < 8) EXPECT_EQ(t.status, "measured") << f << " " << t.reason;
    if (hidden) {
      EXPECT_EQ(t.status, "predicted") << f;
      if (t.mp) run.worst_predicted_error_m = std::max(run.worst_predicted_error_m, (*t.mp - 0.5 * (ip + tip)).norm());
    }
    if (f >= cover_end && run.reacquired_after < 0 && t.status == "measured") run.reacquired_after = f - cover_end;
  }
  return run;
}

TEST(HandleTracker, HingePredictionTurnsWithTheLeafThroughACover) {
  std::mt19937 rng(4242);
  for (int trial = 0; trial < 3; ++trial) {
    const double rate = std::uniform_real_distribution<double>(0.012, 0.022)(rng);
    const double hinge_x = std::uniform_real_distribution<double>(-0.75, -0.6)(rng);
    const SwingRun with = RunSwing(true, rate, hinge_x, 300 + 10 * trial);
    const SwingRun without = RunSwing(false, rate, hinge_x, 300 + 10 * trial);
    // The leaf turns 8 × rate (0.1–0.18 rad) at ~0.7 m while hidden: ~7–12 cm of handle motion.
    EXPECT_LT(with.worst_predicted_error_m, 0.02) << trial << " rate " << rate;
    EXPECT_GT(without.worst_predicted_error_m, 0.05) << trial << " rate " << rate;
    EXPECT_EQ(with.reacquired_after, 0) << trial;
  }
}

// Measurements whose distance from the axis jitters by ± 17 mm (a 34 mm spread over the window, as
// seed 9106's M_p did by depth error: 3.7 cm) still give the hinge model with the default
// tolerance (hinge_max_radius_change_m); at 3 cm it falls back to the velocity, which after the
// cover leaves the prediction 7–12 cm behind. The prediction continues from the last (jittered)
// measurement, 17 mm off, and the jitter perturbs the fitted rate: hence 5 cm, not the exact case's 2 cm.
TEST(HandleTracker, HingePredictionToleratesTheMeasurementsRadialJitter) {
  std::mt19937 rng(5151);
  for (int trial = 0; trial < 4; ++trial) {
    const double rate = std::uniform_real_distribution<double>(0.012, 0.022)(rng);
    const double hinge_x = std::uniform_real_distribution<double>(-0.75, -0.6)(rng);
    const SwingRun with = RunSwing(true, rate, hinge_x, 700 + 10 * trial, {.radial_jitter_m = 0.017});
    HandleTrackerOptions tight;
    tight.hinge_max_radius_change_m = 0.03;
    const SwingRun at3cm = RunSwing(true, rate, hinge_x, 700 + 10 * trial, {.radial_jitter_m = 0.017, .options = tight});
    EXPECT_LT(with.worst_predicted_error_m, 0.05) << trial << " rate " << rate << " at 3 cm " << at3cm.worst_predicted_error_m;
    EXPECT_GT(at3cm.worst_predicted_error_m, 0.05) << trial << " rate " << rate << ": the test would not test the tolerance";
  }
}

// One measurement after a 14-frame cover (longer than the 10-frame rate window), then hidden again
// (a hand back over the handle): with hinge_rate_max_span_frames the rate is fitted over that
// measurement and the two before the cover, so the prediction keeps turning; with 0 the window
// holds one measurement, the model drops to the velocity (none: the measurement had no
// predecessor) and the prediction stands still.
TEST(HandleTracker, HingeRateSurvivesASingleMeasurementAfterACover) {
  std::mt19937 rng(6161);
  for (int trial = 0; trial < 3; ++trial) {
    const double rate = std::uniform_real_distribution<double>(0.012, 0.022)(rng);
    const double hinge_x = std::uniform_real_distribution<double>(-0.75, -0.6)(rng);
    const SwingRun kept = RunSwing(true, rate, hinge_x, 900 + 10 * trial, {.blink = true, .cover_frames = 14});
    HandleTrackerOptions window_only;
    window_only.hinge_rate_max_span_frames = 0;
    const SwingRun dropped = RunSwing(true, rate, hinge_x, 900 + 10 * trial, {.options = window_only, .blink = true, .cover_frames = 14});
    ASSERT_EQ(kept.reacquired_after, 0) << trial;
    EXPECT_LT(kept.worst_after_blink_m, 0.02) << trial << " rate " << rate;
    EXPECT_GT(dropped.worst_after_blink_m, 0.05) << trial << " rate " << rate << ": the test would not test the span";
  }
  HandleTrackerOptions bad;
  bad.hinge_rate_max_span_frames = -1;
  EXPECT_THROW(bad.Validate(), std::invalid_argument);
}

TEST(HandleTracker, HingePredictionFallsBackToTheVelocityOffTheAxis) {
  // A drawer: its distance from the given axis changes (by 8.4 cm over the window), so the hinge
  // model must not apply and the prediction is the linear one, exactly as with the model off.
  const SwingRun with = RunSwing(true, 0.0, 0.0, 500, {.drawer = true});
  const SwingRun without = RunSwing(false, 0.0, 0.0, 500, {.drawer = true});
  EXPECT_DOUBLE_EQ(with.worst_predicted_error_m, without.worst_predicted_error_m);
  EXPECT_GT(with.worst_predicted_error_m, 0.0);
  EXPECT_THROW(HandleTracker(test::StereoTestRig()).SetHingeAxis(Line3d{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()}),
               std::invalid_argument);
  HandleTrackerOptions bad;
  bad.hinge_rate_window_frames = 1;
  EXPECT_THROW(HandleTracker(test::StereoTestRig(), bad), std::invalid_argument);
}

// Hinge height gate (HandleTrackerOptions::hinge_gate_height_m): a lever on a leaf with a known
// vertical hinge is tracked for 8 frames, both cameras are covered for 20 (the motion bound has
// grown to 0.73 m), then only a look-alike is in view, 0.25–0.4 m above or below the handle's
// height (same depth). With the gate it is not taken and the reason names the gate; with the gate
// off (0) it is (so the arm tests the gate, not another check). The other arm: the handle itself
// comes back turned 25–40° about the hinge (leaf opened during the cover, same height): it is
// taken with the gate on. Seeded: offsets, angles, directions and image noise.
TEST(HandleTracker, HingeHeightGateRejectsALookAlikeAtAnotherHeight) {
  const Rig rig = test::StereoTestRig();
  const Eigen::Vector3d hinge(-0.65, 0.0, 1.1), up(0, -1, 0);
  const Eigen::Vector3d ip0(0.05, 0.1, 1.04), tip0(-0.07, 0.1, 1.04);
  std::mt19937 rng(7373);
  for (int trial = 0; trial < 6; ++trial) {
    const bool turned = trial >= 4;  // the handle itself, turned about the hinge
    Eigen::Vector3d a1, b1;
    double value = 0;
    if (turned) {
      value = std::uniform_real_distribution<double>(25.0, 40.0)(rng);
      const Eigen::AngleAxisd turn((trial == 4 ? 1.0 : -1.0) * value * M_PI / 180.0, up);
      a1 = hinge + turn * (ip0 - hinge);
      b1 = hinge + turn * (tip0 - hinge);
    } else {
      value = std::uniform_real_distribution<double>(0.25, 0.4)(rng) * (trial % 2 == 0 ? 1.0 : -1.0);
      a1 = ip0 + value * up;
      b1 = tip0 + value * up;
    }
    for (const bool gate : {true, false}) {
      if (turned && !gate) continue;
      HandleTrackerOptions o;
      if (!gate) o.hinge_gate_height_m = 0;
      HandleTracker tracker(rig, o);
      tracker.SetHingeAxis(Line3d{hinge, up});
      int measured_after = 0;
      std::string reason;
      for (int f = 0; f < 8 + 20 + 4; ++f) {
        const bool covered = f >= 8 && f < 28, after = f >= 28;
        const Eigen::Vector3d a = after ? a1 : ip0, b = after ? b1 : tip0;
        const unsigned seed = 2100 + 97 * trial + f;
        const HandleTrack t = tracker.Update(DrawBar(rig.left, Eigen::Isometry3d::Identity(), a, b, seed, !covered),
                                             DrawBar(*rig.right, *rig.right_from_left, a, b, seed + 50, !covered));
        if (f < 8) ASSERT_EQ(t.status, "measured") << f << " " << t.reason;
        if (after) {
          measured_after += t.status == "measured";
          if (t.status != "measured") reason = t.reason;
        }
      }
      if (turned) {
        EXPECT_GT(measured_after, 0) << trial << ": the handle turned by " << value << " deg at its own height must be taken: " << reason;
      } else if (gate) {
        EXPECT_EQ(measured_after, 0) << trial << " offset " << value;
        EXPECT_NE(reason.find("hinge height gate"), std::string::npos) << trial << ": " << reason;
      } else {
        EXPECT_GT(measured_after, 0) << trial << " offset " << value << ": without the gate the look-alike should be taken (the test would not test it)";
      }
    }
  }
  HandleTrackerOptions bad;
  bad.hinge_gate_height_m = -0.1;
  EXPECT_THROW(bad.Validate(), std::invalid_argument);
}

// HandleTrackerOptions::fragment_keeps_references: a lever is tracked, both cameras are covered
// for 20 frames (the image-axis bound grows past 90°), and then only a short vertical plate at its
// latch end is in view for two frames, moving 2-4 cm along the lever between them (a fragment a
// hand leaves, under half the lever's area), a frame is covered again, and the whole lever
// returns. With the option the plates set no velocity (the prediction stays at the last plate)
// and no image-axis reference (the lever is measured at once); without it the prediction runs on
// by the plates' step and the lever is rejected "by image direction" against the plate's axis.
// Seeded step and image noise.
TEST(HandleTracker, AFragmentSetsNeitherTheImageAxisReferenceNorAVelocity) {
  const Rig rig = test::StereoTestRig();
  const Eigen::Vector3d ip(0.05, 0.1, 1.0), tip(-0.07, 0.1, 1.0);
  std::mt19937 rng(4242);
  for (int trial = 0; trial < 3; ++trial) {
    const double step = std::uniform_real_distribution<double>(0.02, 0.04)(rng);
    const Eigen::Vector3d plate0(0.045, 0.08, 1.0), plate1(0.045, 0.125, 1.0), shift(-step, 0, 0);
    for (const bool on : {true, false}) {
      HandleTrackerOptions o;
      o.fragment_keeps_references = on;
      HandleTracker tracker(rig, o);
      Eigen::Vector3d last_plate_mp = Eigen::Vector3d::Constant(NAN), predicted_mp = Eigen::Vector3d::Constant(NAN);
      int lever_measured = 0;
      std::string reason;
      for (int f = 0; f < 8 + 20 + 2 + 1 + 3; ++f) {
        const bool covered = (f >= 8 && f < 28) || f == 30, plate = f == 28 || f == 29, lever = f > 30 || f < 8;
        Eigen::Vector3d a = ip, b = tip;
        if (plate) {
          a = plate0 + (f == 29 ? shift : Eigen::Vector3d::Zero());
          b = plate1 + (f == 29 ? shift : Eigen::Vector3d::Zero());
        }
        const unsigned seed = 5100 + 61 * trial + f;
        const HandleTrack t = tracker.Update(DrawBar(rig.left, Eigen::Isometry3d::Identity(), a, b, seed, !covered),
                                             DrawBar(*rig.right, *rig.right_from_left, a, b, seed + 30, !covered));
        if (f < 8) ASSERT_EQ(t.status, "measured") << f << " " << t.reason;
        if (plate) {
          ASSERT_EQ(t.status, "measured") << trial << " " << f << ": the plate must be taken for the test to test anything: " << t.reason;
          if (t.mp) last_plate_mp = *t.mp;
        }
        if (f == 30 && t.mp) predicted_mp = *t.mp;
        if (lever && f > 30) {
          lever_measured += t.status == "measured" && t.far_end && (*t.far_end - tip).norm() < 0.02;
          if (t.status != "measured") reason = t.reason;
        }
      }
      ASSERT_TRUE(last_plate_mp.allFinite() && predicted_mp.allFinite()) << trial;
      const double run_on_m = (predicted_mp - last_plate_mp).norm();
      if (on) {
        EXPECT_LT(run_on_m, 0.002) << trial << " step " << step;
        EXPECT_EQ(lever_measured, 3) << trial << " " << reason;
      } else {
        EXPECT_GT(run_on_m, 0.3 * step) << trial << " step " << step << ": without the option the plates set a velocity";
        EXPECT_EQ(lever_measured, 0) << trial;
        EXPECT_NE(reason.find("by image direction"), std::string::npos) << trial << ": " << reason;
      }
    }
  }
}

// HandleTrackerOptions::pair_retry_colour: a gold lever is tracked for five frames; then a blue
// strip far behind it (3 m) runs from the top to the bottom image border and, by parallax, ends
// a pixel short of the lever's tip in the right view only (the segmentation's closing joins
// them; 33 px away in the left). The right view then
// holds one border-touching blob of lever and strip at every threshold, as the strip stands out
// as much as the lever; segmenting both views with a gate at the left blob's own colour pairs the
// lever again (far end within 2 cm). The colour-gated pass at the learned colour is switched off
// to isolate the retry (on evaluation seed 9106 from 0.8 m it could not help: the image border
// cut the lever, which only the prediction-gated pass allows). Without the retry the lever is not
// measured (the control). Seeded image noise.
TEST(HandleTracker, ColourPairRetrySplitsAHandleMergedWithAnotherColourInOneView) {
  const Rig rig = test::StereoTestRig();
  const Eigen::Vector3d ip(0.10, 0.1, 1.0), tip(-0.02, 0.1, 1.0);
  const cv::Scalar gold(60, 140, 200), blue(200, 60, 20);
  const double far_disparity_px = rig.left.fx * rig.BaselineM() / 3.0;
  const double tip_right_x = rig.right->Project(*rig.right_from_left * tip)->x() - 2.0;
  auto add_strip = [&](cv::Mat& img, double end_x) {
    const int x1 = static_cast<int>(std::lround(end_x));
    cv::rectangle(img, cv::Rect(x1 - 40, 0, 40, img.rows), blue, cv::FILLED);
  };
  for (unsigned trial = 0; trial < 3; ++trial) {
    for (const bool on : {true, false}) {
      HandleTrackerOptions o;
      o.reacquire_by_colour = false;
      o.pair_retry_colour = on;
      HandleTracker tracker(rig, o);
      int measured_with_strip = 0;
      std::string reason;
      for (int f = 0; f < 8; ++f) {
        cv::Mat l = DrawBar(rig.left, Eigen::Isometry3d::Identity(), ip, tip, 6300 + 10 * trial + f, true, gold);
        cv::Mat r = DrawBar(*rig.right, *rig.right_from_left, ip, tip, 6400 + 10 * trial + f, true, gold);
        const bool strip = f >= 5;
        if (strip) {
          add_strip(r, tip_right_x);
          add_strip(l, tip_right_x + far_disparity_px);
        }
        const HandleTrack t = tracker.Update(l, r);
        if (!strip) {
          ASSERT_EQ(t.status, "measured") << trial << " " << f << " " << t.reason;
          continue;
        }
        if (t.status != "measured") {
          reason = t.reason;
          continue;
        }
        ASSERT_TRUE(t.far_end);
        measured_with_strip += (*t.far_end - tip).norm() < 0.02;
      }
      if (on)
        EXPECT_EQ(measured_with_strip, 3) << trial << " " << reason;
      else
        EXPECT_EQ(measured_with_strip, 0) << trial << ": without the colour retry the pair should fail (the test would not test it)";
    }
  }
}

TEST(HandleTracker, MonoModeGives2dOnly) {
  Rig mono;
  HandleTracker tracker(mono);
  Scene s;
  const HandleTrack t = tracker.Update(DrawBar(mono.left, Eigen::Isometry3d::Identity(), s.ip, s.tip, 3));
  ASSERT_EQ(t.status, "measured") << t.reason;
  EXPECT_FALSE(t.ip.has_value());
  EXPECT_LT((t.ip_img - *mono.left.Project(s.ip)).norm(), 1.5);
}

// Twelve frames of the whole lever, then 24 frames in which only a fragment of it is in view
// (`part(f)`: the fraction of its length, f = 0..23), 8 frames with nothing, then the whole lever
// again. Returns the frames from its return to its first measurement on the whole lever, -1 = never.
// The prediction-gated pass is off: it ignores the learned area and would hide what is tested.
int FramesToMeasureTheWholeLeverAfterFragments(HandleTrackerOptions o, double (*part)(int)) {
  o.predicted_gate = false;
  const Rig rig = test::StereoTestRig();
  HandleTracker tracker(rig, o);
  const Eigen::Vector3d ip(0.08, 0.1, 1.0), tip(-0.12, 0.1, 1.0);
  for (int f = 0; f < 54; ++f) {
    const double fraction = f < 12 ? 1.0 : f < 36 ? part(f - 12) : f < 44 ? 0.0 : 1.0;
    const Eigen::Vector3d end = ip + std::max(fraction, 0.05) * (tip - ip);
    const cv::Mat left = DrawBar(rig.left, Eigen::Isometry3d::Identity(), ip, end, 300 + f, fraction > 0);
    const cv::Mat right = DrawBar(*rig.right, *rig.right_from_left, ip, end, 400 + f, fraction > 0);
    const HandleTrack t = tracker.Update(left, right);
    if (f < 12) {
      EXPECT_EQ(t.status, "measured") << f << " " << t.reason;
    }
    // Measured on the whole lever: its far end at the lever's tip.
    if (f >= 44 && t.status == "measured" && t.far_end && (*t.far_end - tip).norm() < 0.02) return f - 44;
  }
  return -1;
}

// A hand closing over the lever leaves fragments of it: 45 %, then 18 %, then 7 % of its length
// (too short to pass the rejection ranges), eight frames each.
double ClosingHand(int f) { return f < 8 ? 0.45 : f < 16 ? 0.18 : 0.07; }

// Learned from every measurement, the appearance model walks down with the fragments (each within
// reacquire_area_factor of the last) and the whole lever, ≈ 5× the last fragment, is then
// rejected by every pass (development seed 207). With learn_area_factor (and no re-learning) the
// fragments stay out of the model and the lever is measured at once.
TEST(HandleTracker, FragmentsUnderAHandDoNotReshapeTheLearnedAppearance) {
  HandleTrackerOptions o;
  o.learn_relearn_frames = 0;
  EXPECT_EQ(FramesToMeasureTheWholeLeverAfterFragments(o, ClosingHand), 0);
  o.learn_area_factor = 0;  // learn from every measurement (the earlier behaviour)
  EXPECT_EQ(FramesToMeasureTheWholeLeverAfterFragments(o, ClosingHand), -1) << "the mechanism this guards against";
}

// A change of look that lasts learn_relearn_frames measurements agreeing with each other becomes
// the model (development seed 209 ends with its lever two-thirds hidden for 23 frames): by default
// (3) each eight-frame stage of the closing hand does, and the whole lever is then too large
// for the model. With a count above the stage's eight frames the model stays on the whole lever.
TEST(HandleTracker, ALastingChangeOfLookBecomesTheLearnedAppearance) {
  HandleTrackerOptions o;
  ASSERT_EQ(o.learn_relearn_frames, 3);
  EXPECT_EQ(FramesToMeasureTheWholeLeverAfterFragments(o, ClosingHand), -1);
  o.learn_relearn_frames = 9;
  EXPECT_EQ(FramesToMeasureTheWholeLeverAfterFragments(o, ClosingHand), 0);
}

// Median M_p error (m) over the first `n` frames of a rendered knob sequence (the first seed from
// 300 whose target handle is a knob: not one the model was developed on, 205 / 211 / 212), the
// tracker set up for a knob and started from the truth box; -1 when fewer than n/2 are measured.
double KnobMidpointMedianError(bool centre_model, int n) {
  ajar::synth::SynthOptions o;
  o.frames = 120;
  o.sensors.stereo = true;
  o.sequence.enabled = true;
  o.sequence.events = true;
  o.sequence.final_angle_rad = 0.9;
  o.scene.kind = ajar::synth::SceneKind::kDoor;
  o.scene.min_distance_m = 0.7;
  o.scene.max_distance_m = 1.2;
  o.scene.glass_probability = 0.0;
  o.render.image_noise_sigma = 1.5;
  const ajar::synth::SynthRig srig = ajar::synth::MakeSynthRig(o);
  for (o.seed = 300; o.seed < 400; ++o.seed)
    if (ajar::synth::MakeScene(o.scene, o.sequence, srig, o.seed, 0, o.frames).handles.front().type == ajar::synth::HandleType::kKnob) break;
  EXPECT_LT(o.seed, 400u) << "no knob sequence among seeds 300-399";
  HandleTrackerOptions to;
  SetHandleKind(to, "knob");
  to.knob_centre_model = centre_model;
  HandleTracker tracker(srig.rig, to);
  std::vector<double> errors;
  for (int f = 0; f < n; ++f) {
    const ajar::synth::SynthFrame fr = ajar::synth::RenderSynthFrame(o, srig, f);
    const ajar::ObjectResult& truth = fr.truth.objects->front();
    if (f == 0) tracker.InitBox(*truth.box);
    const HandleTrack t = tracker.Update(fr.left.bgr, fr.right->bgr);
    if (t.status == "measured" && t.mp && truth.mp) errors.push_back((*t.mp - *truth.mp).norm());
  }
  if (static_cast<int>(errors.size()) < n / 2) return -1;
  std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
  return errors[errors.size() / 2];
}

// HandleTrackerOptions::knob_centre_model on real renders: M_p nearer the knob's centre than the
// midpoint of the blob's ends (which spans the neck and the rosette), by at least 3 mm.
TEST(HandleTracker, KnobCentreModelIsNearerTheKnobCentreThanTheBlobMidpoint) {
  const double model = KnobMidpointMedianError(true, 8), midpoint = KnobMidpointMedianError(false, 8);
  ASSERT_GT(model, 0) << "the knob was not measured";
  ASSERT_GT(midpoint, 0);
  EXPECT_LT(model, midpoint - 0.003) << "model " << model << " m, midpoint " << midpoint << " m";
  EXPECT_LT(model, 0.015);
}

TEST(HandleTracker, HandleKindSetsTheRangesTheKnobModelAndTheRowDisparity) {
  HandleTrackerOptions o;
  SetHandleKind(o, "knob");
  EXPECT_TRUE(o.knob);
  EXPECT_DOUBLE_EQ(o.ranges.min_eigen_ratio, 1.0);
  EXPECT_DOUBLE_EQ(o.ranges.max_eigen_ratio, 5.0);
  SetHandleKind(o, "lever");  // back to the defaults, and the lever model
  EXPECT_FALSE(o.knob);
  EXPECT_DOUBLE_EQ(o.ranges.min_eigen_ratio, BlobRanges{}.min_eigen_ratio);
  EXPECT_DOUBLE_EQ(o.ranges.max_eigen_ratio, BlobRanges{}.max_eigen_ratio);
  EXPECT_TRUE(o.vertical_row_disparity);
  SetHandleKind(o, "bar");  // a bar pull keeps the centroid disparity
  EXPECT_FALSE(o.vertical_row_disparity);
  EXPECT_DOUBLE_EQ(o.ranges.min_eigen_ratio, BlobRanges{}.min_eigen_ratio);
  SetHandleKind(o, "any");
  EXPECT_FALSE(o.knob);
  EXPECT_TRUE(o.vertical_row_disparity);
  EXPECT_DOUBLE_EQ(o.ranges.min_eigen_ratio, 1.0);
  SetHandleKind(o, "knob");
  EXPECT_THROW(SetHandleKind(o, "handlebar"), std::invalid_argument);
  EXPECT_TRUE(o.knob) << "a bad name leaves the options unchanged";
  EXPECT_DOUBLE_EQ(o.ranges.max_eigen_ratio, 5.0);
}

// HandleKindFromBox: a round blob in the start box is a knob, an elongated one a lever (bars share
// the lever configuration); nothing bright in the box: no answer. Seeded image noise and sizes.
TEST(HandleTracker, HandleKindFromTheStartBoxBlob) {
  const Rig rig = test::StereoTestRig();
  std::mt19937 rng(5150);
  std::uniform_real_distribution<double> radius(6.0, 12.0), half_len(25.0, 45.0);
  for (int trial = 0; trial < 4; ++trial) {
    const unsigned seed = 1700 + trial;
    const Scene s;
    // A lever: the bright bar of the other tests, moved by the trial's length.
    const double hl = half_len(rng) / rig.left.fx;  // metres at z = 1 m
    const Eigen::Vector3d a(0.0 + hl, 0.1, 1.0), b(0.0 - hl, 0.1, 1.0);
    const cv::Mat lever = DrawBar(rig.left, Eigen::Isometry3d::Identity(), a, b, seed);
    const auto pa = rig.left.Project(a), pb = rig.left.Project(b);
    const Box2d lever_box{std::min(pa->x(), pb->x()) - 4, pa->y() - 8, std::abs(pa->x() - pb->x()) + 8, 16};
    EXPECT_EQ(HandleKindFromBox(lever, lever_box).value_or("none"), "lever") << trial;
    // A knob: a bright disc.
    cv::Mat knob = DrawBar(rig.left, Eigen::Isometry3d::Identity(), s.ip, s.tip, seed, false);
    const double r = radius(rng);
    const cv::Point2d c(320.0 + 20 * trial, 240.0);
    cv::circle(knob, cv::Point(cvRound(c.x * 16), cvRound(c.y * 16)), cvRound(r * 16), cv::Scalar(245, 245, 245), cv::FILLED, cv::LINE_AA, 4);
    const Box2d knob_box{c.x - r - 3, c.y - r - 3, 2 * r + 6, 2 * r + 6};
    EXPECT_EQ(HandleKindFromBox(knob, knob_box).value_or("none"), "knob") << trial << " r " << r;
    // Nothing there (the bar drawn invisible).
    EXPECT_FALSE(HandleKindFromBox(DrawBar(rig.left, Eigen::Isometry3d::Identity(), a, b, seed, false), lever_box)) << trial;
  }
  EXPECT_THROW(HandleKindFromBox(cv::Mat(480, 640, CV_8UC1, cv::Scalar(0)), Box2d{0, 0, 10, 10}), std::invalid_argument);
}

TEST(HandleTracker, InitBoxAndValidation) {
  {  // images of another size than the rig's cameras, or of another type: errors, not a covered camera
    const Rig rig = test::StereoTestRig();
    HandleTracker t(rig);
    const cv::Mat good(rig.left.height, rig.left.width, CV_8UC3, cv::Scalar::all(60));
    EXPECT_THROW(t.Update(cv::Mat(1, 1, CV_8UC3, cv::Scalar::all(60)), good), std::invalid_argument);
    EXPECT_THROW(t.Update(good, cv::Mat(100, 100, CV_8UC3, cv::Scalar::all(60))), std::invalid_argument);
    EXPECT_THROW(t.Update(cv::Mat(rig.left.height, rig.left.width, CV_8UC1, cv::Scalar::all(60)), good), std::invalid_argument);
    EXPECT_NO_THROW(t.Update(good, good));
  }
  HandleTrackerOptions bad;
  bad.roi_radius_px = -1;
  EXPECT_THROW(HandleTracker(test::StereoTestRig(), bad), std::invalid_argument);
  HandleTrackerOptions bad_gate;
  bad_gate.gated_sigma_m = -0.01;
  EXPECT_THROW(HandleTracker(test::StereoTestRig(), bad_gate), std::invalid_argument);
  HandleTrackerOptions bad_range;
  bad_range.area_disparity_range_px = 0.5;
  EXPECT_THROW(HandleTracker(test::StereoTestRig(), bad_range), std::invalid_argument);
  HandleTrackerOptions bad_learn;
  bad_learn.learn_area_factor = 0.5;  // a factor below 1 would reject the learned area itself
  EXPECT_THROW(HandleTracker(test::StereoTestRig(), bad_learn), std::invalid_argument);
  bad_learn.learn_area_factor = 2.0;
  bad_learn.learn_relearn_frames = -1;
  EXPECT_THROW(HandleTracker(test::StereoTestRig(), bad_learn), std::invalid_argument);
  HandleTrackerOptions bad_step;
  bad_step.tile_step_fraction = 0.0;  // a zero step would never leave the first tile row
  EXPECT_THROW(HandleTracker(test::StereoTestRig(), bad_step), std::invalid_argument);
  const Rig rig = test::StereoTestRig();
  HandleTracker tracker(rig);
  Scene s;
  const Eigen::Vector2d a = *rig.left.Project(s.ip), b = *rig.left.Project(s.tip);
  tracker.InitBox(Box2d{b.x() - 5, b.y() - 8, a.x() - b.x() + 10, 16});
  const HandleTrack t = tracker.Update(DrawBar(rig.left, Eigen::Isometry3d::Identity(), s.ip, s.tip, 4),
                                       DrawBar(*rig.right, *rig.right_from_left, s.ip, s.tip, 5));
  EXPECT_EQ(t.status, "measured") << t.reason;
  EXPECT_GT(t.searched.radius_px, 0.0);
}

}  // namespace
}  // namespace ajar::stereo
