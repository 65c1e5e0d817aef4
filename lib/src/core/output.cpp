#include "ajar/core/output.hpp"
#include "ajar/core/json_file.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <iostream>
#include <stdexcept>
#include <type_traits>

namespace ajar {

using Json = nlohmann::ordered_json;

double IoU(const Box2d& a, const Box2d& b) {
  const double x1 = std::max(a.x, b.x), y1 = std::max(a.y, b.y);
  const double x2 = std::min(a.x + a.w, b.x + b.w), y2 = std::min(a.y + a.h, b.y + b.h);
  const double inter = std::max(0.0, x2 - x1) * std::max(0.0, y2 - y1);
  const double uni = a.Area() + b.Area() - inter;
  return uni > 0 ? std::clamp(inter / uni, 0.0, 1.0) : 0.0;
}

Eigen::Isometry3d PoseWithCovariance::Isometry() const {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = orientation.normalized().toRotationMatrix();
  T.translation() = position;
  return T;
}

PoseWithCovariance PoseWithCovariance::FromIsometry(const Eigen::Isometry3d& T, std::string frame_id) {
  PoseWithCovariance p;
  p.frame_id = std::move(frame_id);
  p.position = T.translation();
  p.orientation = Eigen::Quaterniond(T.linear()).normalized();
  return p;
}

namespace {

// ---------------------------------------------------------------------------------------------
// File names that are not UTF-8 (issue 37). JSON text is UTF-8, and nlohmann's dump would turn
// each invalid byte into U+FFFD: the line would not name the real file. Such a byte b is written
// as the escape \udcXX instead (a lone low surrogate, "surrogateescape": Python's json.loads
// accepts it and os.fsencode() gives the original bytes back), and ReadJsonl maps it back.
// Internally the byte (always >= 0x80) travels as the private-use code point U+10FF00 + b (valid
// UTF-8 F4 8F BE|BF xx); a real name holding such a code point has its bytes escaped too, so the
// mapping stays one to one.

bool IsEscapeCodePoint(const unsigned char* p, std::size_t left) {
  return left >= 4 && p[0] == 0xF4 && p[1] == 0x8F && (p[2] == 0xBE || p[2] == 0xBF) && (p[3] & 0xC0) == 0x80;
}

// Length of the valid UTF-8 sequence at p (RFC 3629: no overlongs, no surrogates, <= U+10FFFF), 0 if invalid.
std::size_t Utf8Length(const unsigned char* p, std::size_t left) {
  const unsigned char c = p[0];
  if (c < 0x80) return 1;
  auto cont = [&](std::size_t i) { return i < left && (p[i] & 0xC0) == 0x80; };
  if (c >= 0xC2 && c <= 0xDF) return cont(1) ? 2 : 0;
  if (c >= 0xE0 && c <= 0xEF) {
    if (!cont(1) || !cont(2)) return 0;
    if ((c == 0xE0 && p[1] < 0xA0) || (c == 0xED && p[1] >= 0xA0)) return 0;
    return 3;
  }
  if (c >= 0xF0 && c <= 0xF4) {
    if (!cont(1) || !cont(2) || !cont(3)) return 0;
    if ((c == 0xF0 && p[1] < 0x90) || (c == 0xF4 && p[1] >= 0x90)) return 0;
    return 4;
  }
  return 0;
}

// Each byte that is not part of valid UTF-8 (or of an escape code point) -> U+10FF00 + byte.
bool EscapeInvalidUtf8(std::string& s) {
  bool changed = false;
  std::string out;
  const auto* p = reinterpret_cast<const unsigned char*>(s.data());
  for (std::size_t i = 0; i < s.size();) {
    const std::size_t n = Utf8Length(p + i, s.size() - i);
    if (n > 0 && !IsEscapeCodePoint(p + i, s.size() - i)) {
      out.append(s, i, n);
      i += n;
      continue;
    }
    const std::size_t bytes = n > 0 ? n : 1;  // an escape code point's own bytes are escaped one by one
    for (std::size_t k = 0; k < bytes; ++k) {
      const unsigned b = p[i + k];  // U+10FF00 + b = F4 8F (BC | b >> 6) (80 | b & 3F)
      out += static_cast<char>(0xF4);
      out += static_cast<char>(0x8F);
      out += static_cast<char>(0xBC | (b >> 6));
      out += static_cast<char>(0x80 | (b & 0x3F));
    }
    i += bytes;
    changed = true;
  }
  if (changed) s = std::move(out);
  return changed;
}

// Escape code points back to their bytes.
void UnescapeBytes(std::string& s) {
  if (s.find('\xF4') == std::string::npos) return;
  std::string out;
  const auto* p = reinterpret_cast<const unsigned char*>(s.data());
  for (std::size_t i = 0; i < s.size();) {
    if (IsEscapeCodePoint(p + i, s.size() - i)) {
      out += static_cast<char>(((p[i + 2] & 0x03) << 6) | (p[i + 3] & 0x3F));
      i += 4;
    } else {
      out += s[i++];
    }
  }
  s = std::move(out);
}

template <class J, class F>
void ForEachString(J& j, const F& f) {
  using Ref = std::conditional_t<std::is_const_v<J>, const std::string&, std::string&>;
  if (j.is_string()) f(j.template get_ref<Ref>());
  else if (j.is_object() || j.is_array())
    for (auto& v : j) ForEachString(v, f);
}

// The dumped line with each escape code point (as UTF-8 in the text) written as \udcXX.
std::string DumpLine(const Json& j) {
  bool any = false;
  Json copy;
  const Json* src = &j;
  // Only lines with a string that is not valid UTF-8 pay for a copy.
  {
    bool invalid = false;
    ForEachString(j, [&](const std::string& s) {
      const auto* p = reinterpret_cast<const unsigned char*>(s.data());
      for (std::size_t i = 0; i < s.size() && !invalid;) {
        const std::size_t n = Utf8Length(p + i, s.size() - i);
        if (n == 0 || IsEscapeCodePoint(p + i, s.size() - i)) invalid = true;
        i += n > 0 ? n : 1;
      }
    });
    if (invalid) {
      copy = j;
      ForEachString(copy, [&](std::string& s) { any |= EscapeInvalidUtf8(s); });
      src = &copy;
    }
  }
  std::string line = src->dump(-1, ' ', false, Json::error_handler_t::replace);
  if (!any) return line;
  std::string out;
  const auto* p = reinterpret_cast<const unsigned char*>(line.data());
  static const char* hex = "0123456789abcdef";
  for (std::size_t i = 0; i < line.size();) {
    if (IsEscapeCodePoint(p + i, line.size() - i)) {
      const unsigned b = ((p[i + 2] & 0x03) << 6) | (p[i + 3] & 0x3F);
      out += "\\udc";
      out += hex[b >> 4];
      out += hex[b & 15];
      i += 4;
    } else {
      out += line[i++];
    }
  }
  return out;
}

// A line's \udcXX escapes (XX >= 80, not after a high surrogate) -> the escape code point's
// UTF-16 pair \udbff\udfXX, which nlohmann parses (it rejects lone surrogates).
std::string PrepareLine(const std::string& line) {
  if (line.find("\\udc") == std::string::npos && line.find("\\uDC") == std::string::npos) return line;
  std::string out;
  for (std::size_t i = 0; i < line.size();) {
    if (line[i] == '\\' && i + 5 < line.size() && line[i + 1] == 'u' && (line[i + 2] == 'd' || line[i + 2] == 'D') &&
        (line[i + 3] == 'c' || line[i + 3] == 'C') && std::isxdigit(static_cast<unsigned char>(line[i + 4])) &&
        std::isxdigit(static_cast<unsigned char>(line[i + 5])) && std::string("89abcdefABCDEF").find(line[i + 4]) != std::string::npos) {
      // Not the second half of a pair: the text before is not a \ud800-\udbff escape.
      const bool after_high = out.size() >= 6 && out[out.size() - 6] == '\\' && out[out.size() - 5] == 'u' &&
                              (out[out.size() - 4] == 'd' || out[out.size() - 4] == 'D') &&
                              std::string("89abAB").find(out[out.size() - 3]) != std::string::npos;
      if (!after_high) {
        out += "\\udbff\\udf";
        out += line[i + 4];
        out += line[i + 5];
        i += 6;
        continue;
      }
    }
    // Copy an escape pair as a unit so that "\\\\udc80" (an escaped backslash) is not read as an escape.
    if (line[i] == '\\' && i + 1 < line.size()) {
      out += line[i];
      out += line[i + 1];
      i += 2;
      continue;
    }
    out += line[i++];
  }
  return out;
}

// Non-finite numbers are not valid JSON; DESIGN §5 says unknown is null.
Json Num(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

template <int N>
Json Vec(const Eigen::Matrix<double, N, 1>& v) {
  Json a = Json::array();
  for (int i = 0; i < N; ++i) a.push_back(Num(v[i]));
  return a;
}

[[noreturn]] void Bad(const std::string& field, const std::string& why) {
  throw std::runtime_error("field '" + field + "': " + why);
}

double GetNum(const Json& j, const std::string& field) {
  if (!j.is_number()) Bad(field, "expected a number");
  return j.get<double>();
}

/// A whole number in 0..INT_MAX (a frame index, an image side): converting a larger or fractional
/// double to int is undefined behaviour (found by fuzz/fuzz_jsonl.cpp: "frame": 1.1e54).
int GetCount(const Json& j, const std::string& field) {
  GetNum(j, field);
  return JsonInt(j, "field '" + field + "'", 0, std::numeric_limits<int>::max());  // Bad()'s wording
}

template <int N>
Eigen::Matrix<double, N, 1> GetVec(const Json& j, const std::string& field) {
  if (!j.is_array() || j.size() != static_cast<std::size_t>(N)) Bad(field, "expected an array of " + std::to_string(N) + " numbers");
  Eigen::Matrix<double, N, 1> v;
  for (int i = 0; i < N; ++i) v[i] = j[i].is_null() ? std::nan("") : GetNum(j[i], field + "[" + std::to_string(i) + "]");
  return v;
}

template <int N>
void OptVec(const Json& j, const char* key, std::optional<Eigen::Matrix<double, N, 1>>& out, const std::string& where) {
  if (j.contains(key) && !j[key].is_null()) out = GetVec<N>(j[key], where + key);
}

std::optional<std::string> OptStr(const Json& j, const char* key, const std::string& where) {
  if (!j.contains(key) || j[key].is_null()) return std::nullopt;
  if (!j[key].is_string()) Bad(where + key, "expected a string");
  return j[key].get<std::string>();
}

Box2d BoxFromJson(const Json& j, const std::string& field) {
  const Eigen::Vector4d v = GetVec<4>(j, field);
  return {v[0], v[1], v[2], v[3]};
}

PoseWithCovariance PoseFromJson(const Json& j, const std::string& field) {
  if (!j.is_object()) Bad(field, "expected an object");
  PoseWithCovariance p;
  if (auto f = OptStr(j, "frame_id", field + ".")) p.frame_id = *f;
  if (!j.contains("position")) Bad(field + ".position", "missing");
  if (!j.contains("orientation")) Bad(field + ".orientation", "missing");
  p.position = GetVec<3>(j["position"], field + ".position");
  const Eigen::Vector4d q = GetVec<4>(j["orientation"], field + ".orientation");
  p.orientation = Eigen::Quaterniond(q[3], q[0], q[1], q[2]);
  if (j.contains("covariance") && !j["covariance"].is_null()) {
    const Json& c = j["covariance"];
    if (!c.is_array() || c.size() != 36) Bad(field + ".covariance", "expected 36 numbers");
    Eigen::Matrix<double, 6, 6> m;
    for (int r = 0; r < 6; ++r)
      for (int k = 0; k < 6; ++k) m(r, k) = c[6 * r + k].is_null() ? std::nan("") : GetNum(c[6 * r + k], field + ".covariance");
    p.covariance = m;
  }
  return p;
}

// Keys this reader maps into struct fields; everything else of an object goes to `extra`.
bool IsObjectKey(const std::string& k) {
  static const char* keys[] = {"class", "score", "box", "p1_img", "p2_img", "ip_img", "turn", "p1", "p2", "v1", "ip",
                               "mp", "handle_axis", "source", "status", "reason", "task_frame", "ends", "type", "visible"};
  for (const char* key : keys)
    if (k == key) return true;
  return false;
}

}  // namespace

Json ToJson(const Box2d& b) { return Json::array({Num(b.x), Num(b.y), Num(b.w), Num(b.h)}); }

Json ToJson(const PoseWithCovariance& p) {
  Json j;
  j["frame_id"] = p.frame_id;
  j["position"] = Vec<3>(p.position);
  const Eigen::Quaterniond q = p.orientation.normalized();
  j["orientation"] = Json::array({Num(q.x()), Num(q.y()), Num(q.z()), Num(q.w())});
  if (p.covariance) {
    Json c = Json::array();
    for (int r = 0; r < 6; ++r)
      for (int k = 0; k < 6; ++k) c.push_back(Num((*p.covariance)(r, k)));
    j["covariance"] = c;
  } else {
    j["covariance"] = nullptr;
  }
  return j;
}

Json ToJson(const Detection& d) {
  Json j;
  j["class"] = d.class_name;
  j["score"] = Num(d.score);
  j["box"] = ToJson(d.box);
  return j;
}

Json ToJson(const ObjectResult& o) {
  Json j;
  j["class"] = o.class_name;
  if (o.score) j["score"] = Num(*o.score);
  if (o.box) j["box"] = ToJson(*o.box);
  if (o.p1_img) j["p1_img"] = Vec<2>(*o.p1_img);
  if (o.p2_img) j["p2_img"] = Vec<2>(*o.p2_img);
  if (o.ip_img) j["ip_img"] = Vec<2>(*o.ip_img);
  if (o.turn) j["turn"] = o.turn->empty() ? Json(nullptr) : Json(*o.turn);
  if (o.p1) j["p1"] = Vec<3>(*o.p1);
  if (o.p2) j["p2"] = Vec<3>(*o.p2);
  if (o.v1) j["v1"] = Vec<3>(*o.v1);
  if (o.ip) j["ip"] = Vec<3>(*o.ip);
  if (o.mp) j["mp"] = Vec<3>(*o.mp);
  if (o.handle_axis) j["handle_axis"] = Vec<3>(*o.handle_axis);
  if (o.ends) j["ends"] = Json::array({Vec<3>((*o.ends)[0]), Vec<3>((*o.ends)[1])});
  if (o.type) j["type"] = *o.type;
  if (o.visible) j["visible"] = Num(*o.visible);
  if (o.source) j["source"] = *o.source;
  if (o.status) j["status"] = *o.status;
  if (o.reason) j["reason"] = *o.reason;
  if (o.task_frame) j["task_frame"] = ToJson(*o.task_frame);
  for (const auto& [k, v] : o.extra.items()) j[k] = v;
  return j;
}

Json ToJson(const DoorResult& d) {
  Json j;
  j["hinge_point"] = d.hinge_point ? Vec<3>(*d.hinge_point) : Json(nullptr);
  j["hinge_direction"] = d.hinge_direction ? Vec<3>(*d.hinge_direction) : Json(nullptr);
  j["plane"] = d.plane ? Vec<4>(*d.plane) : Json(nullptr);
  j["angle_rad"] = d.angle_rad ? Num(*d.angle_rad) : Json(nullptr);
  if (d.normal_at_handle) j["normal_at_handle"] = Vec<3>(*d.normal_at_handle);
  for (const auto& [k, v] : d.extra.items()) j[k] = v;
  return j;
}

Json ToJson(const FrameResult& f) {
  Json j;
  j["schema"] = kSchema;
  if (f.frame) j["frame"] = *f.frame;
  j["image"] = f.image;
  if (f.width) j["width"] = *f.width;
  if (f.height) j["height"] = *f.height;
  j["error"] = f.error ? Json(*f.error) : Json(nullptr);
  if (f.detections) {
    Json a = Json::array();
    for (const auto& d : *f.detections) a.push_back(ToJson(d));
    j["detections"] = a;
  }
  if (f.objects) {
    Json a = Json::array();
    for (const auto& o : *f.objects) a.push_back(ToJson(o));
    j["objects"] = a;
  }
  if (f.door) j["door"] = ToJson(*f.door);
  if (f.camera_from_world) {
    PoseWithCovariance p = PoseWithCovariance::FromIsometry(*f.camera_from_world, "camera");
    Json c = ToJson(p);
    c.erase("covariance");
    c["frame_id"] = "world";
    j["camera_from_world"] = c;
  }
  for (const auto& [k, v] : f.extra.items()) j[k] = v;
  return j;
}

FrameResult FrameFromJson(const Json& j) {
  if (!j.is_object()) Bad("<line>", "expected a JSON object");
  if (!j.contains("schema") || j["schema"] != kSchema)
    Bad("schema", std::string("expected \"") + kSchema + "\"" + (j.contains("schema") ? ", got " + j["schema"].dump() : ", missing"));
  FrameResult f;
  if (!j.contains("image") || !j["image"].is_string()) Bad("image", "missing or not a string");
  f.image = j["image"].get<std::string>();
  if (j.contains("frame") && !j["frame"].is_null()) f.frame = GetCount(j["frame"], "frame");
  if (j.contains("width") && !j["width"].is_null()) f.width = GetCount(j["width"], "width");
  if (j.contains("height") && !j["height"].is_null()) f.height = GetCount(j["height"], "height");
  f.error = OptStr(j, "error", "");
  if (j.contains("detections") && !j["detections"].is_null()) {
    if (!j["detections"].is_array()) Bad("detections", "expected an array");
    f.detections.emplace();
    for (std::size_t i = 0; i < j["detections"].size(); ++i) {
      const Json& d = j["detections"][i];
      const std::string w = "detections[" + std::to_string(i) + "].";
      Detection det;
      det.class_name = OptStr(d, "class", w).value_or("");
      if (!d.contains("score")) Bad(w + "score", "missing");
      det.score = GetNum(d["score"], w + "score");
      if (!d.contains("box")) Bad(w + "box", "missing");
      det.box = BoxFromJson(d["box"], w + "box");
      f.detections->push_back(det);
    }
  }
  if (j.contains("objects") && !j["objects"].is_null()) {
    if (!j["objects"].is_array()) Bad("objects", "expected an array");
    f.objects.emplace();
    for (std::size_t i = 0; i < j["objects"].size(); ++i) {
      const Json& o = j["objects"][i];
      const std::string w = "objects[" + std::to_string(i) + "].";
      if (!o.is_object()) Bad("objects[" + std::to_string(i) + "]", "expected an object");
      ObjectResult r;
      r.class_name = OptStr(o, "class", w).value_or("handle");
      if (o.contains("score") && !o["score"].is_null()) r.score = GetNum(o["score"], w + "score");
      if (o.contains("box") && !o["box"].is_null()) r.box = BoxFromJson(o["box"], w + "box");
      OptVec<2>(o, "p1_img", r.p1_img, w);
      OptVec<2>(o, "p2_img", r.p2_img, w);
      OptVec<2>(o, "ip_img", r.ip_img, w);
      if (o.contains("turn")) r.turn = o["turn"].is_null() ? std::string() : OptStr(o, "turn", w).value();
      OptVec<3>(o, "p1", r.p1, w);
      OptVec<3>(o, "p2", r.p2, w);
      OptVec<3>(o, "v1", r.v1, w);
      OptVec<3>(o, "ip", r.ip, w);
      OptVec<3>(o, "mp", r.mp, w);
      OptVec<3>(o, "handle_axis", r.handle_axis, w);
      r.source = OptStr(o, "source", w);
      r.status = OptStr(o, "status", w);
      r.reason = OptStr(o, "reason", w);
      r.type = OptStr(o, "type", w);
      if (o.contains("visible") && !o["visible"].is_null()) r.visible = GetNum(o["visible"], w + "visible");
      if (o.contains("ends") && !o["ends"].is_null()) {
        if (!o["ends"].is_array() || o["ends"].size() != 2) Bad(w + "ends", "expected two points");
        r.ends = std::array<Eigen::Vector3d, 2>{GetVec<3>(o["ends"][0], w + "ends[0]"), GetVec<3>(o["ends"][1], w + "ends[1]")};
      }
      if (o.contains("task_frame") && !o["task_frame"].is_null()) r.task_frame = PoseFromJson(o["task_frame"], w + "task_frame");
      for (const auto& [k, v] : o.items())
        if (!IsObjectKey(k)) r.extra[k] = v;
      f.objects->push_back(std::move(r));
    }
  }
  if (j.contains("door") && !j["door"].is_null()) {
    const Json& d = j["door"];
    if (!d.is_object()) Bad("door", "expected an object");
    DoorResult door;
    OptVec<3>(d, "hinge_point", door.hinge_point, "door.");
    OptVec<3>(d, "hinge_direction", door.hinge_direction, "door.");
    OptVec<3>(d, "normal_at_handle", door.normal_at_handle, "door.");
    OptVec<4>(d, "plane", door.plane, "door.");
    if (d.contains("angle_rad") && !d["angle_rad"].is_null()) door.angle_rad = GetNum(d["angle_rad"], "door.angle_rad");
    for (const auto& [k, v] : d.items())
      if (k != "hinge_point" && k != "hinge_direction" && k != "normal_at_handle" && k != "plane" && k != "angle_rad")
        door.extra[k] = v;
    f.door = door;
  }
  if (j.contains("camera_from_world") && !j["camera_from_world"].is_null())
    f.camera_from_world = PoseFromJson(j["camera_from_world"], "camera_from_world").Isometry();
  static const char* known[] = {"schema", "image", "frame", "width", "height", "error", "detections", "objects", "door", "camera_from_world"};
  for (const auto& [k, v] : j.items()) {
    bool is_known = false;
    for (const char* key : known) is_known |= (k == key);
    if (!is_known) f.extra[k] = v;
  }
  return f;
}

JsonlWriter::JsonlWriter(const std::filesystem::path& path) {
  if (path == "-") {
    to_stdout_ = true;
    return;
  }
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path());
  path_ = path;
  file_.open(path, std::ios::out | std::ios::trunc);
  if (!file_) throw std::runtime_error(path.string() + ": cannot open for writing");
}

void JsonlWriter::Write(const FrameResult& frame) { WriteJson(ToJson(frame)); }

void JsonlWriter::WriteJson(const Json& j) {
  const std::string line = DumpLine(j);
  if (to_stdout_) {
    std::cout << line << '\n' << std::flush;
    // A full device or a closed pipe: say so instead of exiting 0 with nothing written.
    if (!std::cout) throw std::runtime_error("stdout: write failed (disk full or closed pipe?)");
  } else {
    file_ << line << '\n';
    file_.flush();
    if (!file_) throw std::runtime_error(path_.string() + ": write failed (disk full?)");
  }
}

std::vector<FrameResult> ReadJsonl(const std::filesystem::path& path, std::vector<std::string>* line_errors) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path.string() + ": cannot open");
  std::vector<FrameResult> out;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    try {
      Json j = Json::parse(PrepareLine(line));
      ForEachString(j, [](std::string& s) { UnescapeBytes(s); });
      out.push_back(FrameFromJson(j));
    } catch (const std::exception& e) {
      std::string message = path.string() + ": line " + std::to_string(n) + ": " + e.what();
      if (!line_errors) throw std::runtime_error(message);
      line_errors->push_back(std::move(message));
    }
  }
  return out;
}

}  // namespace ajar
