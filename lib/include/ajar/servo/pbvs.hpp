// Pose-based visual servoing error between a current and a desired frame, as consumed by any
// controller (Romeo/ViSP paper Eq. 7–8, Nao paper §IV: s = (t, θu)). ajar never commands a
// robot; this is the one quantity a PBVS loop needs from a frame estimate.
//
// Naming follows the papers' a_M_b = "b expressed in a" (ajar: a_from_b).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace ajar::servo {

/// The PBVS error e = (ᵈt_c, ᵈθu_c) of the current frame {c} relative to the desired frame {d}
/// (Romeo Eq. 7 with h = current, h* = desired). Metres and radians (θ ∈ [0, π]).
struct PbvsError {
  Eigen::Vector3d t = Eigen::Vector3d::Zero();        ///< translation of desired_from_current, metres
  Eigen::Vector3d theta_u = Eigen::Vector3d::Zero();  ///< angle·axis of desired_from_current's rotation, radians
  /// The 6-vector (t, θu), the ordering of ViSP's vpFeatureTranslation + vpFeatureThetaU.
  Eigen::Matrix<double, 6, 1> Stacked() const {
    Eigen::Matrix<double, 6, 1> e;
    e << t, theta_u;
    return e;
  }
};

/// θu of a rotation matrix (axis-angle log map, robust near 0 and π). Radians.
Eigen::Vector3d ThetaU(const Eigen::Matrix3d& rotation);

/// PBVS error from desired_from_current (ViSP's cdMc). Romeo Eq. 7.
PbvsError PbvsErrorFromRelative(const Eigen::Isometry3d& desired_from_current);

/// PBVS error of a camera (or hand) that sees an object at `cam_from_obj` (cam_M_obj) and should
/// see it at `desired_cam_from_obj` (cd_M_obj): cd_M_c = cd_M_obj · cam_M_obj⁻¹. Use with ajar's
/// task frame as cam_from_obj (camera_from_task) and a desired grasp offset.
PbvsError PbvsErrorFromObjectPoses(const Eigen::Isometry3d& cam_from_obj, const Eigen::Isometry3d& desired_cam_from_obj);

/// The PBVS interaction matrix L_e of Romeo Eq. 8 / Nao §IV for e = (ᵈt_c, ᵈθu_c) with the
/// twist of {c} expressed in {c}: [ᵈR_c 0; 0 L_θu], L_θu = I − θ/2 [u]× + (1 − sinc θ / sinc²(θ/2)) [u]×².
Eigen::Matrix<double, 6, 6> PbvsInteractionMatrix(const Eigen::Isometry3d& desired_from_current);

}  // namespace ajar::servo
