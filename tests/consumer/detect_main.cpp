// A consumer of ajar::detect alone (issue 32), as a camera driver or ROS node would use it: the
// image arrives in memory (here drawn: a wall, a door leaf and a lever), no image file is read, so
// the program loads neither OpenCV's imgcodecs nor PCL, VTK or Ceres. Without arguments it prints
// the version and exits: the process-start cost of a detect-only program (compared with
// `ajar --version` in the note).
#include <ajar/core/version.hpp>
#include <ajar/detect/detector.hpp>
#include <exception>
#include <iostream>
#include <opencv2/imgproc.hpp>

int main(int argc, char** argv) {
  if (argc < 2) {
    std::cout << "ajar " << ajar::Version() << "\n";
    return 0;
  }
  try {
    ajar::DetectorOptions opts;
    opts.model_path = argv[1];
    opts.engine = ajar::InferenceEngine::kOpenCv;  // the engine every build has
    ajar::Detector detector(opts);
    cv::Mat image(480, 640, CV_8UC3, cv::Scalar(200, 205, 210));
    cv::rectangle(image, cv::Rect(220, 40, 200, 440), cv::Scalar(60, 90, 140), cv::FILLED);
    cv::rectangle(image, cv::Rect(380, 250, 34, 10), cv::Scalar(40, 40, 40), cv::FILLED);
    const ajar::DetectionResult r = detector.Detect(image);
    std::cout << "detections " << r.detections.size() << " on " << r.image_width << "x" << r.image_height << "\n";
    return r.image_width == 640 ? 0 : 2;
  } catch (const std::exception& e) {
    std::cerr << e.what() << "\n";
    return 1;
  }
}
