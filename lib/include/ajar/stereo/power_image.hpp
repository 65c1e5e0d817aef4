// Power-image handle segmentation (ARMAR §II-C, Eq. 1–3): power image, blobs, their feature
// vectors, rejection ranges, left/right matching and the interest point I_p.
// Images: OpenCV CV_8UC3 BGR at this edge (STYLE habit 8); results are Eigen. Pixels follow
// DESIGN §2 ((0,0) = centre of the top-left pixel).
#pragma once

#include <Eigen/Core>
#include <optional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "ajar/core/rig.hpp"

namespace ajar::stereo {

/// Parameters of the power image and its binarisation (ARMAR Eq. 1 and the "linear
/// normalisation and adaptive thresholding" that follows it).
struct PowerImageOptions {
  int exponent_n = 3;               ///< n of Eq. 1: I_φ = (I_χᵀ I_χ)^n (>= 1)
  /// How the power image is binarised (ARMAR: "linear normalisation and adaptive thresholding").
  enum class Threshold {
    /// ARMAR literally: t = max(min_threshold, mean + threshold_sigma · σ) of I_φ / max I_φ over
    /// the region. One specular highlight sets max I_φ, so on metal handles only the highlight
    /// stripe survives (fragmented blobs).
    kPeakRelative,
    /// Beyond the paper (default): the threshold is set on the colour distance
    /// d = |I_χ| (8-bit levels; I_φ = (d²/3·255²)^n is monotonic in d, so this is a threshold on
    /// I_φ): t_d = max(min_contrast, min(Otsu(d), median(d) + robust_k · 1.4826 · MAD(d))) of the region.
    kRobust,
  };
  Threshold threshold = Threshold::kRobust;
  double threshold_sigma = 2.5;     ///< kPeakRelative: σ multiplier
  double min_threshold = 0.15;      ///< kPeakRelative: floor of the threshold, normalised power
  double robust_k = 4.0;            ///< kRobust: MAD multiplier (robust σ units of the region's colour distance)
  double min_contrast = 12.0;       ///< kRobust: lowest colour distance of a handle pixel, 8-bit levels
  /// Binary closing of the thresholded mask with a (2r+1)² square, pixels (fills the dark
  /// reflection stripes of chrome bars). 0 = none.
  int close_radius_px = 1;
  /// Hysteresis thresholding (beyond the paper; Canny's two thresholds applied to the power
  /// image): pixels above `hysteresis_low_ratio` × the threshold's colour distance join the mask
  /// where they connect (8-neighbour) to a pixel above the threshold. A handle shaded along its
  /// length (a vertical bar lit from above) stays one blob instead of its lit part alone, whose
  /// midpoint would sit high. 0 = one threshold (the paper), else in (0, 1).
  double hysteresis_low_ratio = 0.0;
  /// Blob geometry (centroid, covariance M_Bk of Eq. 2, ends) with uniform pixel weights instead
  /// of the power (beyond the paper: a highlight otherwise pulls the centroid and makes the two
  /// views' ends inconsistent). The energy density δ always uses the power.
  bool uniform_moments = true;
  /// Regions whose brightest pixel has less than this absolute normalised power
  /// ((I_χᵀ I_χ / 3·255²)^n) hold no handle (covered camera, dark ROI).
  double min_peak_power = 1e-6;
  /// Beyond the paper: apply Eq. 1 to I_χ − median colour of the searched region, so dark
  /// (black, bronze) handles on light doors stand out as well as bright metal on dark furniture.
  /// false = Eq. 1 on the raw colour (ARMAR's bright-metal assumption).
  bool subtract_background = true;
  /// Beyond the paper: each blob end lies on the centre line of the blob's outer quarter at that
  /// end (mean coordinate across the main axis) instead of on the main axis through the whole
  /// blob's centroid (false): a lever's rosette and neck pull that line off the lever's tip.
  bool ends_on_local_centre_line = true;
  /// The blob's ends and its end quarters (centre line, width) leave out pixels below half the
  /// blob's mean contrast (partly covered boundary pixels). true: only pixels on the blob's
  /// boundary (a 4-neighbour outside the blob) are left out, so a whole dim face of a two-tone
  /// handle (a flat lever's shaded side below its lit top face) still counts; false: every pixel
  /// below half contrast is left out, which moves the end onto the lit face (development seed 60:
  /// the tip 5 px above the bar's centre line, M_p 11 mm high).
  bool half_contrast_boundary_only = true;
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// Rejection ranges of the feature vector F(B_k) = [δ, ω, σ1/σ2] (ARMAR Eq. 3).
struct BlobRanges {
  double min_area_px = 15.0;            ///< ω lower bound, pixels
  double max_area_px = 20000.0;         ///< ω upper bound, pixels
  /// δ lower bound: mean normalised power of the blob [0,1]. Open by default: the power is
  /// normalised to the region's peak, which a specular highlight sets.
  double min_energy_density = 0.0;
  double min_eigen_ratio = 1.5;         ///< σ1/σ2 lower bound (elongation; 1 = round; a lever seen end-on is ≈ 2)
  double max_eigen_ratio = 400.0;       ///< σ1/σ2 upper bound
  /// Blobs with more than this many pixels per √ω on the rim of the searched region (circle or
  /// image border) are rejected ("border"): walls, leaf edges and casings run through the region,
  /// a handle lies inside it. <= 0 disables.
  double max_rim_px_per_sqrt_area = 0.5;
  /// Whether pixels on the image border count as rim pixels for max_rim_px_per_sqrt_area (true,
  /// default: the image border is a rim like the region's circle). false (beyond the paper; the
  /// tracker's prediction-gated pass, HandleTrackerOptions::predicted_gate_image_border): only the
  /// searched circle's rim counts, so a handle cut by the image border stays a candidate.
  bool image_border_is_rim = true;
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// A blob B_k of the binarised power image and its ARMAR features.
struct PowerBlob {
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();  ///< power-weighted centroid, pixels
  double area_px = 0.0;               ///< ω: pixel count
  double energy_density = 0.0;        ///< δ: Σ I_φ / ω (normalised power)
  double eigen_ratio = 1.0;           ///< σ1/σ2 of the power-weighted covariance M_Bk (Eq. 2)
  Eigen::Vector2d main_axis = Eigen::Vector2d::UnitX();  ///< e1 of M_Bk, unit (sign arbitrary)
  double sigma1_px = 0.0, sigma2_px = 0.0;  ///< square roots of the eigenvalues, pixels
  /// Extreme points along ±main_axis: the mean projection of the blob pixels within 1 px of the
  /// extreme (sub-pixel refined), on the centre line of the outer quarter at that end
  /// (PowerImageOptions::ends_on_local_centre_line). end_plus is along +main_axis.
  Eigen::Vector2d end_plus = Eigen::Vector2d::Zero(), end_minus = Eigen::Vector2d::Zero();
  /// Moment ends centroid ± √(3 σ1²)·e1 (exact for a uniform bar): sub-pixel and consistent
  /// between the two views, so their left/right difference is the disparity of the ends.
  Eigen::Vector2d moment_end_plus = Eigen::Vector2d::Zero(), moment_end_minus = Eigen::Vector2d::Zero();
  Eigen::Vector3d mean_bgr = Eigen::Vector3d::Zero();  ///< mean colour of the blob's pixels (appearance)
  /// RMS distance of the blob's pixel colours from mean_bgr, 8-bit levels (the appearance's spread:
  /// highlights and shading across a metal handle).
  double colour_spread = 0.0;
  /// Width across the main axis over the outer quarter of the length at each end (√12 · σ of the
  /// perpendicular coordinate), pixels: the lever's own thickness at its tip.
  double width_plus_px = 0.0, width_minus_px = 0.0;
  int rim_px = 0;                     ///< pixels on the rim of the searched region
  /// Of rim_px, the pixels on the searched circle's rim (not the image border): > 0 when the
  /// circle cuts the blob, whose ends are then the circle's, not the object's.
  int circle_rim_px = 0;
  bool accepted = false;              ///< passed the rejection ranges
  std::string rejected_by;            ///< which range rejected it ("area", "energy_density", "eigen_ratio", "border")
};

/// A circular search region (ARMAR §III-B: fixed radius around the prediction) or, with
/// radius <= 0, the whole image.
struct SearchRegion {
  Eigen::Vector2d centre_px = Eigen::Vector2d::Zero();
  double radius_px = 0.0;
};

/// Normalised power image (ARMAR Eq. 1) of a BGR image restricted to `roi`, CV_32FC1 of the
/// ROI's size, values (I_χᵀI_χ / 3·255²)^n ∈ [0,1] with I_χ = colour − `background_bgr`
/// (zero for the paper's raw Eq. 1).
cv::Mat PowerImage(const cv::Mat& bgr, const cv::Rect& roi, int exponent_n,
                   const Eigen::Vector3d& background_bgr = Eigen::Vector3d::Zero());

/// Per-channel median colour (B, G, R) of `roi` (every `step`-th pixel both ways).
Eigen::Vector3d MedianColour(const cv::Mat& bgr, const cv::Rect& roi, int step = 2);

/// Beyond the paper: a colour gate on the binarised power image. Only pixels whose colour lies
/// within `max_dist_levels` (Euclidean, 8-bit BGR) of `bgr` stay in the mask, so a handle of a
/// known colour separates from an adjacent region of another colour that also stands out from the
/// background (the room behind an open leaf's edge). Used by the tracker to re-segment with the
/// learned handle colour (HandleTrackerOptions::reacquire_by_colour).
struct ColourGate {
  Eigen::Vector3d bgr = Eigen::Vector3d::Zero();  ///< reference colour, 8-bit BGR
  double max_dist_levels = 40.0;                  ///< largest colour distance kept, 8-bit levels
  /// > 0: the binarisation threshold t_d (kRobust) is lowered to at most this fraction of the
  /// gate colour's distance from the region's background, so a handle of the known colour is kept
  /// when a stronger contrast in the same region (a dark leaf edge against a light wall) set the
  /// adaptive threshold above the handle's own contrast; the gate then removes the other colours.
  /// 0 = the adaptive threshold alone. Never below PowerImageOptions::min_contrast.
  double contrast_fraction = 0.0;
  /// > 0: a pixel also stays when its chromaticity (B, G, R) / (B + G + R) lies within this
  /// Euclidean distance of the gate colour's and B + G + R >= chroma_min_sum: shading scales the
  /// three channels alike, so a handle turned into brighter light keeps its chromaticity while
  /// its BGR distance leaves max_dist_levels. 0 = the BGR distance alone.
  double chroma_max = 0.0;
  double chroma_min_sum = 60.0;  ///< see chroma_max, 8-bit levels
  /// > 0: a pixel within max_dist_levels still leaves the mask when its chromaticity lies
  /// farther than this from the gate colour's (both sums >= chroma_min_sum): a dark handle and a
  /// dark surface of another hue next to it (a black lever against a brown door stop, 52 levels
  /// apart) lie within a BGR radius set by the handle's own spread, but not within each other's
  /// hue. 0 = the BGR distance alone.
  double chroma_reject = 0.0;
};

/// Segments the blobs of one image inside `region`: power image, linear normalisation,
/// adaptive threshold, connected components (8-connected), features and rejection ranges.
/// Returns every blob (accepted or not), sorted by decreasing area·δ. Empty when the region has
/// no bright pixel (covered camera). Throws std::invalid_argument unless bgr is CV_8UC3.
/// `background_bgr` overrides the region's median colour (the tracker passes the left region's
/// to the right image so both views are segmented alike); `contrast_threshold` likewise overrides
/// the kRobust threshold t_d (8-bit levels), and `used_threshold`, when given, receives it.
/// `gate`, when given, removes the pixels of other colours from the mask before the closing
/// (ColourGate); the threshold is still computed over the whole region.
std::vector<PowerBlob> FindPowerBlobs(const cv::Mat& bgr, const SearchRegion& region,
                                      const PowerImageOptions& power = {}, const BlobRanges& ranges = {},
                                      const std::optional<Eigen::Vector3d>& background_bgr = std::nullopt,
                                      const std::optional<double>& contrast_threshold = std::nullopt,
                                      double* used_threshold = nullptr, const std::optional<ColourGate>& gate = std::nullopt);

/// The pixel rectangle of a search region clipped to the image (the whole image for radius <= 0).
cv::Rect SearchRegionRect(const cv::Mat& image, const SearchRegion& region);

/// Options of the left/right blob matching (ARMAR §II-C).
struct StereoMatchOptions {
  double k_min = 0.95;                  ///< |e1(B_k)·e1(B_m)| > K_min (axes within acos(K_min))
  /// K_min is only checked when both blobs are at least this elongated (σ1/σ2; a rounder blob's e1 is ill-defined).
  double k_min_eigen_ratio = 3.0;
  double max_epipolar_px = 4.0;         ///< centroid distance from the epipolar line, pixels
  double min_depth_m = 0.2;             ///< triangulated centroid depth range, metres
  double max_depth_m = 4.0;
  double max_area_ratio = 2.5;          ///< areas of a pair within this factor
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// A matched left/right blob pair.
struct BlobMatch {
  int left = -1, right = -1;   ///< indices into the blob lists
  double k = 0.0;              ///< K(B_k, B_m) = |e1·e1|
  double epipolar_px = 0.0;    ///< epipolar distance of the centroids
  double score = 0.0;          ///< lower is better
};

/// Matches accepted left and right blobs by principal-axis agreement (K_min) and the epipolar
/// constraint (ARMAR §II-C). Returns the mutually best pairs, best first.
std::vector<BlobMatch> MatchBlobs(const Rig& rig, const std::vector<PowerBlob>& left,
                                  const std::vector<PowerBlob>& right, const StereoMatchOptions& options = {});

/// The interest point I_p of a blob (ARMAR §II-C): its pixel farthest along the main axis in
/// the direction opposite to Γ_R (the image direction from the door centre toward the hinge
/// axis), i.e. where e·Γ_R is most negative. Also returns the other end (toward Γ_R).
struct InterestPoint {
  Eigen::Vector2d ip_px = Eigen::Vector2d::Zero();     ///< I_p (latch-side end)
  Eigen::Vector2d other_px = Eigen::Vector2d::Zero();  ///< the end toward the hinge
  Eigen::Vector2d ip_moment_px = Eigen::Vector2d::Zero(), other_moment_px = Eigen::Vector2d::Zero();  ///< the moment ends
};
/// See InterestPoint. For a round blob (knob) the centroid is returned for both.
InterestPoint BlobInterestPoint(const PowerBlob& blob, const Eigen::Vector2d& gamma_r_img, double min_eigen_ratio = 1.5);

}  // namespace ajar::stereo
