// Private to libajar: the inference engines behind Detector (issue 31). OpenCV dnn (the reference)
// and ONNX Runtime (loaded at run time with dlopen, so libajar never links it: a machine without
// the library still runs the OpenCV engine, and a broken library is an error naming it).
#pragma once

#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "ajar/detect/detector.hpp"

namespace ajar::detail {

/// One loaded network. Run() takes a 4-D CV_32F NCHW blob and returns the chosen output as a CV_32F
/// Mat with the output tensor's dims; a failed pass throws std::runtime_error (either engine). Not
/// thread-safe (as Detector).
class Engine {
 public:
  virtual ~Engine() = default;
  virtual cv::Mat Run(const cv::Mat& blob) = 0;
  virtual InferenceEngine kind() const = 0;
  /// "OpenCV 4.6.0 dnn" / "ONNX Runtime 1.31.1 (<library path>)".
  virtual std::string description() const = 0;
  /// The output Run() returns, and how many the network has.
  virtual std::string output_name() const = 0;
  virtual int num_outputs() const = 0;
};

/// Settings shared by both engines.
struct EngineSettings {
  int num_threads = 0;  ///< 0 = the engine's default
  std::filesystem::path ort_library;  ///< empty = OrtLibraryCandidates()
  bool ort_spinning = false;
};

/// OpenCV dnn (DNN_BACKEND_OPENCV, CPU). `input_name` may be empty (the first input). The output is
/// "output" or "output0" when the network has one of those, else its first unconnected output.
/// Throws std::runtime_error naming `model` when OpenCV cannot read it.
std::unique_ptr<Engine> MakeOpenCvEngine(const std::filesystem::path& model, const std::string& input_name,
                                         const EngineSettings& settings, const std::string& what);

/// ONNX Runtime (CPU execution provider, ORT_ENABLE_ALL graph optimisation). Same output choice as
/// MakeOpenCvEngine. Throws std::runtime_error naming the library when ONNX Runtime cannot be
/// loaded (or libajar was built without its headers), and naming `model` when the session fails.
std::unique_ptr<Engine> MakeOrtEngine(const std::filesystem::path& model, const EngineSettings& settings,
                                      const std::string& what);

/// The first line of a (multi-line) error message, with " ..." when lines were cut.
std::string FirstLine(const std::string& text);

/// Whether libajar was built with the ONNX Runtime headers (AJAR_HAVE_ONNXRUNTIME).
constexpr bool OrtCompiledIn() { return AJAR_HAVE_ONNXRUNTIME != 0; }

/// The files the ONNX Runtime engine tries, in order: `explicit_path` if given (only it), else
/// $AJAR_ONNXRUNTIME_LIB, the library found at build time, the one installed beside libajar, and
/// "libonnxruntime.so.1" (the dynamic loader's search path).
std::vector<std::string> OrtLibraryCandidates(const std::filesystem::path& explicit_path);

}  // namespace ajar::detail
