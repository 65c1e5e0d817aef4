#include "engine.hpp"

#include <dlfcn.h>

#include <cstdlib>
#include <mutex>
#include <opencv2/dnn.hpp>
#include <stdexcept>
#include <thread>
#include <algorithm>

#if AJAR_HAVE_ONNXRUNTIME
// The C++ API over a table of function pointers that we obtain from the dlopen'ed library
// (ORT_API_MANUAL_INIT: the headers then reference no ONNX Runtime symbol at link time).
#define ORT_API_MANUAL_INIT
#include <onnxruntime_cxx_api.h>
#undef ORT_API_MANUAL_INIT
#endif

namespace ajar {

std::string ToString(InferenceEngine engine) {
  switch (engine) {
    case InferenceEngine::kAuto: return "auto";
    case InferenceEngine::kOnnxRuntime: return "ort";
    case InferenceEngine::kOpenCv: return "opencv";
  }
  return "?";
}

InferenceEngine ParseInferenceEngine(const std::string& name) {
  for (auto e : {InferenceEngine::kAuto, InferenceEngine::kOnnxRuntime, InferenceEngine::kOpenCv})
    if (name == ToString(e)) return e;
  throw std::invalid_argument("unknown inference engine '" + name + "' (expected auto, ort or opencv)");
}

namespace detail {

namespace {

class OpenCvEngine final : public Engine {
 public:
  OpenCvEngine(const std::filesystem::path& model, const std::string& input_name, const EngineSettings& s,
               const std::string& what)
      : input_name_(input_name), what_(what) {
    try {
      net_ = cv::dnn::readNetFromONNX(model.string());
    } catch (const cv::Exception& e) {
      throw std::runtime_error(model.string() + ": cannot load ONNX " + what +
                               " in OpenCV " CV_VERSION " dnn (corrupt, an operator OpenCV does not support, or a "
                               "model for ONNX Runtime such as an int8 QDQ model: try --engine ort): " + e.msg);
    }
    if (net_.empty()) throw std::runtime_error(model.string() + ": cannot load ONNX " + what + " (empty network)");
    net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
    net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
    if (s.num_threads > 0) cv::setNumThreads(s.num_threads);
    const auto outs = net_.getUnconnectedOutLayersNames();
    if (outs.empty()) throw std::runtime_error(model.string() + ": network has no outputs");
    output_ = outs.front();
    for (const auto& o : outs)
      if (o == "output" || o == "output0") output_ = o;
    num_outputs_ = static_cast<int>(outs.size());
  }
  cv::Mat Run(const cv::Mat& blob) override {
    try {
      net_.setInput(blob, input_name_);
      // forward() returns a view of the network's own buffer: clone so that the next Run() does not
      // overwrite a result the caller still holds.
      return net_.forward(output_).clone();
    } catch (const cv::Exception& e) {
      throw std::runtime_error("OpenCV dnn forward pass failed: " + e.msg);
    }
  }
  InferenceEngine kind() const override { return InferenceEngine::kOpenCv; }
  std::string description() const override { return "OpenCV " CV_VERSION " dnn"; }
  std::string output_name() const override { return output_; }
  int num_outputs() const override { return num_outputs_; }

 private:
  cv::dnn::Net net_;
  std::string input_name_, output_, what_;
  int num_outputs_ = 0;
};

}  // namespace

std::unique_ptr<Engine> MakeOpenCvEngine(const std::filesystem::path& model, const std::string& input_name,
                                         const EngineSettings& settings, const std::string& what) {
  return std::make_unique<OpenCvEngine>(model, input_name, settings, what);
}

std::string FirstLine(const std::string& text) {
  const auto nl = text.find('\n');
  return nl == std::string::npos ? text : text.substr(0, nl) + " ...";
}

std::vector<std::string> OrtLibraryCandidates(const std::filesystem::path& explicit_path) {
  if (!explicit_path.empty()) return {explicit_path.string()};
  std::vector<std::string> c;
  if (const char* env = std::getenv("AJAR_ONNXRUNTIME_LIB"); env && *env) c.emplace_back(env);
#ifdef AJAR_ORT_BUILD_LIBRARY
  c.emplace_back(AJAR_ORT_BUILD_LIBRARY);
#endif
#ifdef AJAR_ORT_INSTALL_LIBRARY
  c.emplace_back(AJAR_ORT_INSTALL_LIBRARY);
#endif
  c.emplace_back("libonnxruntime.so.1");
  return c;
}

#if AJAR_HAVE_ONNXRUNTIME

namespace {

/// The dlopen'ed library and its API table: loaded once per process (the first library that loads
/// wins; ONNX Runtime keeps process-wide state, so two versions in one process are not supported).
struct OrtRuntime {
  void* handle = nullptr;
  const OrtApi* api = nullptr;
  std::string library, version, error;
  std::unique_ptr<Ort::Env> env;
};

std::mutex g_ort_mutex;
OrtRuntime g_ort;

/// Loads ONNX Runtime from the first candidate that opens and offers our API version. Returns
/// nullptr and fills `error` (every path tried, with dlerror()'s reason) otherwise.
const OrtRuntime* LoadOrt(const std::filesystem::path& explicit_path, std::string& error) {
  std::lock_guard<std::mutex> lock(g_ort_mutex);
  if (g_ort.api) {
    if (!explicit_path.empty() && explicit_path.string() != g_ort.library) {
      error = "ONNX Runtime is already loaded from " + g_ort.library + "; cannot also load " + explicit_path.string();
      return nullptr;
    }
    return &g_ort;
  }
  std::string tried;
  for (const std::string& path : OrtLibraryCandidates(explicit_path)) {
    void* h = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!h) {
      const char* e = dlerror();
      tried += "\n  " + path + ": " + (e ? e : "cannot open");
      continue;
    }
    using GetApiBase = const OrtApiBase* (*)();
    auto get_base = reinterpret_cast<GetApiBase>(dlsym(h, "OrtGetApiBase"));
    const OrtApiBase* base = get_base ? get_base() : nullptr;
    const OrtApi* api = base ? base->GetApi(ORT_API_VERSION) : nullptr;
    if (!api) {
      tried += "\n  " + path + ": " +
               (get_base ? "does not offer ONNX Runtime C API version " + std::to_string(ORT_API_VERSION) +
                               " (library " + (base ? base->GetVersionString() : "?") + " is too old)"
                         : std::string("no symbol OrtGetApiBase (not an ONNX Runtime library)"));
      dlclose(h);
      continue;
    }
    Ort::InitApi(api);
    g_ort.handle = h;
    g_ort.api = api;
    g_ort.library = path;
    g_ort.version = base->GetVersionString();
    try {
      g_ort.env = std::make_unique<Ort::Env>(ORT_LOGGING_LEVEL_ERROR, "ajar");
    } catch (const Ort::Exception& e) {
      error = path + ": ONNX Runtime loaded but its environment failed: " + e.what();
      g_ort.api = nullptr;
      return nullptr;
    }
    return &g_ort;
  }
  error = "cannot load ONNX Runtime; tried:" + tried +
          "\n(scripts/install-onnxruntime fetches it; set AJAR_ONNXRUNTIME_LIB to its libonnxruntime.so.1, or use "
          "--engine opencv)";
  return nullptr;
}

class OrtEngine final : public Engine {
 public:
  OrtEngine(const OrtRuntime& rt, const std::filesystem::path& model, const EngineSettings& s, const std::string& what)
      : rt_(rt), memory_(Ort::MemoryInfo::CreateCpu(OrtArenaAllocator, OrtMemTypeDefault)) {
    Ort::SessionOptions so;
    so.SetGraphOptimizationLevel(GraphOptimizationLevel::ORT_ENABLE_ALL);
    // 0 = every logical core. ONNX Runtime's own default is one thread per physical core, which on
    // this 2-vCPU machine is one thread: 39 ms per 512-px pass against 24 ms with two (val, 40 images).
    so.SetIntraOpNumThreads(s.num_threads > 0 ? s.num_threads
                                              : static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));
    so.SetInterOpNumThreads(1);
    so.SetExecutionMode(ExecutionMode::ORT_SEQUENTIAL);
    // Spinning worker threads burn the cores between passes; on a shared 2-core machine the
    // detector was faster without (issue 31's probe; bench/detect_bench.cpp measures both).
    so.AddConfigEntry("session.intra_op.allow_spinning", s.ort_spinning ? "1" : "0");
    try {
      session_ = std::make_unique<Ort::Session>(*rt.env, model.c_str(), so);
    } catch (const Ort::Exception& e) {
      throw std::runtime_error(model.string() + ": cannot load ONNX " + what + " in ONNX Runtime " + rt.version +
                               " (corrupt, or not an ONNX model): " + e.what());
    }
    Ort::AllocatorWithDefaultOptions alloc;
    if (session_->GetInputCount() < 1) throw std::runtime_error(model.string() + ": network has no inputs");
    input_ = session_->GetInputNameAllocated(0, alloc).get();
    const std::size_t n = session_->GetOutputCount();
    if (n < 1) throw std::runtime_error(model.string() + ": network has no outputs");
    output_ = session_->GetOutputNameAllocated(0, alloc).get();
    for (std::size_t i = 0; i < n; ++i) {
      const std::string o = session_->GetOutputNameAllocated(i, alloc).get();
      if (o == "output" || o == "output0") output_ = o;
    }
    num_outputs_ = static_cast<int>(n);
  }
  cv::Mat Run(const cv::Mat& blob) override {
    if (blob.type() != CV_32F || !blob.isContinuous())
      throw std::invalid_argument("OrtEngine::Run: expected a continuous CV_32F blob");
    std::vector<int64_t> shape(blob.size.p, blob.size.p + blob.dims);
    // CreateTensor wraps the blob's memory without copying; ONNX Runtime only reads an input.
    Ort::Value in = Ort::Value::CreateTensor<float>(memory_, const_cast<float*>(blob.ptr<float>()), blob.total(),
                                                    shape.data(), shape.size());
    const char* in_names[] = {input_.c_str()};
    const char* out_names[] = {output_.c_str()};
    std::vector<Ort::Value> outs;
    try {
      outs = session_->Run(Ort::RunOptions{nullptr}, in_names, &in, 1, out_names, 1);
    } catch (const Ort::Exception& e) {
      throw std::runtime_error(std::string("ONNX Runtime forward pass failed: ") + e.what());
    }
    const auto info = outs.at(0).GetTensorTypeAndShapeInfo();
    if (info.GetElementType() != ONNX_TENSOR_ELEMENT_DATA_TYPE_FLOAT)
      throw std::runtime_error("ONNX Runtime: output '" + output_ + "' is not float32");
    const std::vector<int64_t> os = info.GetShape();
    std::vector<int> dims(os.begin(), os.end());
    if (dims.empty()) dims = {1};
    cv::Mat out(static_cast<int>(dims.size()), dims.data(), CV_32F);
    std::copy_n(outs[0].GetTensorData<float>(), info.GetElementCount(), out.ptr<float>());
    return out;
  }
  InferenceEngine kind() const override { return InferenceEngine::kOnnxRuntime; }
  std::string description() const override { return "ONNX Runtime " + rt_.version + " (" + rt_.library + ")"; }
  std::string output_name() const override { return output_; }
  int num_outputs() const override { return num_outputs_; }

 private:
  const OrtRuntime& rt_;
  Ort::MemoryInfo memory_;
  std::unique_ptr<Ort::Session> session_;
  std::string input_, output_;
  int num_outputs_ = 0;
};

}  // namespace

std::unique_ptr<Engine> MakeOrtEngine(const std::filesystem::path& model, const EngineSettings& settings,
                                      const std::string& what) {
  std::string error;
  const OrtRuntime* rt = LoadOrt(settings.ort_library, error);
  if (!rt) throw std::runtime_error(error);
  return std::make_unique<OrtEngine>(*rt, model, settings, what);
}

}  // namespace detail

OnnxRuntimeStatus ProbeOnnxRuntime(const std::filesystem::path& library) {
  OnnxRuntimeStatus s;
  s.compiled_in = true;
  std::string error;
  const detail::OrtRuntime* rt = detail::LoadOrt(library, error);
  s.available = rt != nullptr;
  if (rt) {
    s.version = rt->version;
    s.library = rt->library;
  } else {
    s.error = error;
  }
  return s;
}

#else  // !AJAR_HAVE_ONNXRUNTIME

std::unique_ptr<Engine> MakeOrtEngine(const std::filesystem::path&, const EngineSettings&, const std::string&) {
  throw std::runtime_error(
      "this libajar was built without ONNX Runtime (its headers were not found at build time: run "
      "scripts/install-onnxruntime and rebuild); use --engine opencv or auto");
}

}  // namespace detail

OnnxRuntimeStatus ProbeOnnxRuntime(const std::filesystem::path&) {
  OnnxRuntimeStatus s;
  s.error = "built without ONNX Runtime";
  return s;
}

#endif

}  // namespace ajar
