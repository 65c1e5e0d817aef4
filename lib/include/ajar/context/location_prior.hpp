// Context priors for handle detection (Klingbeil et al. §III-A, DESIGN §3.2.1): a location prior
// over normalised image coordinates and a metric height prior from the rig.
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <optional>
#include <vector>

#include "ajar/core/output.hpp"
#include "ajar/core/rig.hpp"

namespace ajar::context {

/// How FitLocationPrior() builds its grid.
struct LocationPriorOptions {
  int grid_cols = 32;                ///< cells across the image (normalised u in [0,1))
  int grid_rows = 32;                ///< cells down the image (normalised v in [0,1))
  double laplace_pseudocount = 1.0;  ///< added to every cell count (Laplace / add-one smoothing)
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// P(handle centre in cell) over a grid of normalised image coordinates (u = x / width,
/// v = y / height), maximum likelihood with Laplace smoothing (Klingbeil §III-A).
struct LocationPrior {
  int cols = 32;                    ///< grid columns
  int rows = 32;                    ///< grid rows
  double laplace_pseudocount = 1.0; ///< pseudocount used when fitting
  int samples = 0;                  ///< handle centres the grid was fitted on
  std::vector<double> p;            ///< cell probabilities, row-major (rows × cols), sum 1

  /// Probability of the cell holding normalised point (u, v); points outside [0,1]² are clamped.
  double CellProbability(double u, double v) const;
  /// CellProbability relative to a uniform grid (1 = uninformative, > 1 = likelier than average).
  double DensityRatio(double u, double v) const;
  /// Throws std::invalid_argument when the grid is inconsistent (size, negative, sum != 1).
  void Validate() const;
};

/// Fits the prior from handle centres in normalised image coordinates. Zero samples give the
/// uniform grid. Throws std::invalid_argument on bad options.
LocationPrior FitLocationPrior(const std::vector<Eigen::Vector2d>& centres_normalised,
                               const LocationPriorOptions& options = {});

/// Reads the normalised centres (cx, cy) of class `class_id` from every YOLO label file
/// (`class cx cy w h` per line, *.txt) in `label_dir`. A malformed line (too few numbers, a centre
/// outside [0, 1] or not finite, a size <= 0) is "FILE: line N: problem": thrown as
/// std::runtime_error, or, with `file_errors` given, appended there and that whole file skipped
/// (the batch goes on with the other files). Throws when the folder does not exist.
std::vector<Eigen::Vector2d> ReadYoloCentres(const std::filesystem::path& label_dir, int class_id,
                                             std::vector<std::string>* file_errors = nullptr);

/// Writes the prior as JSON (`{"schema": "ajar/handle_prior/1", cols, rows, laplace, samples, p}`).
/// Throws std::runtime_error when the file cannot be written.
void SaveLocationPrior(const LocationPrior& prior, const std::filesystem::path& path);
/// Reads a prior written by SaveLocationPrior(). Throws std::runtime_error naming the file and field.
LocationPrior LoadLocationPrior(const std::filesystem::path& path);

/// Posterior re-weighting of a detection score by a prior density ratio ρ (Klingbeil §III-A):
/// s' = s·ρ / (s·ρ + (1 − s)), i.e. Bayes' rule with the detector score as the likelihood
/// odds and a uniform background. ρ = 1 leaves the score unchanged.
double ReweightScore(double score, double density_ratio);

/// Re-scores detections of class `class_name` (others unchanged) by the location prior at their
/// box centres; `width`/`height` are the image size in pixels. Order is kept.
std::vector<Detection> ApplyLocationPrior(const std::vector<Detection>& detections, const LocationPrior& prior,
                                          int width, int height, const std::string& class_name = "handle");

/// Metric height prior (DESIGN §3.2.1): handles sit `min_height_m`..`max_height_m` above the floor.
struct HeightPriorOptions {
  double min_height_m = 0.8;   ///< lowest plausible handle height above the floor
  double max_height_m = 1.2;   ///< highest plausible handle height above the floor
  double min_range_m = 0.4;    ///< nearest plausible handle distance along the ray
  double max_range_m = 4.0;    ///< farthest plausible handle distance along the ray
  double floor_ratio = 0.05;   ///< density ratio of an implausible ray (never exactly 0)
  /// Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

/// Density ratio of the height prior for the camera ray through `pixel`: the fraction of the
/// plausible range [min_range_m, max_range_m] over which the ray's point lies in the height band,
/// computed from rig.camera_height_m and rig.gravity_in_camera (height(t) = h_cam − t·(v·g)),
/// mapped to [floor_ratio, 1]. When `range_m` is given (depth known) the ratio is 1 inside the
/// band and floor_ratio outside. Returns std::nullopt when the rig has no camera height.
std::optional<double> HeightPriorRatio(const Rig& rig, const Eigen::Vector2d& pixel,
                                       const HeightPriorOptions& options = {},
                                       std::optional<double> range_m = std::nullopt);

/// Re-scores handle detections by the height prior at their box centres (replaces the image
/// prior when the rig knows its height, DESIGN §3.2.1). Detections are returned unchanged when
/// the rig has no camera height.
std::vector<Detection> ApplyHeightPrior(const std::vector<Detection>& detections, const Rig& rig,
                                        const HeightPriorOptions& options = {},
                                        const std::string& class_name = "handle");

}  // namespace ajar::context
