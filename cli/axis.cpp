// `ajar axis`: the stereo line-plane door axis on every pair (ARMAR §III-B), N_p (Eq. 4),
// door plane and aperture angle.
#include "stereo_common.hpp"

namespace ajar::cli {

void AddAxisCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code) {
  auto args = std::make_shared<StereoArgs>();
  auto* sub = app.add_subcommand("axis",
                                 "Door hinge axis from stereo line planes on every pair (lines -> planes -> 3D lines, "
                                 "hinge edge on the hinge side, pointing up), N_p (ARMAR Eq. 4), door plane, angle; "
                                 "the handle comes from the tracker.\n\n"
                                 "Examples:\n  ajar axis datasets/samples/sequence/frames --rig datasets/samples/sequence/rig.yaml\n"
                                 "  ajar axis seq/frames --rig seq/rig.yaml --hinge left --out axis.jsonl --draw out/axis");
  AddStereoOptions(*sub, *args);
  sub->callback([args, &flags, &exit_code] { exit_code = RunStereoSequence(*args, flags, true); });
}

}  // namespace ajar::cli
