"""ajar: perception for robot door opening, from Python.

The C++ library's one-call frame API, the detector, the stereo tracker, the synthetic renderer and
the calibration loaders. Images are numpy arrays in OpenCV's BGR order (what cv2.imread gives);
results are dicts in the ajar/1 schema, equal to json.loads of the lines the `ajar` tool writes.

    import ajar, cv2
    rig = ajar.load_rig("datasets/samples/mixed/rig.yaml")
    perception = ajar.DoorPerception(rig, mode="features")
    line = perception.process_file("datasets/samples/mixed/frames/000000.png")
    for obj in line["objects"]:
        print(obj["status"], obj["task_frame"]["position"])

    det = ajar.Detector(profile="fast")
    print(det.detect(cv2.imread("photo.jpg"))["detections"])

    scene = ajar.synth.render(seed=7, sensors="mono,depth")   # left, depth_m, truth, rig

Reference: docs/python.md.
"""
from ._ajar import (  # noqa: F401
    __version__,
    Camera,
    Rig,
    Detector,
    DoorPerception,
    StereoPipeline,
    VideoReader,
    load_rig,
    load_camera_info,
    load_opencv_stereo,
    load_scan,
    read_jsonl,
    model_search_path,
    synth,
)

__all__ = [
    "Camera", "Rig", "Detector", "DoorPerception", "StereoPipeline", "VideoReader", "load_rig", "load_camera_info",
    "load_opencv_stereo", "load_scan", "read_jsonl", "model_search_path", "synth",
]
