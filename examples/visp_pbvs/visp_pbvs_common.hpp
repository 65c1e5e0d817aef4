// Shared by the ViSP PBVS example and its test: conversions and the synthetic handle whose ajar
// task frame is the servo target.
#pragma once

#include <Eigen/Geometry>
#include <visp3/core/vpHomogeneousMatrix.h>

#include "ajar/stereo/geometry.hpp"

namespace ajar_visp {

/// Eigen isometry -> ViSP homogeneous matrix (a_M_b keeps its meaning).
inline vpHomogeneousMatrix ToVisp(const Eigen::Isometry3d& T) {
  vpHomogeneousMatrix M;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) M[r][c] = T.linear()(r, c);
    M[r][3] = T.translation()[r];
  }
  return M;
}

/// ViSP homogeneous matrix -> Eigen isometry.
inline Eigen::Isometry3d FromVisp(const vpHomogeneousMatrix& M) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = M[r][c];
    T.translation()[r] = M[r][3];
  }
  return T;
}

/// ajar's ARMAR task frame (camera_from_task = cam_M_obj) of a synthetic lever handle on a door
/// opened by `angle_rad` about a hinge 0.8 m to the left of the handle, 1.2 m in front of the camera.
inline Eigen::Isometry3d SyntheticHandleTaskFrame(double angle_rad) {
  const Eigen::Vector3d up(0, -1, 0);
  const ajar::stereo::Line3d axis{Eigen::Vector3d(-0.6, 0.2, 1.2), up};
  const Eigen::Vector3d along = Eigen::AngleAxisd(angle_rad, up) * Eigen::Vector3d(1, 0, 0);  // door face, horizontal
  const Eigen::Vector3d face_point = axis.point + 0.8 * along;
  const Eigen::Vector3d np = *ajar::stereo::NormalAtHandle(axis, face_point);  // ARMAR Eq. 4, toward the camera
  const Eigen::Vector3d ip = face_point + 0.06 * np;                           // lever 6 cm proud
  const Eigen::Vector3d handle_axis = -along;                                  // lever points to the hinge
  const Eigen::Vector3d mp = ip + 0.06 * handle_axis;
  return *ajar::stereo::ArmarTaskFrame(mp, np, handle_axis);
}

/// Desired pose of the task frame in the camera: 0.3 m ahead, the task z (N_p, toward the camera)
/// opposite to the camera's optical axis, task x along the camera x.
inline Eigen::Isometry3d DesiredCamFromTask() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0, 0, 0.3);
  return T;
}

}  // namespace ajar_visp
