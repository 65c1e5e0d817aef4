#include "ajar/core/laser.hpp"
#include "../common/format.hpp"
#include "ajar/core/atomic_file.hpp"

#include "ajar/core/json_file.hpp"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

namespace ajar {

bool LaserScan::Valid(std::size_t i) const {
  if (i >= ranges_m.size()) return false;
  const double r = ranges_m[i];
  return std::isfinite(r) && r >= range_min_m && r <= range_max_m && r > 0.0 && r <= kMaxLaserRangeM;
}

std::vector<Eigen::Vector2d> LaserScan::PointsInLaser() const {
  std::vector<Eigen::Vector2d> pts;
  pts.reserve(ranges_m.size());
  for (std::size_t i = 0; i < ranges_m.size(); ++i) {
    if (!Valid(i)) continue;
    const double a = AngleRad(i);
    pts.emplace_back(ranges_m[i] * std::cos(a), ranges_m[i] * std::sin(a));
  }
  return pts;
}

namespace {

double ParseNumber(const std::string& s, const std::filesystem::path& path, int line, const char* what) {
  std::size_t used = 0;
  const std::string t = [&] {
    std::size_t b = s.find_first_not_of(" \t\r"), e = s.find_last_not_of(" \t\r");
    return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
  }();
  if (t == "nan" || t == "NaN" || t == "inf" || t == "-inf" || t == "") {
    if (t.empty()) throw std::runtime_error(path.string() + ": line " + std::to_string(line) + ": empty " + what);
    return t == "-inf" ? -std::numeric_limits<double>::infinity()
                       : (t == "inf" ? std::numeric_limits<double>::infinity() : std::numeric_limits<double>::quiet_NaN());
  }
  double v = 0;
  try {
    v = std::stod(t, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != t.size())
    throw std::runtime_error(path.string() + ": line " + std::to_string(line) + ": " + what + " is not a number: '" + t + "'");
  return v;
}

LaserScan LoadCsv(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path.string() + ": cannot open");
  std::vector<double> angles, ranges;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.empty() || line[0] == '#' || line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const auto comma = line.find(',');
    if (comma == std::string::npos)
      throw std::runtime_error(path.string() + ": line " + std::to_string(n) + ": expected 'angle_rad,range_m'");
    const std::string a = line.substr(0, comma), r = line.substr(comma + 1);
    if (angles.empty() && ranges.empty() && a.find("angle") != std::string::npos) continue;  // header
    angles.push_back(ParseNumber(a, path, n, "angle_rad"));
    if (!std::isfinite(angles.back()))
      throw std::runtime_error(path.string() + ": line " + std::to_string(n) + ": angle_rad must be finite");
    ranges.push_back(ParseNumber(r, path, n, "range_m"));
  }
  if (ranges.empty()) throw std::runtime_error(path.string() + ": empty scan (no 'angle_rad,range_m' lines)");
  LaserScan scan;
  scan.angle_min_rad = angles.front();
  scan.angle_increment_rad = angles.size() > 1 ? (angles.back() - angles.front()) / static_cast<double>(angles.size() - 1) : 0.0;
  for (std::size_t i = 1; i < angles.size(); ++i) {
    const double expect = scan.AngleRad(i);
    if (std::abs(angles[i] - expect) > 1e-4 + 1e-3 * std::abs(scan.angle_increment_rad))
      throw std::runtime_error(path.string() + ": angles are not evenly spaced (entry " + std::to_string(i) + ": " +
                               detail::Num(angles[i]) + " rad, expected " + detail::Num(expect) + ")");
  }
  scan.ranges_m = std::move(ranges);
  return scan;
}

LaserScan LoadJson(const std::filesystem::path& path) {
  const nlohmann::json j = ReadJsonFile(path);
  auto num = [&](const char* key, bool required, double def) {
    if (!j.contains(key) || j[key].is_null()) {
      if (required) throw std::runtime_error(path.string() + ": field '" + key + "': missing");
      return def;
    }
    if (!j[key].is_number()) throw std::runtime_error(path.string() + ": field '" + key + "': not a number");
    return j[key].get<double>();
  };
  if (!j.is_object()) throw std::runtime_error(path.string() + ": expected a JSON object");
  LaserScan scan;
  scan.angle_min_rad = num("angle_min", true, 0);
  scan.angle_increment_rad = num("angle_increment", true, 0);
  scan.range_min_m = num("range_min", false, 0.0);
  scan.range_max_m = num("range_max", false, 1e9);
  if (!j.contains("ranges")) throw std::runtime_error(path.string() + ": field 'ranges': missing");
  if (!j["ranges"].is_array()) throw std::runtime_error(path.string() + ": field 'ranges': not an array");
  for (std::size_t i = 0; i < j["ranges"].size(); ++i) {
    const auto& r = j["ranges"][i];
    if (r.is_null()) scan.ranges_m.push_back(std::numeric_limits<double>::quiet_NaN());
    else if (r.is_number()) scan.ranges_m.push_back(r.get<double>());
    else throw std::runtime_error(path.string() + ": field 'ranges[" + std::to_string(i) + "]': not a number");
  }
  if (scan.ranges_m.empty()) throw std::runtime_error(path.string() + ": field 'ranges': empty scan");
  return scan;
}

// The scan geometry a real scanner can have (LoadLaserScan's doc).
LaserScan Checked(LaserScan scan, const std::filesystem::path& path) {
  constexpr double kTurn = 2.0 * 3.14159265358979323846;
  auto bad = [&](const char* field, const std::string& why) {
    throw std::runtime_error(path.string() + ": field '" + field + "': " + why);
  };
  if (!(std::abs(scan.angle_min_rad) <= kTurn)) bad("angle_min", detail::Num(scan.angle_min_rad) + " rad is not in [-2 pi, 2 pi]");
  const double n = static_cast<double>(scan.ranges_m.size());
  if (n > 1) {
    const double inc = std::abs(scan.angle_increment_rad);
    if (!(inc > 0.0 && inc <= kTurn)) bad("angle_increment", detail::Num(scan.angle_increment_rad) + " rad is 0 or not in [-2 pi, 2 pi]");
    if (inc * (n - 1) > kTurn * (1.0 + 1e-6))
      bad("angle_increment", std::to_string(static_cast<long long>(n)) + " beams of " + detail::Num(scan.angle_increment_rad) +
                                 " rad span more than one turn");
  }
  if (!(scan.range_min_m >= 0.0 && std::isfinite(scan.range_min_m))) bad("range_min", "must be finite and >= 0");
  if (!(scan.range_max_m > scan.range_min_m)) bad("range_max", "must be above range_min");
  return scan;
}

}  // namespace

LaserScan LoadLaserScan(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw std::runtime_error(path.string() + ": file not found");
  if (std::filesystem::file_size(path, ec) == 0) throw std::runtime_error(path.string() + ": file is empty");
  const std::string ext = path.extension().string();
  if (ext == ".json") return Checked(LoadJson(path), path);
  if (ext == ".csv" || ext == ".txt") return Checked(LoadCsv(path), path);
  throw std::runtime_error(path.string() + ": unknown scan format '" + ext + "' (expected .csv or .json)");
}

void SaveLaserScanCsv(const LaserScan& scan, const std::filesystem::path& path) {
  WriteFileAtomically(path, [&](std::ostream& out) {
    out << "angle_rad,range_m\n" << std::setprecision(9);
    for (std::size_t i = 0; i < scan.ranges_m.size(); ++i) {
      out << scan.AngleRad(i) << ',';
      if (scan.Valid(i)) out << scan.ranges_m[i];
      else out << "nan";
      out << '\n';
    }
  });
}

}  // namespace ajar
