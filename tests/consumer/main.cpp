// Links ajar from an installed copy and uses the camera model and the ajar/1 writer.
#include <ajar/core/camera.hpp>
#include <ajar/core/output.hpp>
#include <ajar/core/version.hpp>
#include <cmath>
#include <iostream>

int main() {
  ajar::PinholeCamera cam;
  const Eigen::Vector3d p_in_cam(0.1, -0.2, 1.5);
  const auto px = cam.Project(p_in_cam);
  if (!px) return 1;
  const Eigen::Vector3d ray = cam.UnprojectToRay(*px);
  const double err = (ray * p_in_cam.norm() - p_in_cam).norm();
  ajar::FrameResult f;
  f.image = "consumer.png";
  f.width = cam.width;
  f.height = cam.height;
  std::cout << ajar::ToJson(f).dump() << "\n";
  std::cout << "ajar " << ajar::Version() << " round trip error " << err << " m\n";
  return err < 1e-9 ? 0 : 2;
}
