#include <ajar/perception/door_perception.hpp>
#include <iostream>

int main() {  // from the bundled RGB-D sample to task frames, one ajar/1 line per frame
  const ajar::Rig rig = ajar::LoadRig("datasets/samples/mixed/rig.yaml");
  ajar::DoorPerceptionOptions options;
  options.mode = ajar::PerceptionMode::kFeatures;  // colour + depth (+ scan); not the stereo tracker
  ajar::DoorPerception perception(rig, options);   // models: $AJAR_MODEL_DIR, installed, source tree
  for (const ajar::InputItem& item : ajar::CollectInputs({"datasets/samples/mixed/frames"})) {
    const ajar::PerceptionResult r = perception.Process(ajar::LoadPerceptionFrame(item));
    std::cout << ajar::ToJson(r.frame).dump() << "\n";
  }
}
