// Named detector configurations (issue 31): detector_profiles.json beside the models.
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "ajar/core/json_file.hpp"
#include "ajar/detect/detector.hpp"
#include "engine.hpp"

namespace ajar {

const DetectorProfile& DetectorProfiles::Get(const std::string& name) const {
  const std::string want = name.empty() ? default_name : name;
  std::string all;
  for (const auto& p : profiles) {
    if (p.name == want) return p;
    all += (all.empty() ? "" : ", ") + p.name;
  }
  throw std::invalid_argument("unknown detector profile '" + want + "' (the profiles are: " + all + ")");
}

namespace {

DetectorProfiles ReadProfiles(const std::filesystem::path& model_dir) {
  const auto path = model_dir / "detector_profiles.json";
  const std::string f = path.string();
  std::ifstream in(path);
  if (!in) throw std::runtime_error(f + ": detector profiles file not found or unreadable");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    throw std::runtime_error(f + ": cannot parse: " + e.what());
  }
  if (!j.is_object() || !j.contains("profiles") || !j["profiles"].is_object() || j["profiles"].empty())
    throw std::runtime_error(f + ": expected an object with a non-empty \"profiles\" object");
  DetectorProfiles out;
  for (const auto& item : j["profiles"].items()) {
    // Named copies, not structured bindings: clang 14 (the fuzz build) cannot capture those.
    const std::string name = item.key();
    const nlohmann::json& v = item.value();
    auto bad = [&](const std::string& why) { throw std::runtime_error(f + ": profile '" + name + "': " + why); };
    if (!v.is_object()) bad("must be an object");
    DetectorProfile p;
    p.name = name;
    for (const char* key : {"summary", "model", "opencv_model", "rescorer", "engine"})
      if (v.contains(key) && !v[key].is_string()) bad(std::string("\"") + key + "\" must be a string");
    p.summary = v.value("summary", "");
    if (!v.contains("model") || !v["model"].is_string() || v["model"].get<std::string>().empty()) bad("needs a \"model\" file name");
    p.model = model_dir / v["model"].get<std::string>();
    std::error_code ec;
    if (!std::filesystem::is_regular_file(p.model, ec)) bad("model " + p.model.string() + " not found");
    if (v.contains("opencv_model") && v["opencv_model"].is_string() && !v["opencv_model"].get<std::string>().empty()) {
      p.opencv_model = model_dir / v["opencv_model"].get<std::string>();
      if (!std::filesystem::is_regular_file(p.opencv_model, ec)) bad("opencv_model " + p.opencv_model.string() + " not found");
    }
    if (v.contains("rescorer") && v["rescorer"].is_string() && !v["rescorer"].get<std::string>().empty()) {
      p.rescorer = model_dir / v["rescorer"].get<std::string>();
      if (!std::filesystem::is_regular_file(p.rescorer, ec)) bad("re-scorer " + p.rescorer.string() + " not found");
    }
    try {
      p.engine = ParseInferenceEngine(v.value("engine", std::string("auto")));
    } catch (const std::invalid_argument& e) {
      bad(e.what());
    }
    if (v.contains("tiles") && !v["tiles"].is_number_integer()) bad("\"tiles\" must be an integer");
    try {
      p.tiles_per_side = v.contains("tiles") ? JsonInt(v["tiles"], "\"tiles\"", 1, 8) : 1;
      p.front_crops = v.contains("front_crops") ? JsonInt(v["front_crops"], "\"front_crops\"", 0, 16) : 0;
    } catch (const std::runtime_error& e) {
      bad(e.what());
    }
    out.profiles.push_back(std::move(p));
  }
  if (j.contains("default") && !j["default"].is_string()) throw std::runtime_error(f + ": \"default\" must be a profile name");
  out.default_name = j.value("default", out.profiles.front().name);
  try {
    out.Get(out.default_name);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(f + ": \"default\": " + e.what());
  }
  return out;
}

}  // namespace

DetectorProfiles LoadDetectorProfiles(const std::filesystem::path& model_dir) {
  // A value of the wrong JSON type (e.g. a number as "summary") is nlohmann's type_error: it
  // becomes an error naming the file (found by fuzz/fuzz_detector_profiles.cpp).
  try {
    return ReadProfiles(model_dir);
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error((model_dir / "detector_profiles.json").string() + ": a value of the wrong type: " + e.what());
  }
}

DetectorOptions ApplyProfile(const DetectorProfile& profile, DetectorOptions options, std::string* note) {
  options.model_path = profile.model;
  options.names_path.clear();
  options.input_size_px = 0;
  options.engine = profile.engine;
  if (!profile.opencv_model.empty() && profile.engine != InferenceEngine::kOpenCv) {
    const OnnxRuntimeStatus ort = ProbeOnnxRuntime(options.ort_library);
    if (!ort.available) {
      options.model_path = profile.opencv_model;
      options.engine = InferenceEngine::kOpenCv;
      if (note) {
        const std::string why = detail::FirstLine(ort.error);
        *note = "warning: profile " + profile.name + ": ONNX Runtime cannot run here (" + why + "); using " +
                profile.opencv_model.filename().string() + " on OpenCV dnn";
      }
    }
  }
  options.tiles_per_side = profile.tiles_per_side;
  options.front_crops = profile.front_crops;
  options.rescorer_path = profile.rescorer;
  return options;
}

}  // namespace ajar
