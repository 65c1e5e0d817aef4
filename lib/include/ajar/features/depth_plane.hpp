// Door plane from a registered depth image (KMR iiwa §II-D, DESIGN §3.5): a mask half as wide
// and twice as high as the handle box directly above it, back-projected and fitted with a RANSAC
// plane (PCL SACSegmentation, SACMODEL_PLANE) refined on its inliers.
#pragma once

#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "ajar/core/camera.hpp"
#include "ajar/core/output.hpp"
#include "ajar/features/door_plane.hpp"

namespace ajar::features {

/// Options of FitDoorPlaneFromDepth().
struct DepthPlaneOptions {
  double mask_width_ratio = 0.5;       ///< mask width / box width (KMR iiwa: half as wide)
  double mask_height_ratio = 2.0;      ///< mask height / box height (KMR iiwa: twice as high)
  double min_mask_px = 36.0;           ///< smallest mask side, pixels (a narrow mask tilts the normal; chosen on fitting seed 103)
  double ransac_threshold_m = 0.003;   ///< RANSAC inlier distance (KMR iiwa: ≈ 3 mm)
  /// The threshold grows with the depth noise: max(ransac_threshold_m, factor · σ(z)) with
  /// σ(z) = depth_noise_per_m · z² (Kinect-like noise); 0 keeps the fixed threshold.
  double noise_threshold_factor = 2.5;
  double depth_noise_per_m = 1.4e-3;   ///< depth noise model σ(z) = k z², metres per metre²
  int ransac_iterations = 200;         ///< RANSAC iterations
  int max_points = 800;                ///< mask pixels are subsampled on a regular grid to at most this many
  int min_valid_points = 40;           ///< fewer valid depth pixels in the mask → "holes" / "glass"
  double min_valid_fraction = 0.3;     ///< valid / mask pixels below this → "holes" / "glass"
  int min_inliers = 30;                ///< fewer plane inliers → failure
  double min_inlier_fraction = 0.5;    ///< inliers / valid points below this → "not planar"
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// Result of FitDoorPlaneFromDepth(): the plane, or a status and reason.
struct DepthPlaneFit {
  bool ok = false;
  std::string reason;          ///< empty when ok, e.g. "mask has 12 valid depth pixels of 400 (glass or holes)"
  DoorPlane plane;
  Box2d mask;                  ///< the mask used, pixels (clipped to the image)
  int mask_px = 0;             ///< pixels in the mask (after subsampling)
  int valid_px = 0;            ///< of those with a valid depth
  double threshold_m = 0.0;    ///< RANSAC threshold used
};

/// The mask M(x, y, h, w) of KMR iiwa §II-D: half as wide, twice as high, directly above the box
/// (same centre column), clipped to the image. May be empty when the box touches the top.
Box2d PlaneMaskAboveBox(const Box2d& handle_box, int width, int height, const DepthPlaneOptions& options = {});

/// The mask actually used: PlaneMaskAboveBox(), except for clearly vertical handles (h > 1.5 w,
/// vertical bar pulls, whose "twice as high above" would leave a cabinet door) where the same mask
/// is turned 90° and put beside the handle, on the side of the front's centre (or of the image
/// centre). When the front's box is known the mask is clipped to it (2 px inside), unless that
/// leaves less than a quarter of the mask. Extension of KMR iiwa §II-D.
Box2d PlaneMaskForHandle(const Box2d& handle_box, const std::optional<Box2d>& front_box, int width, int height,
                         const DepthPlaneOptions& options = {});

/// Fallback masks when the first one shows no usable door surface (a pulled-out drawer's top, a
/// cabinet edge): the same mask mirrored below the box, then beside it left and right (each as
/// wide as the box, as high as twice the box), clipped like PlaneMaskForHandle(). First entry =
/// PlaneMaskForHandle().
std::vector<Box2d> PlaneMaskCandidates(const Box2d& handle_box, const std::optional<Box2d>& front_box, int width,
                                       int height, const DepthPlaneOptions& options = {});

/// Fits the door plane on the depth pixels of one mask (pixels). Same failures as below.
DepthPlaneFit FitDoorPlaneInMask(const cv::Mat& depth_m, const PinholeCamera& camera, const Box2d& mask,
                                 const DepthPlaneOptions& options = {});

/// Fits the door plane from a CV_32F metres depth image (NaN = invalid) registered to `camera`,
/// on the mask of PlaneMaskForHandle(). Failures (mask outside the image, glass / holes, too few
/// inliers, not planar) come back with ok = false and a reason. Throws std::invalid_argument on a
/// wrong image type or bad options.
DepthPlaneFit FitDoorPlaneFromDepth(const cv::Mat& depth_m, const PinholeCamera& camera, const Box2d& handle_box,
                                    const DepthPlaneOptions& options = {},
                                    const std::optional<Box2d>& front_box = std::nullopt);

/// Refines a door plane on a larger support (extension of KMR iiwa §II-D's refit on inliers): the
/// depth pixels of `region` (pixels, subsampled to 4 × max_points) that lie within the fit's
/// threshold of `plane` and outside `exclude` (the handle box), least squares, twice. A small
/// mask above a drawer handle fixes the normal poorly; the whole front around it fixes it well.
/// Returns std::nullopt when fewer than min_inliers pixels support it.
std::optional<DoorPlane> RefineDoorPlane(const cv::Mat& depth_m, const PinholeCamera& camera, const DoorPlane& plane,
                                         const Box2d& region, const Box2d& exclude, const DepthPlaneOptions& options = {});

}  // namespace ajar::features
