// `ajar track`: the power-image handle tracker over a stereo sequence (ARMAR §III-B), with the
// door axis from the first pairs for N_p and the task frame.
#include "stereo_common.hpp"

namespace ajar::cli {

void AddTrackCommand(CLI::App& app, const GlobalFlags& flags, int& exit_code) {
  auto args = std::make_shared<StereoArgs>();
  auto* sub = app.add_subcommand("track",
                                 "Track the door handle through a stereo sequence (power image, ROI around the prediction, "
                                 "left/right blob matching); writes ip_img, ip, mp, handle_axis, status "
                                 "(measured|predicted|lost), task_frame per frame.\n\n"
                                 "Examples:\n  ajar track datasets/samples/sequence/frames --rig datasets/samples/sequence/rig.yaml\n"
                                 "  ajar track seq/frames --rig seq/rig.yaml --init 300,200,80,30 --out track.jsonl --draw out/track\n"
                                 "  ajar track seq/frames --rig seq/rig.yaml --init blob --handle knob\n"
                                 "  ajar track datasets/samples/sequence/frames --hand datasets/samples/sequence/hand.csv --frame-rate 15\n"
                                 "  ajar track seq/frames --hand seq/hand.csv --hand-model circle   # still camera (--swing auto)");
  AddStereoOptions(*sub, *args);
  sub->callback([args, &flags, &exit_code] { exit_code = RunStereoSequence(*args, flags, false); });
}

}  // namespace ajar::cli
