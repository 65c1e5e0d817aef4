// A real controller consuming ajar's output (issue 6, Romeo/ViSP paper §III-A): ViSP's vpServo
// PBVS with vpSimulatorCamera servoes a camera onto ajar's ARMAR task frame of a synthetic handle.
// The error it regulates is ajar::servo::PbvsErrorFromObjectPoses (t, θu), checked against ViSP's
// own features at every iteration.
//   ajar_visp_pbvs [--angle-deg A]
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <visp3/robot/vpSimulatorCamera.h>
#include <visp3/visual_features/vpFeatureThetaU.h>
#include <visp3/visual_features/vpFeatureTranslation.h>
#include <visp3/vs/vpServo.h>

#include "ajar/servo/pbvs.hpp"
#include "visp_pbvs_common.hpp"

int main(int argc, char** argv) {
  double angle_deg = 25.0;
  for (int i = 1; i + 1 < argc; ++i)
    if (std::strcmp(argv[i], "--angle-deg") == 0) angle_deg = std::atof(argv[i + 1]);
  const Eigen::Isometry3d c0_M_task = ajar_visp::SyntheticHandleTaskFrame(angle_deg * M_PI / 180.0);
  const vpHomogeneousMatrix cdMo = ajar_visp::ToVisp(ajar_visp::DesiredCamFromTask());
  const vpHomogeneousMatrix wMo = ajar_visp::ToVisp(c0_M_task);  // world = the initial camera
  vpSimulatorCamera robot;
  robot.setSamplingTime(0.04);
  robot.setMaxRotationVelocity(10.0);  // rad/s: no saturation warnings on the 180° start
  robot.setPosition(vpHomogeneousMatrix());  // wMc = identity
  vpServo task;
  task.setServo(vpServo::EYEINHAND_CAMERA);
  task.setInteractionMatrixType(vpServo::CURRENT);
  task.setLambda(0.8);
  vpHomogeneousMatrix cMo = wMo;
  vpFeatureTranslation t(vpFeatureTranslation::cdMc);
  vpFeatureThetaU tu(vpFeatureThetaU::cdRc);
  t.buildFrom(cdMo * cMo.inverse());
  tu.buildFrom(cdMo * cMo.inverse());
  task.addFeature(t);
  task.addFeature(tu);
  double max_diff = 0.0, err = 0.0;
  int it = 0;
  for (; it < 500; ++it) {
    const vpHomogeneousMatrix wMc = robot.getPosition();
    cMo = wMc.inverse() * wMo;
    const vpHomogeneousMatrix cdMc = cdMo * cMo.inverse();
    t.buildFrom(cdMc);
    tu.buildFrom(cdMc);
    const vpColVector v = task.computeControlLaw();
    // ajar's error on the same poses equals ViSP's feature vector.
    const auto e = ajar::servo::PbvsErrorFromObjectPoses(ajar_visp::FromVisp(cMo), ajar_visp::FromVisp(cdMo)).Stacked();
    const vpColVector ev = task.getError();
    for (int k = 0; k < 6; ++k) max_diff = std::max(max_diff, std::abs(e[k] - ev[k]));
    err = e.norm();
    if (it % 25 == 0) std::cout << "iter " << it << "  |(t, θu)| = " << err << "\n";
    if (err < 1e-4) break;
    robot.setVelocity(vpRobot::CAMERA_FRAME, v);
  }
  std::cout << "converged: " << (err < 1e-4 ? "yes" : "no") << " after " << it << " iterations, final |e| = " << err
            << ", max |ajar − ViSP| error component = " << max_diff << "\n";
  return err < 1e-4 && max_diff < 1e-9 ? 0 : 1;
}
