"""Tests of the Python bindings (issue 35), run by `make test` (ctest python.pytest).

The bindings are a thin adapter: their results must be the CLI's, exactly, on the same input (the
ajar/1 lines compared as parsed JSON; positions therefore equal to the last bit, well inside the
issue's 1e-9 m). Environment (set by ctest): PYTHONPATH = <build>/python, AJAR_CLI = the ajar tool,
AJAR_BUILD_DIR = the build folder.
"""
import json
import math
import os
import pathlib
import subprocess
import sys
import threading

import numpy as np
import pytest

import ajar

cv2 = pytest.importorskip("cv2")

ROOT = pathlib.Path(__file__).resolve().parents[2]
MIXED = ROOT / "datasets" / "samples" / "mixed"
SEQUENCE = ROOT / "datasets" / "samples" / "sequence"
CLI = os.environ.get("AJAR_CLI")
BUILD = os.environ.get("AJAR_BUILD_DIR")

need_cli = pytest.mark.skipif(not CLI, reason="AJAR_CLI not set (run through ctest)")


def run_cli(*args, cwd=None):
    r = subprocess.run([CLI, "-q", *map(str, args)], capture_output=True, text=True, cwd=cwd)
    assert r.returncode == 0, r.stderr
    return r


def read_lines(path):
    return [json.loads(line) for line in open(path, encoding="utf-8") if line.strip()]


def positions(line):
    """Every 3-vector of every object (p1, p2, mp, task frame position ...) of a line."""
    out = []
    for o in line.get("objects") or []:
        for k in ("p1", "p2", "ip", "mp"):
            if o.get(k) is not None:
                out.append(o[k])
        if o.get("task_frame"):
            out.append(o["task_frame"]["position"])
    return out


def assert_same_lines(py_lines, cli_lines):
    assert len(py_lines) == len(cli_lines) > 0
    worst = 0.0
    for p, c in zip(py_lines, cli_lines):
        assert p == c, f"{c['image']}: keys differ: {[k for k in set(p) | set(c) if p.get(k) != c.get(k)]}"
        for a, b in zip(positions(p), positions(c)):
            worst = max(worst, max(abs(x - y) for x, y in zip(a, b)))
    assert worst <= 1e-9


@need_cli
def test_features_equal_cli_on_the_mixed_sample(tmp_path):
    out = tmp_path / "cli.jsonl"
    run_cli("features", MIXED / "frames", "--rig", MIXED / "rig.yaml", "--out", out)
    cli = read_lines(out)
    perception = ajar.DoorPerception(ajar.load_rig(MIXED / "rig.yaml"), mode="features")
    py = [perception.process_file(c["image"], right=False) for c in cli]
    assert_same_lines(py, cli)
    assert sum(len(positions(line)) for line in py) > 0  # the sample has measured handles


@need_cli
@pytest.mark.parametrize("hand", [False, True])
def test_track_equal_cli_on_the_sequence_sample(tmp_path, hand):
    out = tmp_path / "cli.jsonl"
    extra = ["--hand", SEQUENCE / "hand.csv"] if hand else []
    run_cli("track", SEQUENCE / "frames", "--out", out, *extra)
    cli = read_lines(out)
    perception = ajar.DoorPerception(ajar.load_rig(SEQUENCE / "rig.yaml"), mode="stereo",
                                     hand_trajectory=SEQUENCE / "hand.csv" if hand else None)
    py = [perception.process_file(c["image"], depth=False, scan=False) for c in cli]
    assert_same_lines(py, cli)
    s = perception.stereo_summary()
    assert s["frames"] == len(cli) and s["measured"] > 0
    assert (s["fused"] > 0) == hand


@need_cli
@pytest.mark.parametrize("front_crops", [0, 2])
def test_detect_equal_cli(tmp_path, front_crops):
    out = tmp_path / "cli.jsonl"
    run_cli("detect", MIXED / "frames", "--front-crops", str(front_crops), "--out", out)
    cli = read_lines(out)
    det = ajar.Detector(front_crops=front_crops)
    assert "handle" in det.class_names
    for c in cli:
        r = det.detect(cv2.imread(c["image"]), name=c["image"])
        timing = r.pop("timing")
        assert timing["inference_ms"] > 0
        assert r == c


def test_numpy_inputs_give_the_file_result():
    rig = ajar.load_rig(MIXED / "rig.yaml")
    a = ajar.DoorPerception(rig, mode="features")
    b = ajar.DoorPerception(rig, mode="features")
    for stem in ("000000", "000003"):
        path = MIXED / "frames" / f"{stem}.png"
        from_file = a.process_file(path, right=False)
        from_arrays = b.process(cv2.imread(str(path)), depth=cv2.imread(str(MIXED / "frames" / f"{stem}_depth.png"), -1),
                                scan=ajar.load_scan(MIXED / "frames" / f"{stem}_scan.csv"), image=str(path))
        assert from_arrays == from_file
        # Float metres give what uint16 millimetres give.
        mm = cv2.imread(str(MIXED / "frames" / f"{stem}_depth.png"), -1)
        c = ajar.DoorPerception(rig, mode="features")
        from_metres = c.process(cv2.imread(str(path)), depth=mm.astype(np.float32) / 1000.0,
                                scan=ajar.load_scan(MIXED / "frames" / f"{stem}_scan.csv"), image=str(path))
        assert np.allclose(positions(from_metres), positions(from_file), atol=1e-6, rtol=0)


@need_cli
def test_given_boxes_equal_cli_truth_boxes_and_pictures(tmp_path):
    out = tmp_path / "cli.jsonl"
    run_cli("features", MIXED / "frames", "--rig", MIXED / "rig.yaml", "--boxes", f"truth={MIXED / 'truth.jsonl'}",
            "--out", out)
    cli = {pathlib.Path(c["image"]).stem: c for c in read_lines(out)}
    p = ajar.DoorPerception(ajar.load_rig(MIXED / "rig.yaml"), mode="features", load_detector=False, draw=True)
    measured = 0
    for t in read_lines(MIXED / "truth.jsonl"):
        stem = pathlib.Path(t["image"]).stem
        objs = [o for o in t["objects"] if o.get("box")]
        img = cv2.imread(str(MIXED / t["image"]))
        line = p.process(img, depth=cv2.imread(str(MIXED / "frames" / f"{stem}_depth.png"), -1),
                         scan=ajar.load_scan(MIXED / "frames" / f"{stem}_scan.csv"),
                         handles=[o["box"] for o in objs if o["class"] == "handle"],
                         fronts=[o for o in objs if o["class"] != "handle"],
                         image=cli[stem]["image"])
        assert line == cli[stem]
        measured += sum(o.get("status") == "measured" for o in line["objects"])
        pic = p.picture
        assert pic.shape == img.shape and pic.dtype == np.uint8 and not np.array_equal(pic, img)
    assert measured > 0
    with pytest.raises(ValueError):  # no boxes and no detector
        p.process(img)


@need_cli
def test_synth_render_equals_the_cli_dataset(tmp_path):
    run_cli("synth", "--out", tmp_path, "--seed", 11, "--frames", 3, "--sensors", "stereo,depth")
    truth = read_lines(tmp_path / "truth.jsonl")
    for i in range(3):
        s = ajar.synth.render(i, seed=11, frames=3, sensors="stereo,depth")
        assert s["truth"] == truth[i]
        assert np.array_equal(s["left"], cv2.imread(str(tmp_path / truth[i]["image"])))
        stem = pathlib.Path(truth[i]["image"]).stem
        assert np.array_equal(s["right"], cv2.imread(str(tmp_path / "frames" / f"{stem}_right.png")))
        mm = cv2.imread(str(tmp_path / "frames" / f"{stem}_depth.png"), -1).astype(np.float64)
        valid = (mm > 0) & np.isfinite(s["depth_m"])
        assert valid.mean() > 0.5
        assert np.abs(s["depth_m"][valid] - mm[valid] / 1000.0).max() <= 0.0005 + 1e-6
        assert s["camera_from_world"].shape == (4, 4)
    assert s["rig"].baseline_m == pytest.approx(ajar.load_rig(tmp_path / "rig.yaml").baseline_m)
    ajar.synth.write_dataset(tmp_path / "py", seed=11, frames=3, sensors="stereo,depth")
    assert (tmp_path / "py" / "truth.jsonl").read_bytes() == (tmp_path / "truth.jsonl").read_bytes()


def test_calibration_loaders_and_errors(tmp_path):
    rig = ajar.load_rig(SEQUENCE / "rig.yaml")
    assert rig.right is not None and rig.baseline_m > 0
    assert rig.left.K.shape == (3, 3) and rig.left.K[0, 0] == rig.left.fx
    px = rig.left.project([0.1, -0.05, 2.0])
    ray = rig.left.unproject(px)
    assert ray / ray[2] * 2.0 == pytest.approx([0.1, -0.05, 2.0], abs=1e-9)
    assert rig.left.project([0, 0, -1]) is None
    rig.save(tmp_path / "rig.yaml")
    again = ajar.load_rig(tmp_path / "rig.yaml")
    assert np.allclose(again.right_from_left, rig.right_from_left) and again.left.fx == rig.left.fx
    with pytest.raises(ValueError, match="rotation"):
        rig.right_from_left = np.diag([-1.0, 1, 1, 1])
    (tmp_path / "bad.yaml").write_text("left:\n  image_width: 640\n")
    with pytest.raises(RuntimeError, match="bad.yaml"):
        ajar.load_rig(tmp_path / "bad.yaml")
    with pytest.raises(RuntimeError, match="nope.yaml"):
        ajar.load_camera_info(tmp_path / "nope.yaml")
    scan = ajar.load_scan(MIXED / "frames" / "000000_scan.csv")
    assert len(scan["ranges"]) > 10 and scan["angle_increment"] != 0
    lines, errors = ajar.read_jsonl(MIXED / "truth.jsonl")
    assert len(lines) == len(read_lines(MIXED / "truth.jsonl")) and errors == []


def test_bad_arrays_are_clear_errors():
    rig = ajar.load_rig(MIXED / "rig.yaml")
    p = ajar.DoorPerception(rig, mode="features", load_detector=False)
    img = np.zeros((480, 640, 3), np.uint8)
    with pytest.raises(TypeError, match="uint8"):
        p.process(img.astype(np.float32), handles=[[10, 10, 20, 20]])
    with pytest.raises(ValueError, match="shape"):
        p.process(np.zeros((480, 640, 2), np.uint8), handles=[[10, 10, 20, 20]])
    with pytest.raises(TypeError, match="depth"):
        p.process(img, depth=np.zeros((480, 640), np.int8), handles=[[10, 10, 20, 20]])
    with pytest.raises(ValueError):  # depth of another size than the rig's camera
        p.process(img, depth=np.ones((240, 320), np.float32), handles=[[10, 10, 20, 20]])
    with pytest.raises(ValueError, match="w and h"):
        p.process(img, handles=[[10, 10, 0, 20]])
    with pytest.raises(ValueError):  # an image of another size than the rig's camera
        p.process(np.zeros((100, 100, 3), np.uint8), handles=[[10, 10, 20, 20]])
    with pytest.raises(TypeError, match="unknown option"):
        ajar.Detector(no_such_option=1)
    with pytest.raises(TypeError, match="unknown option"):
        ajar.synth.render(0, colour="red")
    # Non-contiguous views and grey images are accepted (converted), with the same result.
    path = MIXED / "frames" / "000000.png"
    bgr = cv2.imread(str(path))
    wide = np.zeros((480, 1280, 3), np.uint8)
    wide[:, ::2] = bgr
    q = ajar.DoorPerception(rig, mode="features", load_detector=False)
    box = [[234.7, 263.3, 32.3, 30.9]]
    assert q.process(wide[:, ::2], handles=box) == ajar.DoorPerception(rig, mode="features", load_detector=False).process(bgr, handles=box)


def test_stereo_pipeline_tracks_the_sequence_handle():
    rig = ajar.load_rig(SEQUENCE / "rig.yaml")
    truth = read_lines(SEQUENCE / "truth.jsonl")
    tracker = ajar.StereoPipeline(rig)
    tracker.init_box(truth[0]["objects"][0]["box"])
    errors, doors = [], 0
    for t in truth:
        left = cv2.imread(str(SEQUENCE / t["image"]))
        right = cv2.imread(str(SEQUENCE / t["image"].replace(".png", "_right.png")))
        r = tracker.update(left, right)
        assert r["object"]["status"] in ("measured", "predicted", "lost")
        doors += r["door"] is not None
        if r["object"]["status"] == "measured":
            errors.append(np.linalg.norm(np.subtract(r["object"]["mp"], t["objects"][0]["mp"])))
    assert len(errors) >= len(truth) // 3
    assert np.median(errors) < 0.06  # the README's figure for this sample is a 49 mm median (issue 33)
    assert doors > 0


def test_threads_each_with_their_own_perception_agree():
    rig = ajar.load_rig(MIXED / "rig.yaml")
    paths = sorted((MIXED / "frames").glob("0000[0-9][0-9].png"))
    paths = [p for p in paths if "_" not in p.stem][:4]
    sequential = [ajar.DoorPerception(rig, mode="features").process_file(p, right=False) for p in paths]
    results = [None] * len(paths)

    def work(i):
        results[i] = ajar.DoorPerception(rig, mode="features").process_file(paths[i], right=False)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(paths))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == sequential


@pytest.mark.skipif(not BUILD, reason="AJAR_BUILD_DIR not set (run through ctest)")
def test_installed_package_imports_from_the_prefix(tmp_path):
    prefix = tmp_path / "prefix"
    r = subprocess.run(["cmake", "--install", BUILD, "--prefix", str(prefix)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    inits = list(prefix.glob("lib/python3*/dist-packages/ajar/__init__.py"))
    assert len(inits) == 1, list(prefix.rglob("__init__.py"))
    code = ("import ajar, sys; rig = ajar.load_rig(sys.argv[1]); print(ajar.__file__); "
            "print(ajar.model_search_path()[0])")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AJAR_MODEL_DIR")}
    env["PYTHONPATH"] = str(inits[0].parent.parent)
    r = subprocess.run([sys.executable, "-c", code, str(MIXED / "rig.yaml")], capture_output=True, text=True, env=env,
                       cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    file, models = r.stdout.split()
    assert file.startswith(str(prefix)) and models.startswith(str(prefix))  # the installed copy, its models


def test_readme_python_example_runs_as_written():
    example = ROOT / "examples" / "readme" / "task_frames.py"
    assert example.read_text() in (ROOT / "README.md").read_text(), "README.md must show examples/readme/task_frames.py as it is"
    r = subprocess.run([sys.executable, str(example)], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    lines = [json.loads(line) for line in r.stdout.splitlines()]
    assert len(lines) >= 5 and all(len(line["task_frame"]) == 3 for line in lines)


def test_opencv_stereo_calib_files(tmp_path):
    fs = cv2.FileStorage(str(tmp_path / "intrinsics.yml"), cv2.FILE_STORAGE_WRITE)
    for k, v in (("M1", np.array([[700.0, 0, 320], [0, 700, 240], [0, 0, 1]])), ("D1", np.zeros((1, 5))),
                 ("M2", np.array([[701.0, 0, 321], [0, 701, 239], [0, 0, 1]])), ("D2", np.zeros((1, 5)))):
        fs.write(k, v)
    fs.release()
    fs = cv2.FileStorage(str(tmp_path / "extrinsics.yml"), cv2.FILE_STORAGE_WRITE)
    fs.write("R", np.eye(3))
    fs.write("T", np.array([[-3.33], [0.0], [0.0]]))
    fs.release()
    with pytest.raises(RuntimeError, match="image_width"):
        ajar.load_rig(tmp_path / "intrinsics.yml")
    with pytest.warns(UserWarning, match="chessboard"):
        rig = ajar.load_opencv_stereo(tmp_path / "intrinsics.yml", image_size=(640, 480))
    assert rig.left.width == 640 and rig.baseline_m == pytest.approx(3.33)


@need_cli
def test_eval_features_gives_the_numbers_of_eval_features_eval_py(tmp_path):
    # The same protocol from the tool (ajar::MatchFeatures / SummariseFeatures) as from the eval
    # script, on a fresh synthetic set.
    pytest.importorskip("matplotlib")
    run_cli("synth", "--out", tmp_path / "s", "--frames", 8, "--seed", 4242, "--sensors", "depth,laser")
    run_cli("features", tmp_path / "s" / "frames", "--rig", tmp_path / "s" / "rig.yaml", "--out", tmp_path / "f.jsonl")
    run_cli("eval", "features", tmp_path / "f.jsonl", "--truth", tmp_path / "s" / "truth.jsonl", "--json", tmp_path / "a.json",
            "--plot", tmp_path / "cdf.png")
    script = ROOT / "eval" / "features_eval.py"
    r = subprocess.run([sys.executable, str(script), "--truth", str(tmp_path / "s" / "truth.jsonl"), "--run",
                        f"x={tmp_path / 'f.jsonl'}", "--out-md", str(tmp_path / "b.md"), "--fig-dir", str(tmp_path / "fig"),
                        "--json", str(tmp_path / "b.json")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    a = json.load(open(tmp_path / "a.json"))
    b = json.load(open(tmp_path / "b.json"))["x"]
    assert a["targets"] == b["n"] and a["matched"] == b["matched"] and a["measured"] == b["measured"] > 0

    def same(x, y):
        return (x is None and (y is None or math.isnan(y))) or (x is not None and abs(x - y) <= 1e-9 * max(1.0, abs(y)))
    for key, stats in (("p1_mm", "p1"), ("p2_mm", "p2"), ("v1_deg", "v1"), ("p1_img_px", "p1_img_px")):
        assert same(a[key]["median"], b[stats][0]) and same(a[key]["mean"], b[stats][1]) and same(a[key]["p95"], b[stats][2]), key
    for key in ("within_2cm", "within_2cm_measured", "nees_in95", "turn_accuracy", "type_accuracy"):
        assert same(a[key], b[key.replace("turn_accuracy", "turn_acc").replace("type_accuracy", "type_acc")]), key
    assert same(a["nees"]["mean"], b["nees_mean"])
    assert all(same(x, y) for x, y in zip(a["p1_axis_mae_mm"], b["mae_xyz"]))
    cdf = cv2.imread(str(tmp_path / "cdf.png"))
    assert cdf.shape == (600, 800, 3)


def test_video_reader_frames_equal_the_written_frames_and_feed_the_tracker(tmp_path):
    frames = sorted(p for p in (SEQUENCE / "frames").glob("*.png") if "_" not in p.stem)
    for suffix, name in (("", "door.avi"), ("_right", "door_right.avi")):
        w = cv2.VideoWriter(str(tmp_path / name), cv2.VideoWriter_fourcc(*"MJPG"), 15, (480, 360))
        for f in frames:
            w.write(cv2.imread(str(f).replace(".png", suffix + ".png")))
        w.release()
    left, right = ajar.VideoReader(tmp_path / "door.avi"), ajar.VideoReader(tmp_path / "door_right.avi")
    assert left.fps == pytest.approx(15) and left.frame_count == len(frames)
    decoded = cv2.VideoCapture(str(tmp_path / "door.avi"))
    p = ajar.DoorPerception(ajar.load_rig(SEQUENCE / "rig.yaml"), mode="stereo")
    n = measured = 0
    for l, r in zip(left, right):
        ok, ref = decoded.read()
        assert ok and np.array_equal(l["bgr"], ref)  # the frames OpenCV decodes, unchanged
        assert l["index"] == n and l["t_s"] == pytest.approx(n / 15, abs=1e-3)
        line = p.process(l["bgr"], right=r["bgr"], t_s=l["t_s"], image="door.avi")
        assert line["t_s"] == l["t_s"]
        measured += line["objects"][0]["status"] == "measured"
        n += 1
    assert n == len(frames) and measured > n // 3
    with pytest.raises(RuntimeError, match="nope.mp4"):
        ajar.VideoReader(tmp_path / "nope.mp4")
