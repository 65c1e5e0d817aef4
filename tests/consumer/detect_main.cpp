// A consumer of ajar::detect alone (issue 32): detects in one image with an installed model and
// prints the handles. Without arguments it prints the version and exits: the process-start cost of
// a detect-only program (compared with `ajar --version` in the note).
#include <ajar/core/image_io.hpp>
#include <ajar/core/version.hpp>
#include <ajar/detect/detector.hpp>
#include <exception>
#include <iostream>

int main(int argc, char** argv) {
  if (argc < 3) {
    std::cout << "ajar " << ajar::Version() << "\n";
    return 0;
  }
  try {
    ajar::DetectorOptions opts;
    opts.model_path = argv[1];
    opts.engine = ajar::InferenceEngine::kOpenCv;  // the engine every build has
    ajar::Detector detector(opts);
    const ajar::DetectionResult r = detector.Detect(ajar::LoadImageBgr(argv[2]));
    std::cout << "detections " << r.detections.size() << " on " << r.image_width << "x" << r.image_height << "\n";
    return r.image_width > 0 ? 0 : 2;
  } catch (const std::exception& e) {
    std::cerr << e.what() << "\n";
    return 1;
  }
}
