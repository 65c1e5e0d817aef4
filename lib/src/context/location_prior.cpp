#include "ajar/context/location_prior.hpp"

#include <limits>

#include "ajar/core/json_file.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

namespace ajar::context {

void LocationPriorOptions::Validate() const {
  if (grid_cols < 1) throw std::invalid_argument("LocationPriorOptions.grid_cols must be >= 1");
  if (grid_rows < 1) throw std::invalid_argument("LocationPriorOptions.grid_rows must be >= 1");
  if (!(laplace_pseudocount > 0.0))
    throw std::invalid_argument("LocationPriorOptions.laplace_pseudocount must be > 0");
}

namespace {
int Cell(double x, int n) {
  const int i = static_cast<int>(std::floor(std::clamp(x, 0.0, 1.0) * n));
  return std::clamp(i, 0, n - 1);
}
}  // namespace

double LocationPrior::CellProbability(double u, double v) const {
  if (p.empty()) return 1.0 / (static_cast<double>(cols) * rows);
  return p[static_cast<std::size_t>(Cell(v, rows) * cols + Cell(u, cols))];
}

double LocationPrior::DensityRatio(double u, double v) const {
  return CellProbability(u, v) * static_cast<double>(cols) * rows;
}

void LocationPrior::Validate() const {
  if (cols < 1 || rows < 1) throw std::invalid_argument("LocationPrior: cols and rows must be >= 1");
  if (p.size() != static_cast<std::size_t>(cols) * rows)
    throw std::invalid_argument("LocationPrior: p has " + std::to_string(p.size()) + " cells, need cols*rows = " +
                                std::to_string(cols * rows));
  double sum = 0;
  for (double x : p) {
    if (!(x >= 0.0) || !std::isfinite(x)) throw std::invalid_argument("LocationPrior: p has a negative or non-finite cell");
    sum += x;
  }
  if (std::abs(sum - 1.0) > 1e-6) throw std::invalid_argument("LocationPrior: p sums to " + std::to_string(sum) + ", not 1");
}

LocationPrior FitLocationPrior(const std::vector<Eigen::Vector2d>& centres, const LocationPriorOptions& options) {
  options.Validate();
  LocationPrior prior;
  prior.cols = options.grid_cols;
  prior.rows = options.grid_rows;
  prior.laplace_pseudocount = options.laplace_pseudocount;
  prior.samples = static_cast<int>(centres.size());
  const std::size_t n = static_cast<std::size_t>(prior.cols) * prior.rows;
  std::vector<double> counts(n, options.laplace_pseudocount);
  for (const auto& c : centres) counts[static_cast<std::size_t>(Cell(c.y(), prior.rows) * prior.cols + Cell(c.x(), prior.cols))] += 1.0;
  const double total = static_cast<double>(centres.size()) + options.laplace_pseudocount * static_cast<double>(n);
  prior.p.resize(n);
  for (std::size_t i = 0; i < n; ++i) prior.p[i] = counts[i] / total;
  return prior;
}

std::vector<Eigen::Vector2d> ReadYoloCentres(const std::filesystem::path& label_dir, int class_id,
                                             std::vector<std::string>* file_errors) {
  namespace fs = std::filesystem;
  if (!fs::is_directory(label_dir)) throw std::runtime_error(label_dir.string() + ": not a folder of YOLO label files");
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(label_dir))
    if (e.is_regular_file() && e.path().extension() == ".txt") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  std::vector<Eigen::Vector2d> out;
  for (const auto& f : files) {
    std::ifstream in(f);
    std::string line, problem;
    int n = 0;
    std::vector<Eigen::Vector2d> mine;
    while (problem.empty() && std::getline(in, line)) {
      ++n;
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      std::istringstream ss(line);
      double c, cx, cy, w, h;
      if (!(ss >> c >> cx >> cy >> w >> h))
        problem = "expected 'class cx cy w h'";
      else if (!(cx >= 0 && cx <= 1 && cy >= 0 && cy <= 1))
        problem = "centre (cx, cy) must be in [0, 1] (normalised image coordinates)";
      else if (!(w > 0 && h > 0))
        problem = "w and h must be > 0";
      else if (!(c >= 0 && c < 1e6 && c == std::floor(c)))
        problem = "class id must be an integer in 0..999999";
      else if (static_cast<int>(c) == class_id)
        mine.emplace_back(cx, cy);
    }
    if (!problem.empty()) {
      const std::string msg = f.string() + ": line " + std::to_string(n) + ": " + problem;
      if (!file_errors) throw std::runtime_error(msg);
      file_errors->push_back(msg);
      continue;
    }
    out.insert(out.end(), mine.begin(), mine.end());
  }
  return out;
}

void SaveLocationPrior(const LocationPrior& prior, const std::filesystem::path& path) {
  prior.Validate();
  nlohmann::ordered_json j;
  j["schema"] = "ajar/handle_prior/1";
  j["cols"] = prior.cols;
  j["rows"] = prior.rows;
  j["laplace"] = prior.laplace_pseudocount;
  j["samples"] = prior.samples;
  j["p"] = prior.p;
  WriteJsonFile(j, path);
}

LocationPrior LoadLocationPrior(const std::filesystem::path& path) {
  const nlohmann::json j = ReadJsonFile(path);
  auto field = [&](const char* k) -> const nlohmann::json& {
    if (!j.contains(k)) throw std::runtime_error(path.string() + ": field '" + k + "' missing");
    return j.at(k);
  };
  if (field("schema") != "ajar/handle_prior/1")
    throw std::runtime_error(path.string() + ": field 'schema': expected \"ajar/handle_prior/1\"");
  LocationPrior prior;
  try {
    prior.cols = JsonInt(field("cols"), "field 'cols'", 1, 1 << 20);
    prior.rows = JsonInt(field("rows"), "field 'rows'", 1, 1 << 20);
    prior.laplace_pseudocount = j.value("laplace", 1.0);
    prior.samples = j.contains("samples") ? JsonInt(j["samples"], "field 'samples'", 0, std::numeric_limits<int>::max()) : 0;
    prior.p = field("p").get<std::vector<double>>();
    prior.Validate();
  } catch (const std::exception& e) {
    throw std::runtime_error(path.string() + ": " + e.what());
  }
  return prior;
}

double ReweightScore(double score, double ratio) {
  const double s = std::clamp(score, 0.0, 1.0);
  const double num = s * ratio;
  const double den = num + (1.0 - s);
  return den > 0 ? num / den : 0.0;
}

std::vector<Detection> ApplyLocationPrior(const std::vector<Detection>& detections, const LocationPrior& prior,
                                          int width, int height, const std::string& class_name) {
  std::vector<Detection> out = detections;
  for (auto& d : out) {
    if (d.class_name != class_name) continue;
    const Eigen::Vector2d c = d.box.Centre();
    d.score = ReweightScore(d.score, prior.DensityRatio(c.x() / width, c.y() / height));
  }
  return out;
}

void HeightPriorOptions::Validate() const {
  if (!(max_height_m > min_height_m)) throw std::invalid_argument("HeightPriorOptions: max_height_m must exceed min_height_m");
  if (!(min_range_m > 0.0) || !(max_range_m > min_range_m))
    throw std::invalid_argument("HeightPriorOptions: need 0 < min_range_m < max_range_m");
  if (!(floor_ratio > 0.0 && floor_ratio <= 1.0)) throw std::invalid_argument("HeightPriorOptions.floor_ratio must be in (0, 1]");
}

std::optional<double> HeightPriorRatio(const Rig& rig, const Eigen::Vector2d& pixel, const HeightPriorOptions& o,
                                       std::optional<double> range_m) {
  o.Validate();
  if (!rig.camera_height_m) return std::nullopt;
  const Eigen::Vector3d ray = rig.left.UnprojectToRay(pixel);
  const double down = ray.dot(rig.gravity_in_camera.normalized());  // metres of descent per metre of range
  const double h0 = *rig.camera_height_m;
  if (range_m) {
    const double h = h0 - *range_m * down;
    return (h >= o.min_height_m && h <= o.max_height_m) ? 1.0 : o.floor_ratio;
  }
  // Range interval where min_height <= h0 - t·down <= max_height, intersected with [min_range, max_range].
  double lo = o.min_range_m, hi = o.max_range_m;
  if (std::abs(down) < 1e-12) {
    if (h0 < o.min_height_m || h0 > o.max_height_m) return o.floor_ratio;
  } else {
    double a = (h0 - o.max_height_m) / down, b = (h0 - o.min_height_m) / down;
    if (a > b) std::swap(a, b);
    lo = std::max(lo, a);
    hi = std::min(hi, b);
  }
  const double frac = hi > lo ? (hi - lo) / (o.max_range_m - o.min_range_m) : 0.0;
  return o.floor_ratio + (1.0 - o.floor_ratio) * std::clamp(frac, 0.0, 1.0);
}

std::vector<Detection> ApplyHeightPrior(const std::vector<Detection>& detections, const Rig& rig,
                                        const HeightPriorOptions& options, const std::string& class_name) {
  std::vector<Detection> out = detections;
  if (!rig.camera_height_m) return out;
  for (auto& d : out) {
    if (d.class_name != class_name) continue;
    d.score = ReweightScore(d.score, *HeightPriorRatio(rig, d.box.Centre(), options));
  }
  return out;
}

}  // namespace ajar::context
