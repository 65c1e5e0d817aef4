// Stereo line-plane door axis (ARMAR §III-B): matching, refinement, N_p with standoff (seeded).
#include "ajar/stereo/door_axis.hpp"

#include <gtest/gtest.h>

#include "ajar/synth/generator.hpp"
#include "test_util.hpp"

#include <opencv2/imgproc.hpp>
#include <algorithm>
#include <random>

namespace ajar::stereo {
namespace {

LineSegment2d Project(const PinholeCamera& cam, const Eigen::Isometry3d& T, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  LineSegment2d s;
  s.a = *cam.Project(T * a);
  s.b = *cam.Project(T * b);
  return s;
}

// An area-sampled image of vertical bands, as a camera forms it: each pixel integrates the light
// over its area (linear light), the image stores it sRGB-encoded. Band k spans
// [edges[k-1], edges[k]) in x, pixel x covers [x − ½, x + ½). `levels` has edges.size() + 1
// sRGB grey levels; Gaussian noise σ = noise levels is added to the encoded image.
cv::Mat BandImage(const std::vector<double>& edges, const std::vector<double>& levels, double noise, std::mt19937& rng) {
  auto to_linear = [](double v) {
    const double c = v / 255.0;
    return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
  };
  auto to_srgb = [](double l) { return 255.0 * (l <= 0.0031308 ? 12.92 * l : 1.055 * std::pow(l, 1 / 2.4) - 0.055); };
  cv::Mat img(480, 640, CV_8UC3);
  std::normal_distribution<double> n(0.0, noise);
  std::vector<double> row(640);
  for (int x = 0; x < 640; ++x) {
    double v = 0;
    for (size_t k = 0; k < levels.size(); ++k) {
      const double lo = k == 0 ? -1e9 : edges[k - 1], hi = k == edges.size() ? 1e9 : edges[k];
      v += to_linear(levels[k]) * std::max(0.0, std::min(hi, x + 0.5) - std::max(lo, x - 0.5));
    }
    row[x] = to_srgb(v);
  }
  for (int y = 0; y < 480; ++y)
    for (int x = 0; x < 640; ++x) {
      const auto g = cv::saturate_cast<uchar>(row[x] + (noise > 0 ? n(rng) : 0.0));
      img.at<cv::Vec3b>(y, x) = cv::Vec3b(g, g, g);
    }
  return img;
}

TEST(DoorAxis, SubpixelEdgesAreUnbiasedForAnySubpixelPhase) {
  // Seeded: a door leaf's edge at a random sub-pixel x — leaf, then a dark gap 2–3 px wide, then
  // a brighter frame face (levels random) — in an area-sampled image with noise. The segment
  // fitted to the leaf edge must lie on it within 0.05 px whatever the phase (the Sobel-magnitude
  // parabola used before was off by up to ~0.2 px depending on the phase and the gap).
  std::mt19937 rng(4242);
  std::uniform_real_distribution<double> u(0, 1);
  double worst = 0;
  for (int trial = 0; trial < 24; ++trial) {
    const double x0 = 300 + 10 * u(rng), w = 2.0 + u(rng);
    const double leaf = 100 + 100 * u(rng), gap = leaf - 40 - 40 * u(rng), frame = gap + 40 + 100 * u(rng);
    const cv::Mat img = BandImage({x0, x0 + w}, {leaf, gap, frame}, 1.0, rng);
    double best = 1e9;
    for (const LineSegment2d& s : DetectLineSegments(img)) {
      if (s.Length() < 300 || std::abs(s.Direction().y()) < 0.99) continue;
      const double x = s.a.x() + (s.b.x() - s.a.x()) * (240 - s.a.y()) / (s.b.y() - s.a.y());
      if (std::abs(x - x0) < std::abs(best)) best = x - x0;
    }
    ASSERT_LT(std::abs(best), 1.0) << "trial " << trial << ": no segment on the leaf edge at x = " << x0;
    worst = std::max(worst, std::abs(best));
  }
  EXPECT_LT(worst, 0.05);
}

TEST(DoorAxis, HingeOfRenderedDoorsIsTheLeafEdge) {
  // Regression for the hinge position (issue 6 target: ≤ 10 mm at 1.5 m, default noise). Door
  // scenes rendered like the evaluation's axis rows (camera 1.4–1.6 m from the handle, image noise
  // σ = 1.5 levels, 3×3 pixel-area supersampling), the handle from the truth, on seeds that
  // neither the development (101, 1, 7, 2–29) nor the evaluation (9104, 9106, 9110) uses.
  // The property: the chosen edge is the leaf's own edge, i.e. the chosen left segment passes
  // within 1.5 px of the projected true hinge at handle height (the casing's inner edge lies
  // 3–6 px beyond it). Measured when written: before the fix 4 of these 8 scenes took the casing
  // edge (hinge position median 20.0 mm), after it 1 of 8 (median 10.9 mm; the rest of the error
  // is mostly the renders' 1/3-pixel coverage steps: the same scenes at 8×8 rays are at 1–8 mm).
  int leaf_edge = 0;
  std::vector<double> pos_mm;
  std::string all;
  for (std::uint64_t seed = 40; seed < 48; ++seed) {
    synth::SynthOptions o;
    o.frames = 100;
    o.seed = seed;
    o.sensors.stereo = true;
    o.sequence.enabled = true;
    o.sequence.events = false;
    o.sequence.final_angle_rad = 0.9;
    o.scene.kind = synth::SceneKind::kDoor;
    o.scene.min_distance_m = 1.4;
    o.scene.max_distance_m = 1.6;
    o.scene.glass_probability = 0.0;
    o.render.image_noise_sigma = 1.5;
    o.render.supersample = 3;
    const synth::SynthRig srig = synth::MakeSynthRig(o);
    const synth::SynthFrame fr = synth::RenderSynthFrame(o, srig, 0);
    const ObjectResult& handle = fr.truth.objects->front();
    const DoorResult& door = *fr.truth.door;
    ASSERT_TRUE(handle.box && handle.mp && door.hinge_point && door.hinge_direction);
    HandleObservation h;
    h.ip_img = handle.box->Centre();
    h.ip = *handle.mp;
    h.exclusion_radius_px = 0.5 * std::hypot(handle.box->w, handle.box->h);
    const DoorAxis a = EstimateDoorAxis(srig.rig, fr.left.bgr, fr.right->bgr, h);
    const Line3d truth{*door.hinge_point, door.hinge_direction->normalized()};
    if (!a.ok) {
      pos_mm.push_back(1e9);
      all += "fail ";
      continue;
    }
    // The chosen left segment's x at the row of the projected true hinge point.
    const auto pt = srig.rig.left.Project(truth.point);
    ASSERT_TRUE(pt);
    const LineSegment2d& sl = a.axis_left;
    const double px = std::abs(sl.a.x() + (sl.b.x() - sl.a.x()) * (pt->y() - sl.a.y()) / (sl.b.y() - sl.a.y()) - pt->x());
    leaf_edge += px <= 1.5;
    pos_mm.push_back(1000 * LineDistanceAt(truth, a.axis, truth.point));
    all += std::to_string(pos_mm.back()).substr(0, 5) + " mm/" + std::to_string(px).substr(0, 4) + " px  ";
  }
  std::sort(pos_mm.begin(), pos_mm.end());
  EXPECT_GE(leaf_edge, 7) << all;
  EXPECT_LE(pos_mm[pos_mm.size() / 2], 12.0) << all;
}

TEST(DoorAxis, RefinementOverPairsReducesNoise) {
  std::mt19937 rng(41);
  std::normal_distribution<double> px(0.0, 0.3);
  const Rig rig = test::StereoTestRig();
  const Eigen::Vector3d up(0, -1, 0);
  const Eigen::Vector3d P(-0.4, 0.0, 1.5);
  std::vector<AxisObservation> obs;
  double single_err = 0;
  for (int k = 0; k < 8; ++k) {
    AxisObservation o;
    o.left = Project(rig.left, Eigen::Isometry3d::Identity(), P - 0.8 * up, P + 0.6 * up);
    o.right = Project(*rig.right, *rig.right_from_left, P - 0.8 * up, P + 0.6 * up);
    for (auto* s : {&o.left, &o.right}) {
      s->a += Eigen::Vector2d(px(rng), px(rng));
      s->b += Eigen::Vector2d(px(rng), px(rng));
    }
    const auto pl = PlaneFromImageLine(rig.left, Eigen::Isometry3d::Identity(), o.left.a, o.left.b);
    const auto pr = PlaneFromImageLine(*rig.right, *rig.right_from_left, o.right.a, o.right.b);
    const auto l = IntersectPlanes(*pl, *pr);
    single_err += LineDistanceAt(*l, Line3d{P, up}, P) / 8;
    obs.push_back(o);
  }
  const auto pl = PlaneFromImageLine(rig.left, Eigen::Isometry3d::Identity(), obs[0].left.a, obs[0].left.b);
  const auto pr = PlaneFromImageLine(*rig.right, *rig.right_from_left, obs[0].right.a, obs[0].right.b);
  const Line3d init = *IntersectPlanes(*pl, *pr);
  const Line3d refined = RefineAxisOverPairs(rig, obs, init);
  EXPECT_LT(LineAngle(refined.direction, up), 0.01);
  EXPECT_LT(LineDistanceAt(refined, Line3d{P, up}, P), single_err);
  EXPECT_LT(LineDistanceAt(refined, Line3d{P, up}, P), 0.01);
}

TEST(DoorAxis, StandoffCorrectedNormalIsTheFaceNormal) {
  // Closed door in the plane z = 2, hinge at x = -0.5; the handle 6 cm proud toward the camera.
  const Line3d axis{Eigen::Vector3d(-0.5, 0, 2.0), Eigen::Vector3d(0, -1, 0)};
  const Eigen::Vector3d ip(0.3, 0.1, 2.0 - 0.06);
  const auto raw = DoorNormalAtHandle(axis, ip, 0.0);
  const auto fixed = DoorNormalAtHandle(axis, ip, 0.06);
  ASSERT_TRUE(raw && fixed);
  EXPECT_GT(std::acos(-raw->z()), 0.05);  // Eq. 4 at the proud I_p tilts by atan(0.06/0.8)
  EXPECT_LT(std::acos(std::min(1.0, -fixed->z())), 1e-3);
}

TEST(DoorAxis, FindsTheHingeEdgeInDrawnStereoImages) {
  const Rig rig = test::StereoTestRig();
  // A door leaf (light) on a darker wall: hinge edge at x = -0.45 m, latch edge at +0.35 m, z = 1.5 m.
  auto draw = [&](const PinholeCamera& cam, const Eigen::Isometry3d& T) {
    cv::Mat img(480, 640, CV_8UC3, cv::Scalar(90, 90, 90));
    std::vector<cv::Point> poly;
    for (const Eigen::Vector3d& X : {Eigen::Vector3d(-0.45, -1.0, 1.5), Eigen::Vector3d(0.35, -1.0, 1.5),
                                     Eigen::Vector3d(0.35, 1.0, 1.5), Eigen::Vector3d(-0.45, 1.0, 1.5)}) {
      const Eigen::Vector2d p = *cam.Project(T * X);
      poly.emplace_back(cvRound(p.x() * 16), cvRound(p.y() * 16));
    }
    cv::fillConvexPoly(img, poly, cv::Scalar(200, 210, 220), cv::LINE_AA, 4);
    return img;
  };
  const cv::Mat l = draw(rig.left, Eigen::Isometry3d::Identity()), r = draw(*rig.right, *rig.right_from_left);
  HandleObservation h;
  h.ip = Eigen::Vector3d(0.28, 0.1, 1.44);
  h.ip_img = *rig.left.Project(h.ip);
  h.exclusion_radius_px = 20;
  DoorAxisOptions o;
  o.hinge = HingeSide::kAuto;
  const DoorAxis a = EstimateDoorAxis(rig, l, r, h, o);
  ASSERT_TRUE(a.ok) << a.reason;
  EXPECT_EQ(a.hinge_side, "left");
  EXPECT_LT(LineAngle(a.axis.direction, Eigen::Vector3d(0, -1, 0)), 0.0175);
  EXPECT_GT(a.axis.direction.dot(Eigen::Vector3d(0, -1, 0)), 0.0);  // up
  EXPECT_LT(LineDistanceAt(a.axis, Line3d{Eigen::Vector3d(-0.45, 0, 1.5), Eigen::Vector3d(0, 1, 0)}, a.axis.point), 0.02);
  ASSERT_TRUE(a.normal_at_handle);
  EXPECT_LT(std::acos(std::min(1.0, -a.normal_at_handle->z())), 0.03);
  EXPECT_THROW(ParseHingeSide("up"), std::invalid_argument);
}

}  // namespace
}  // namespace ajar::stereo
