#!/usr/bin/python3
"""Seed corpus of the fuzz harnesses (issue 36): the bundled samples' files, the committed model
sidecars, and small files written here for formats the samples lack (camera_info, OpenCV stereo
YAML, scan JSON, YOLO labels, PCD, ajar/1 JSONL, small depth and colour images).

    fuzz/make_seeds.py OUT      # OUT/<harness>/<seed files>
"""
import json
import pathlib
import shutil
import sys

import cv2
import numpy as np

root = pathlib.Path(__file__).resolve().parent.parent
out = pathlib.Path(sys.argv[1])
samples = root / "datasets" / "samples"
models = root / "models"


def put(harness, name, data):
    d = out / harness
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data if isinstance(data, bytes) else data.encode())


def copy(harness, src, lines=None):
    text = src.read_bytes()
    if lines is not None:
        text = b"".join(text.splitlines(keepends=True)[:lines])
    put(harness, src.parent.name + "_" + src.name, text)


for f in (samples / "mixed" / "rig.yaml", samples / "sequence" / "rig.yaml", root / "datasets/examples/stereo_rig.yaml"):
    copy("rig", f)
put("camera_info", "narrow.yaml", """image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix: {rows: 3, cols: 3, data: [525.5, 0, 319.5, 0, 524.9, 239.5, 0, 0, 1]}
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [-0.1, 0.02, 0.001, -0.001, 0]}
rectification_matrix: {rows: 3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}
projection_matrix: {rows: 3, cols: 4, data: [525.5, 0, 319.5, 0, 0, 524.9, 239.5, 0, 0, 0, 1, 0]}
""")
fs = cv2.FileStorage(str(out / "stereo.yml"), cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY)
fs.write("image_width", 800)
fs.write("image_height", 600)
fs.write("M1", np.array([[700, 0, 400], [0, 701, 300], [0, 0, 1]], float))
fs.write("D1", np.array([[-0.1, 0.01, 0, 0, 0]], float))
fs.write("M2", np.array([[702, 0, 401], [0, 703, 299], [0, 0, 1]], float))
fs.write("D2", np.array([[-0.11, 0.012, 0, 0, 0]], float))
fs.write("R", np.eye(3))
fs.write("T", np.array([[-0.12], [0], [0]]))
put("opencv_stereo", "stereo.yml", fs.releaseAndGetString())
put("rig", "opencv_stereo.yml", (out / "opencv_stereo" / "stereo.yml").read_bytes())

scans = sorted((samples / "mixed" / "frames").glob("*_scan.csv"))
for s in scans[:2]:
    copy("scan_csv", s, lines=40)
put("scan_json", "scan.json", json.dumps({"angle_min": -1.0, "angle_increment": 0.05, "range_min": 0.1, "range_max": 8.0,
                                           "ranges": [1.5, 1.52, None, 1.55, 1.6, 2.0, 2.1, 2.12]}))
copy("trajectory", samples / "sequence" / "hand.csv", lines=30)
copy("jsonl", samples / "mixed" / "truth.jsonl", lines=2)
copy("jsonl", samples / "sequence" / "truth.jsonl", lines=2)

depth = np.full((12, 16), 1500, np.uint16)
depth[3:6, 4:9] = 0
put("depth", "mm16.png", cv2.imencode(".png", depth)[1].tobytes())
put("depth", "m32.tiff", cv2.imencode(".tiff", (depth / 1000.0).astype(np.float32))[1].tobytes())
colour = np.zeros((12, 16, 3), np.uint8)
colour[:, :, 1] = 200
put("image", "small.jpg", cv2.imencode(".jpg", colour)[1].tobytes())
put("image", "small.png", cv2.imencode(".png", colour)[1].tobytes())
put("pcd", "ascii.pcd", """# .PCD v0.7 - Point Cloud Data file format
VERSION 0.7
FIELDS x y z
SIZE 4 4 4
TYPE F F F
COUNT 1 1 1
WIDTH 3
HEIGHT 1
VIEWPOINT 0 0 0 1 0 0 0
POINTS 3
DATA ascii
0.1 0.2 1.5
0.2 0.2 1.5
nan nan nan
""")
put("yolo_labels", "img.txt", "0 0.5 0.5 0.4 0.8\n1 0.62 0.55 0.05 0.02\n\n1 0.3 0.5 0.04 0.03\n")
for f in sorted(models.glob("handle_detector*.json")) + [models / "handle_rescorer.json",
                                                        root / "tests/detect/data/tiny_rescorer.json",
                                                        root / "tests/data/detect/ajar_dynamic.json"]:
    if not f.name.endswith(".metrics.json"):
        copy("model_sidecar", f)
for f in sorted((root / "tests/data/detect").glob("*.onnx")) + sorted((root / "tests/detect/data").glob("*.onnx")):
    copy("onnx_input", f)
for f in sorted((root / "tests/data/detect").glob("*.names")):
    copy("onnx_input", f)
profiles = json.loads((models / "detector_profiles.json").read_text())
for name, p in profiles["profiles"].items():  # the harness's model folder holds m.onnx, m_int8.onnx, r.onnx
    p["model"] = "m_int8.onnx" if "int8" in p.get("model", "") else "m.onnx"
    if "opencv_model" in p:
        p["opencv_model"] = "m.onnx"
    if "rescorer" in p:
        p["rescorer"] = "r.onnx"
put("detector_profiles", "profiles.json", json.dumps(profiles, indent=1))
copy("keypoint_model", models / "keypoints.json")
copy("location_prior", models / "handle_prior.json")
print(f"make_seeds: {sum(1 for _ in out.rglob('*') if _.is_file())} seeds in {out}")
