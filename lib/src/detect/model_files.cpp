#include "model_files.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

namespace ajar::detail {

// ---------------------------------------------------------------------------------------------
// ONNX graph input shape (a minimal protobuf reader: ModelProto.graph.input[*].type.tensor_type.shape)

namespace {

class ProtoReader {
 public:
  ProtoReader(const std::uint8_t* p, std::size_t n) : p_(p), end_(p + n) {}
  bool Done() const { return p_ >= end_; }
  bool Varint(std::uint64_t& v) {
    v = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      if (p_ >= end_) return false;
      const std::uint8_t b = *p_++;
      v |= static_cast<std::uint64_t>(b & 0x7f) << shift;
      if (!(b & 0x80)) return true;
    }
    return false;
  }
  // Reads a field key; for wire type 2 also its payload. Skips other payloads.
  bool Next(int& field, int& wire, ProtoReader& payload, std::uint64_t& value) {
    std::uint64_t key;
    if (!Varint(key)) return false;
    field = static_cast<int>(key >> 3);
    wire = static_cast<int>(key & 7);
    switch (wire) {
      case 0: return Varint(value);
      case 1: return Skip(8);
      case 5: return Skip(4);
      case 2: {
        std::uint64_t len;
        if (!Varint(len) || len > static_cast<std::uint64_t>(end_ - p_)) return false;
        payload = ProtoReader(p_, len);
        p_ += len;
        return true;
      }
      default: return false;
    }
  }
  std::string String() const { return std::string(reinterpret_cast<const char*>(p_), end_ - p_); }

 private:
  bool Skip(std::size_t n) {
    if (static_cast<std::size_t>(end_ - p_) < n) return false;
    p_ += n;
    return true;
  }
  const std::uint8_t* p_;
  const std::uint8_t* end_;
};

// Parses ValueInfoProto {1: name, 2: TypeProto {1: Tensor {2: TensorShapeProto {1: Dimension {1: value, 2: param}}}}}.
std::optional<OnnxInput> ParseValueInfo(ProtoReader r) {
  OnnxInput in;
  int f, w;
  std::uint64_t v;
  ProtoReader sub(nullptr, 0);
  bool has_shape = false;
  while (!r.Done()) {
    if (!r.Next(f, w, sub, v)) return std::nullopt;
    if (f == 1 && w == 2) in.name = sub.String();
    if (f == 2 && w == 2) {
      ProtoReader type = sub;
      while (!type.Done()) {
        if (!type.Next(f, w, sub, v)) return std::nullopt;
        if (f != 1 || w != 2) continue;
        ProtoReader tensor = sub;
        while (!tensor.Done()) {
          if (!tensor.Next(f, w, sub, v)) return std::nullopt;
          if (f != 2 || w != 2) continue;
          has_shape = true;
          ProtoReader shape = sub;
          while (!shape.Done()) {
            if (!shape.Next(f, w, sub, v)) return std::nullopt;
            if (f != 1 || w != 2) continue;
            ProtoReader dim = sub;
            std::int64_t d = -1;
            while (!dim.Done()) {
              if (!dim.Next(f, w, sub, v)) return std::nullopt;
              if (f == 1 && w == 0) d = static_cast<std::int64_t>(v);
            }
            in.dims.push_back(d > 0 ? d : -1);
          }
        }
      }
    }
  }
  if (!has_shape) return std::nullopt;
  return in;
}

}  // namespace

std::optional<OnnxInput> ParseOnnxInput(const std::uint8_t* bytes, std::size_t size) {
  ProtoReader model(bytes, size);
  int field, wire;
  std::uint64_t value;
  ProtoReader sub(nullptr, 0);
  while (!model.Done()) {
    if (!model.Next(field, wire, sub, value)) return std::nullopt;
    if (field != 7 || wire != 2) continue;  // ModelProto.graph
    ProtoReader graph = sub;
    std::vector<std::string> initializers;
    std::vector<OnnxInput> inputs;
    while (!graph.Done()) {
      if (!graph.Next(field, wire, sub, value)) return std::nullopt;
      if (field == 5 && wire == 2) {  // GraphProto.initializer: TensorProto, name = field 8
        ProtoReader t = sub;
        ProtoReader s2(nullptr, 0);
        int f2, w2;
        std::uint64_t v2;
        while (!t.Done() && t.Next(f2, w2, s2, v2))
          if (f2 == 8 && w2 == 2) initializers.push_back(s2.String());
      } else if (field == 11 && wire == 2) {  // GraphProto.input
        if (auto in = ParseValueInfo(sub)) inputs.push_back(*in);
      }
    }
    for (const auto& in : inputs)
      if (std::find(initializers.begin(), initializers.end(), in.name) == initializers.end()) return in;
    return std::nullopt;
  }
  return std::nullopt;
}

std::optional<OnnxInput> ReadOnnxInput(const std::filesystem::path& path) {
  std::ifstream f(path, std::ios::binary);
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  return ParseOnnxInput(bytes.data(), bytes.size());
}

// ---------------------------------------------------------------------------------------------
// Class names

std::vector<std::string> ParseNames(std::string_view text, const std::string& file) {
  std::vector<std::string> names;
  std::size_t line_no = 0;
  for (std::size_t pos = 0; pos <= text.size();) {
    const std::size_t end = std::min(text.find('\n', pos), text.size());
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    const auto b = line.find_first_not_of(" \t\r");
    if (b == std::string_view::npos) continue;
    line = line.substr(b, line.find_last_not_of(" \t\r") - b + 1);
    for (const char c : line)
      if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f)
        throw std::runtime_error(file + ":" + std::to_string(line_no) +
                                 ": class name holds a control byte (is this a class names file?)");
    names.emplace_back(line);
  }
  if (names.empty()) throw std::runtime_error(file + ": class names file has no names");
  return names;
}

std::vector<std::string> ReadNames(const std::filesystem::path& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error(path.string() + ": cannot read class names file");
  std::ostringstream text;
  text << f.rdbuf();
  return ParseNames(text.str(), path.string());
}

// ---------------------------------------------------------------------------------------------
// Sidecars

ModelSidecar ParseModelSidecar(const nlohmann::json& j, const std::string& file) {
  if (!j.is_object()) throw std::runtime_error(file + ": model sidecar must be a JSON object");
  ModelSidecar s;
  if (const auto it = j.find("input_size"); it != j.end()) {
    const bool integer = it->is_number_integer() || (it->is_number_float() && std::floor(it->get<double>()) == it->get<double>());
    const double v = it->is_number() ? it->get<double>() : 0.0;
    if (!integer || !(v >= 8 && v <= kMaxInputSidePx))
      throw std::runtime_error(file + ": 'input_size' must be an integer in [8, " + std::to_string(kMaxInputSidePx) +
                               "], not " + it->dump());
    s.input_size = static_cast<int>(v);
  }
  if (const auto it = j.find("classes"); it != j.end()) {
    if (!it->is_array()) throw std::runtime_error(file + ": 'classes' must be an array of names");
    for (const auto& c : *it) {
      if (!c.is_string() || c.get<std::string>().empty())
        throw std::runtime_error(file + ": 'classes' must hold non-empty strings, not " + c.dump());
      s.classes.push_back(c.get<std::string>());
    }
  }
  if (const auto it = j.find("layout"); it != j.end()) {
    if (!it->is_string()) throw std::runtime_error(file + ": 'layout' must be a string");
    try {
      s.layout = ParseOutputLayout(it->get<std::string>());
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(file + ": " + e.what());
    }
  }
  return s;
}

RescorerSidecar ParseRescorerSidecar(const nlohmann::json& side, const std::string& sf) {
  auto number = [&](const char* key, double lo, double hi) {
    if (!side.is_object() || !side.contains(key) || !side[key].is_number())
      throw std::runtime_error(sf + ": re-scorer sidecar needs a number '" + key + "'");
    const double v = side[key].get<double>();
    if (!(v >= lo && v <= hi))
      throw std::runtime_error(sf + ": '" + key + "' = " + std::to_string(v) + " is not in [" + std::to_string(lo) + ", " +
                               std::to_string(hi) + "]");
    return v;
  };
  RescorerSidecar r;
  const double size = number("crop_size", 4, 1024);
  if (size != std::floor(size)) throw std::runtime_error(sf + ": 'crop_size' must be an integer");
  r.crop.size_px = static_cast<int>(size);
  r.crop.context = number("context", 0.1, 100);
  r.crop.min_side_px = number("min_side_px", 0, 1e5);
  if (side.contains("alpha")) r.alpha = number("alpha", 0, 1);
  if (side.contains("flip_average")) {
    if (!side["flip_average"].is_boolean()) throw std::runtime_error(sf + ": 'flip_average' must be true or false");
    r.crop.flip_average = side["flip_average"].get<bool>();
  }
  return r;
}

}  // namespace ajar::detail
