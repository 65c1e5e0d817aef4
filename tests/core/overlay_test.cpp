// Picture helpers (issue 35): labels never cover each other, stay in the image, and the marks grow
// with the image.
#include "ajar/core/overlay.hpp"

#include <gtest/gtest.h>

#include <random>

namespace ajar {
namespace {

TEST(LabelLayout, PlacedLabelsNeverOverlapAndStayInTheImageOnRandomClutter) {
  std::mt19937 rng(35);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 100; ++trial) {
    const cv::Size image(200 + static_cast<int>(u(rng) * 1800), 150 + static_cast<int>(u(rng) * 1200));
    const OverlayStyle style = OverlayStyle::For(image);
    LabelLayout layout(image);
    std::vector<cv::Rect> placed;
    const int n = 1 + static_cast<int>(u(rng) * 40);  // up to 40 boxes piled on each other
    for (int i = 0; i < n; ++i) {
      const int w = 5 + static_cast<int>(u(rng) * image.width / 3), h = 5 + static_cast<int>(u(rng) * image.height / 3);
      const cv::Rect box(static_cast<int>(u(rng) * (image.width - w)), static_cast<int>(u(rng) * (image.height - h)), w, h);
      if (const auto r = layout.Place(box, LabelSize("handle 0.87", style))) placed.push_back(*r);
    }
    ASSERT_EQ(static_cast<int>(placed.size()) + layout.dropped(), n);
    for (std::size_t a = 0; a < placed.size(); ++a) {
      EXPECT_EQ(placed[a] & cv::Rect(0, 0, image.width, image.height), placed[a]) << "outside the image";
      for (std::size_t b = a + 1; b < placed.size(); ++b) EXPECT_EQ((placed[a] & placed[b]).area(), 0) << a << " " << b;
    }
    if (n <= 3) EXPECT_EQ(layout.dropped(), 0) << "a few boxes always get their labels";
  }
}

TEST(OverlayStyle, MarksGrowWithTheImage) {
  const OverlayStyle small = OverlayStyle::For({480, 360}), big = OverlayStyle::For({4000, 3000});
  EXPECT_GE(small.thickness, 1);
  EXPECT_GT(big.thickness, small.thickness);
  EXPECT_GT(big.font_scale, small.font_scale);
  EXPECT_GT(big.marker_px, small.marker_px);
  EXPECT_NEAR(big.min_axis_px, 0.07 * 5000, 1e-9);
}

}  // namespace
}  // namespace ajar
