#include "ajar/pcd/pcd_io.hpp"

#include <pcl/conversions.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <array>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "ajar/core/image_io.hpp"
#include "../common/pcl_log.hpp"

namespace ajar {

namespace {

// What CheckPcdHeader read.
struct PcdHeader {
  std::vector<std::string> fields, types;
  std::vector<long long> sizes, counts;
  long long points = 0;          // WIDTH x HEIGHT
  std::string data;              // ascii | binary | binary_compressed
  std::size_t header_bytes = 0;  // where the data starts
};

// The PCD header checked by ajar before PCL reads anything: PCL 1.13 trusts it, and a fuzzed
// `COUNT 555555555552` made it allocate gigabytes, `SIZE 4 2 4` overflow a buffer (fuzz/fuzz_pcd.cpp).
PcdHeader CheckPcdHeader(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot open");
  auto bad = [&](const std::string& key, const std::string& why) {
    throw std::runtime_error(path.string() + ": PCD header " + key + ": " + why);
  };
  std::vector<std::string> fields, sizes, types, counts;
  long long width = -1, height = 1, points = -1;
  std::string data;
  auto integer = [&](const std::string& key, const std::string& tok, long long lo, long long hi) {
    std::size_t used = 0;
    long long v = 0;
    try {
      v = std::stoll(tok, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != tok.size() || v < lo || v > hi)
      bad(key, "'" + tok.substr(0, 40) + "' is not an integer in " + std::to_string(lo) + ".." + std::to_string(hi));
    return v;
  };
  std::string line;
  std::vector<std::string> seen;
  std::size_t header_bytes = 0;
  for (int n = 0; n < 64 && data.empty() && std::getline(in, line); ++n) {
    header_bytes += line.size() + 1;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    for (const char c : line)
      if (static_cast<unsigned char>(c) < 0x20 && c != '\t')
        throw std::runtime_error(path.string() + ": PCD header line " + std::to_string(n + 1) + " holds a control byte (not a PCD file?)");
    std::istringstream ss(line);
    std::string key;
    if (!(ss >> key) || key[0] == '#') continue;
    // PCL 1.13 takes any word that starts with a key for that key ("FIELDSxyz" is FIELDS, a fuzzed
    // header had three) and skips lines it does not know: only the exact keys pass here.
    static const std::vector<std::string> kKeys = {"VERSION", "FIELDS", "COLUMNS", "SIZE", "TYPE", "COUNT",
                                                   "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS", "DATA"};
    if (std::find(kKeys.begin(), kKeys.end(), key) == kKeys.end())
      throw std::runtime_error(path.string() + ": PCD header line " + std::to_string(n + 1) + ": unknown key '" +
                               key.substr(0, 40) + "' (expected one of VERSION FIELDS SIZE TYPE COUNT WIDTH HEIGHT "
                               "VIEWPOINT POINTS DATA)");
    if (key == "COLUMNS") key = "FIELDS";  // PCL's old name of FIELDS
    // A key given twice: PCL 1.13 mixes the two (a fuzzed file with two FIELDS lines and a 2-byte
    // float made readBodyASCII free memory it never allocated).
    if (std::find(seen.begin(), seen.end(), key) != seen.end()) bad(key, "given twice");
    seen.push_back(key);
    std::vector<std::string> toks;
    for (std::string t; ss >> t && toks.size() <= 1000;) toks.push_back(t);
    if (toks.size() > 1000) bad(key, "more than 1000 entries");
    if (key == "FIELDS") fields = toks;
    else if (key == "SIZE") sizes = toks;
    else if (key == "TYPE") types = toks;
    else if (key == "COUNT") counts = toks;
    else if (key == "WIDTH" && toks.size() == 1) width = integer(key, toks[0], 1, 1000000000);
    else if (key == "HEIGHT" && toks.size() == 1) height = integer(key, toks[0], 1, 1000000000);
    else if (key == "POINTS" && toks.size() == 1) points = integer(key, toks[0], 1, 1000000000000LL);
    else if (key == "DATA" && toks.size() == 1) data = toks[0];
    else if (key == "WIDTH" || key == "HEIGHT" || key == "POINTS" || key == "DATA") bad(key, "expects one value");
  }
  if (data.empty()) throw std::runtime_error(path.string() + ": cannot read PCD (no DATA line in the header)");
  if (data != "ascii" && data != "binary" && data != "binary_compressed") bad("DATA", "'" + data.substr(0, 40) + "' is not ascii, binary or binary_compressed");
  if (fields.empty()) bad("FIELDS", "missing");
  if (width < 0) bad("WIDTH", "missing");
  if (sizes.size() != fields.size() || types.size() != fields.size() || (!counts.empty() && counts.size() != fields.size()))
    bad("SIZE/TYPE/COUNT", "must have one entry per field (" + std::to_string(fields.size()) + ")");
  PcdHeader h;
  h.fields = fields;
  h.types = types;
  long long record = 0;
  for (std::size_t i = 0; i < fields.size(); ++i) {
    const long long size = integer("SIZE", sizes[i], 1, 8);
    if (size != 1 && size != 2 && size != 4 && size != 8) bad("SIZE", sizes[i] + " is not 1, 2, 4 or 8");
    if (types[i] != "I" && types[i] != "U" && types[i] != "F") bad("TYPE", "'" + types[i].substr(0, 10) + "' is not I, U or F");
    if (types[i] == "F" && size != 4 && size != 8) bad("SIZE", "a float field (TYPE F) must have SIZE 4 or 8, not " + sizes[i]);
    const long long count = counts.empty() ? 1 : integer("COUNT", counts[i], 1, 100000);
    h.sizes.push_back(size);
    h.counts.push_back(count);
    record += size * count;
  }
  const long long n = width * height;
  if (points >= 0 && points != n) bad("POINTS", std::to_string(points) + " is not WIDTH x HEIGHT = " + std::to_string(n));
  if (n > DefaultMaxImagePixels())
    bad("WIDTH x HEIGHT", std::to_string(n) + " points is above the limit of " + std::to_string(DefaultMaxImagePixels()));
  if (data == "binary") {
    std::error_code ec;
    const auto file_bytes = static_cast<long long>(std::filesystem::file_size(path, ec));
    if (ec || file_bytes - static_cast<long long>(header_bytes) < n * record)
      throw std::runtime_error(path.string() + ": PCD binary data is shorter than " + std::to_string(n) + " points of " +
                               std::to_string(record) + " bytes (truncated file?)");
  }
  h.points = n;
  h.data = data;
  h.header_bytes = header_bytes;
  return h;
}

// The x, y, z columns of a point line (the index of each axis's value), checked as LoadPcd's rules.
std::array<std::size_t, 3> XyzColumns(const PcdHeader& h, const std::filesystem::path& path) {
  std::array<std::size_t, 3> col{};
  const char* axes[3] = {"x", "y", "z"};
  for (int a = 0; a < 3; ++a) {
    std::size_t at = 0;
    bool found = false;
    for (std::size_t i = 0; i < h.fields.size() && !found; ++i) {
      if (h.fields[i] == axes[a]) {
        if (h.types[i] != "F" || h.sizes[i] != 4 || h.counts[i] != 1)
          throw std::runtime_error(path.string() + ": PCD field '" + axes[a] + "' must be one 4-byte float (SIZE 4, TYPE F, COUNT 1)");
        col[a] = at;
        found = true;
      }
      at += static_cast<std::size_t>(h.counts[i]);
    }
    if (!found) throw std::runtime_error(path.string() + ": PCD has no '" + std::string(axes[a]) + "' field");
  }
  return col;
}

// DATA ascii, read here rather than by PCL: PCL 1.13's readBodyASCII corrupted the heap on a
// malformed body behind a valid header (ASan bad-free, found by fuzz/fuzz_pcd.cpp twice), and the
// format is one line of numbers per point. Every line must hold one value per field element;
// fewer or more lines than WIDTH x HEIGHT are an error.
Eigen::Matrix3Xd ReadAsciiPcd(const std::filesystem::path& path, const PcdHeader& h) {
  const std::array<std::size_t, 3> col = XyzColumns(h, path);
  std::size_t per_line = 0;
  for (long long c : h.counts) per_line += static_cast<std::size_t>(c);
  std::ifstream in(path, std::ios::binary);
  in.seekg(static_cast<std::streamoff>(h.header_bytes));
  Eigen::Matrix3Xd pts(3, static_cast<Eigen::Index>(h.points));
  Eigen::Index kept = 0;
  long long read = 0, line_no = 0;
  std::vector<double> v(per_line);
  for (std::string line; std::getline(in, line);) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    auto where = [&] { return path.string() + ": PCD data line " + std::to_string(line_no) + ": "; };
    if (read == h.points) throw std::runtime_error(where() + "more points than WIDTH x HEIGHT = " + std::to_string(h.points));
    const char* p = line.c_str();
    for (std::size_t k = 0; k < per_line; ++k) {
      while (*p == ' ' || *p == '\t') ++p;
      char* end = nullptr;
      v[k] = std::strtod(p, &end);
      if (end == p || (*end != '\0' && *end != ' ' && *end != '\t'))
        throw std::runtime_error(where() + "expected " + std::to_string(per_line) + " numbers, value " + std::to_string(k + 1) +
                                 " is not a number");
      p = end;
    }
    while (*p == ' ' || *p == '\t') ++p;
    if (*p != '\0') throw std::runtime_error(where() + "more than " + std::to_string(per_line) + " values");
    ++read;
    // As the 4-byte float fields hold them; a value beyond float's range (whose conversion would
    // be undefined) or not finite drops the point, as a NaN point in a binary file does.
    Eigen::Vector3d q;
    bool finite = true;
    for (int a = 0; a < 3; ++a) {
      const double d = v[col[a]];
      finite = finite && std::isfinite(d) && std::abs(d) <= static_cast<double>(std::numeric_limits<float>::max());
      q[a] = finite ? static_cast<double>(static_cast<float>(d)) : 0.0;
    }
    if (finite) pts.col(kept++) = q;
  }
  if (read < h.points)
    throw std::runtime_error(path.string() + ": PCD data holds " + std::to_string(read) + " of WIDTH x HEIGHT = " +
                             std::to_string(h.points) + " points (truncated file?)");
  pts.conservativeResize(3, kept);
  return pts;
}

// DATA binary, read here too: PCL 1.13's readBodyBinary crashed (SIGSEGV) on a fuzzed file whose
// header passed every check (fuzz/fuzz_pcd.cpp). The body is WIDTH x HEIGHT records of the fields
// in order, little-endian; CheckPcdHeader made sure the file holds them all.
Eigen::Matrix3Xd ReadBinaryPcd(const std::filesystem::path& path, const PcdHeader& h) {
  XyzColumns(h, path);  // x, y, z present, 4-byte floats
  std::size_t record = 0;
  std::array<std::size_t, 3> offset{};
  const char* axes[3] = {"x", "y", "z"};
  for (std::size_t i = 0; i < h.fields.size(); ++i) {
    for (int a = 0; a < 3; ++a)
      if (h.fields[i] == axes[a]) offset[a] = record;
    record += static_cast<std::size_t>(h.sizes[i] * h.counts[i]);
  }
  std::ifstream in(path, std::ios::binary);
  in.seekg(static_cast<std::streamoff>(h.header_bytes));
  std::vector<char> data(record * static_cast<std::size_t>(h.points));
  if (!in.read(data.data(), static_cast<std::streamsize>(data.size())))
    throw std::runtime_error(path.string() + ": PCD binary data is shorter than " + std::to_string(h.points) + " points");
  Eigen::Matrix3Xd pts(3, static_cast<Eigen::Index>(h.points));
  Eigen::Index kept = 0;
  for (long long i = 0; i < h.points; ++i) {
    Eigen::Vector3f p;
    for (int a = 0; a < 3; ++a) std::memcpy(&p[a], data.data() + static_cast<std::size_t>(i) * record + offset[a], sizeof(float));
    if (p.allFinite()) pts.col(kept++) = p.cast<double>();
  }
  pts.conservativeResize(3, kept);
  return pts;
}

}  // namespace

Eigen::Matrix3Xd LoadPcd(const std::filesystem::path& path) {
  RequireReadableFile(path);
  detail::ApplyPclLogLevel();  // also for SavePcd's PCL calls after a load
  const PcdHeader header = CheckPcdHeader(path);
  if (header.data == "ascii") return ReadAsciiPcd(path, header);
  if (header.data == "binary") return ReadBinaryPcd(path, header);
  // binary_compressed (LZF): PCL's reader.
  // Read the untyped blob first so a file without x/y/z is an error, not a silent cloud of zeros.
  pcl::PCLPointCloud2 blob;
  pcl::PCDReader reader;
  int rc = -1;
  try {
    // The header first: PCL 1.13's read() goes on after a header it could not parse and crashes
    // (SIGSEGV on a text file named .pcd), so read() runs only on a header that parsed, has x y z
    // fields and points.
    Eigen::Vector4f origin;
    Eigen::Quaternionf orientation;
    int version = 0, data_type = 0;
    unsigned int data_idx = 0;
    if (reader.readHeader(path.string(), blob, origin, orientation, version, data_type, data_idx) < 0)
      throw std::runtime_error(path.string() + ": cannot read PCD (not a PCD header)");
    if (blob.fields.empty() || static_cast<std::uint64_t>(blob.width) * blob.height == 0)
      throw std::runtime_error(path.string() + ": PCD header declares no fields or no points");
    blob = pcl::PCLPointCloud2{};
    rc = reader.read(path.string(), blob);
  } catch (const std::runtime_error&) {
    throw;
  } catch (const std::exception& e) {
    throw std::runtime_error(path.string() + ": cannot read PCD: " + e.what());
  }
  if (rc < 0) throw std::runtime_error(path.string() + ": cannot read PCD (corrupt header or data)");
  // x, y, z must be single 4-byte floats inside the point record, and the data must hold every
  // point: pcl::fromPCLPointCloud2 copies 4 bytes per axis without checking (a header declaring
  // `SIZE 4 2 4` overflowed the buffer, found by fuzz/fuzz_pcd.cpp).
  for (const char* axis : {"x", "y", "z"}) {
    const auto it = std::find_if(blob.fields.begin(), blob.fields.end(), [&](const pcl::PCLPointField& f) { return f.name == axis; });
    if (it == blob.fields.end()) throw std::runtime_error(path.string() + ": PCD has no '" + axis + "' field");
    if (it->datatype != pcl::PCLPointField::FLOAT32 || it->count != 1)
      throw std::runtime_error(path.string() + ": PCD field '" + axis + "' must be one 4-byte float (SIZE 4, TYPE F, COUNT 1)");
    if (static_cast<std::uint64_t>(it->offset) + 4 > blob.point_step)
      throw std::runtime_error(path.string() + ": PCD field '" + axis + "' lies outside the point record (SIZE entries wrong?)");
  }
  if (blob.data.size() < static_cast<std::uint64_t>(blob.point_step) * blob.width * blob.height)
    throw std::runtime_error(path.string() + ": PCD data holds fewer bytes than WIDTH x HEIGHT points");
  pcl::PointCloud<pcl::PointXYZ> cloud;
  pcl::fromPCLPointCloud2(blob, cloud);
  Eigen::Matrix3Xd pts(3, static_cast<Eigen::Index>(cloud.size()));
  Eigen::Index n = 0;
  for (const auto& p : cloud.points)
    if (std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z)) pts.col(n++) = Eigen::Vector3d(p.x, p.y, p.z);
  pts.conservativeResize(3, n);
  return pts;
}

void SavePcd(const Eigen::Matrix3Xd& points, const std::filesystem::path& path) {
  pcl::PointCloud<pcl::PointXYZ> cloud;
  cloud.reserve(points.cols());
  for (Eigen::Index i = 0; i < points.cols(); ++i)
    cloud.emplace_back(static_cast<float>(points(0, i)), static_cast<float>(points(1, i)), static_cast<float>(points(2, i)));
  if (pcl::io::savePCDFileBinary(path.string(), cloud) < 0) throw std::runtime_error(path.string() + ": cannot write PCD");
}

}  // namespace ajar
