// Test of the ViSP controller component: ajar's (t, θu) equals ViSP's vpFeatureTranslation(cdMc) /
// vpFeatureThetaU(cdRc) on 1000 random poses, and vpServo PBVS converges on ajar's task frame.
#include <iostream>
#include <random>
#include <visp3/robot/vpSimulatorCamera.h>
#include <visp3/visual_features/vpFeatureThetaU.h>
#include <visp3/visual_features/vpFeatureTranslation.h>
#include <visp3/vs/vpServo.h>

#include "ajar/servo/pbvs.hpp"
#include "visp_pbvs_common.hpp"

int main() {
  std::mt19937 rng(61);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> a(0.0, 3.1);
  auto random_pose = [&] {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(a(rng), Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized()).toRotationMatrix();
    T.translation() = Eigen::Vector3d(g(rng), g(rng), g(rng));
    return T;
  };
  double max_diff = 0;
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Isometry3d cMo = random_pose(), cdMo = random_pose();
    const vpHomogeneousMatrix cdMc = ajar_visp::ToVisp(cdMo) * ajar_visp::ToVisp(cMo).inverse();
    vpFeatureTranslation t(vpFeatureTranslation::cdMc);
    vpFeatureThetaU tu(vpFeatureThetaU::cdRc);
    t.buildFrom(cdMc);
    tu.buildFrom(cdMc);
    const auto e = ajar::servo::PbvsErrorFromObjectPoses(cMo, cdMo);
    for (int k = 0; k < 3; ++k) {
      max_diff = std::max(max_diff, std::abs(e.t[k] - t.get_s()[k]));
      max_diff = std::max(max_diff, std::abs(e.theta_u[k] - tu.get_s()[k]));
    }
  }
  std::cout << "max |ajar - ViSP| over 1000 random poses: " << max_diff << "\n";
  if (max_diff > 1e-9) return 1;
  // Convergence of vpServo on the task frame of a synthetic handle, three door angles.
  for (double deg : {0.0, 25.0, 60.0}) {
    const vpHomogeneousMatrix wMo = ajar_visp::ToVisp(ajar_visp::SyntheticHandleTaskFrame(deg * M_PI / 180.0));
    const vpHomogeneousMatrix cdMo = ajar_visp::ToVisp(ajar_visp::DesiredCamFromTask());
    vpSimulatorCamera robot;
    robot.setSamplingTime(0.04);
    robot.setMaxRotationVelocity(10.0);
    robot.setPosition(vpHomogeneousMatrix());
    vpServo task;
    task.setServo(vpServo::EYEINHAND_CAMERA);
    task.setInteractionMatrixType(vpServo::CURRENT);
    task.setLambda(0.8);
    vpFeatureTranslation t(vpFeatureTranslation::cdMc);
    vpFeatureThetaU tu(vpFeatureThetaU::cdRc);
    task.addFeature(t);
    task.addFeature(tu);
    double err = 1;
    for (int it = 0; it < 500 && err > 1e-4; ++it) {
      const vpHomogeneousMatrix cMo = robot.getPosition().inverse() * wMo;
      const vpHomogeneousMatrix cdMc = cdMo * cMo.inverse();
      t.buildFrom(cdMc);
      tu.buildFrom(cdMc);
      const vpColVector v = task.computeControlLaw();
      err = ajar::servo::PbvsErrorFromObjectPoses(ajar_visp::FromVisp(cMo), ajar_visp::FromVisp(cdMo)).Stacked().norm();
      robot.setVelocity(vpRobot::CAMERA_FRAME, v);
    }
    std::cout << "door " << deg << " deg: final |(t, θu)| = " << err << "\n";
    if (err > 1e-4) return 1;
  }
  std::cout << "OK\n";
  return 0;
}
