#!/usr/bin/python3
"""The bad-input corpus (issues 36, 37): every kind of bad input a robot's unchecked files and
streams can hand the `ajar` tool, made here from the bundled samples (no binary blobs), each run
through the real CLI with the expectation a user has:

  * the exit code (0 only when every input was fine; 1 when an input failed; 2 for a usage error),
  * a message on stderr (or on the input's own "error" line) naming the file and the problem,
  * the other inputs' lines written and intact (valid ajar/1 JSON, error null),
  * no hang (each run is killed after its time bound and counts as a failure),
  * no sanitizer report (AddressSanitizer, LeakSanitizer, UndefinedBehaviorSanitizer) on stderr.

    tests/badinput/corpus.py --cli build/cli/ajar --work /tmp/bad            # every kind
    tests/badinput/corpus.py --cli build/cli/ajar --work /tmp/bad --case fifo_input
    tests/badinput/corpus.py --list                                           # kind names (ctest)

ctest runs one test per kind (badinput.<kind>). The corpus files of a kind stay in WORK/<kind>/.
"""
import argparse
import json
import os
import pathlib
import shutil
import stat
import struct
import subprocess
import sys
import time
import zlib

ROOT = pathlib.Path(__file__).resolve().parents[2]
MIXED = ROOT / "datasets" / "samples" / "mixed"
SEQ = ROOT / "datasets" / "samples" / "sequence"
SANITIZER_MARKS = ("ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "runtime error:",
                   "SUMMARY: UndefinedBehaviorSanitizer", "SUMMARY: AddressSanitizer")
CASES = {}


def case(kind, timeout=60):
    """Registers a kind: fn(d) builds its files in folder d and returns a Run."""
    def reg(fn):
        CASES[fn.__name__] = (kind, fn, timeout)
        return fn
    return reg


class Run:
    """One CLI run and what must hold after it."""

    def __init__(self, args, code, err=(), good=None, bad=(), out=None, check=None, stdout_to=None, env=None,
                 unprivileged=False):
        self.args = args            # argv after `ajar` (str items; paths relative to the case folder)
        self.code = code            # expected exit code
        self.err = err              # substrings stderr must hold
        self.good = good            # number of output lines with "error": null (None: not checked)
        self.bad = bad              # (input substring, error substring): an output line with that error
        self.out = out              # output file (relative) to read the lines from; None = stdout
        self.check = check          # fn(lines, stderr) -> None, raises AssertionError
        self.stdout_to = stdout_to  # a path stdout is redirected to (e.g. /dev/full)
        self.env = env or {}
        self.unprivileged = unprivileged  # run as user nobody (root reads files whatever their mode)


# ---------------------------------------------------------------------------------------------
# File makers (PNG written by hand so the corpus needs nothing but the standard library)

def png(path, w, h, channels=3, depth=8, fill=128, limit_rows=None):
    """A valid PNG (colour type from channels: 1 grey, 2 grey+alpha, 3 RGB, 4 RGBA); limit_rows
    writes only that many rows of data (a header that promises more than the file holds)."""
    ctype = {1: 0, 2: 4, 3: 2, 4: 6}[channels]
    bpp = channels * depth // 8
    rows = h if limit_rows is None else limit_rows
    sample = fill.to_bytes(depth // 8, "big")
    raw = b"".join(b"\0" + sample * (w * channels) for _ in range(rows))
    assert len(sample) * channels == bpp

    def chunk(t, data):
        return struct.pack(">I", len(data)) + t + data + struct.pack(">I", zlib.crc32(t + data) & 0xFFFFFFFF)
    data = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, depth, ctype, 0, 0, 0))
    data += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    pathlib.Path(path).write_bytes(data)
    return path


def jpeg_header_only(path, w, h):
    """SOI + a baseline SOF0 declaring w x h, then nothing: a bomb header / truncated JPEG."""
    sof = b"\xff\xc0" + struct.pack(">HBHHB", 17, 8, h, w, 3) + b"\x01\x22\x00\x02\x11\x01\x03\x11\x01"
    pathlib.Path(path).write_bytes(b"\xff\xd8" + sof)
    return path


def write(path, text):
    p = pathlib.Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


def good_images(d, n=2, sub="f"):
    """n sample colour images (with no companions) in d/sub."""
    (d / sub).mkdir(parents=True, exist_ok=True)
    for i in range(n):
        shutil.copy(MIXED / "frames" / f"{i:06d}.png", d / sub / f"{i:06d}.png")
    return sub


def mixed_frames(d, stems=(0, 1), companions=("_depth.png", "_scan.csv"), sub="f"):
    (d / sub).mkdir(parents=True, exist_ok=True)
    for s in stems:
        for suffix in (".png",) + tuple(companions):
            shutil.copy(MIXED / "frames" / f"{s:06d}{suffix}", d / sub / f"{s:06d}{suffix}")
    shutil.copy(MIXED / "rig.yaml", d / "rig.yaml")
    return sub


def seq_frames(d, n=6, sub="f"):
    (d / sub).mkdir(parents=True, exist_ok=True)
    for i in range(n):
        for suffix in (".png", "_right.png"):
            shutil.copy(SEQ / "frames" / f"{i:06d}{suffix}", d / sub / f"{i:06d}{suffix}")
    shutil.copy(SEQ / "rig.yaml", d / "rig.yaml")
    shutil.copy(SEQ / "hand.csv", d / "hand.csv")
    return sub


def rig_text(**replace):
    text = (MIXED / "rig.yaml").read_text()
    for old, new in replace.items():
        old = old.replace("__", " ")
        assert old in text, old
        text = text.replace(old, new, 1)
    return text


def truth_lines(d, name="truth.jsonl", edit=None, stems=(0, 1)):
    """The sample truth of the given frames, image paths relative to d; edit(obj) changes each."""
    lines = []
    for line in (MIXED / "truth.jsonl").read_text().splitlines():
        o = json.loads(line)
        if o["frame"] not in stems:
            continue
        o["image"] = "f/" + pathlib.Path(o["image"]).name
        if edit:
            edit(o)
        lines.append(json.dumps(o))
    return write(d / name, "\n".join(lines) + "\n")


def status_not_measured(lines, _err, image_part):
    """The line of image_part has no object with status measured, and every object has a reason."""
    line = next((l for l in lines if image_part in l.get("image", "")), None)
    assert line is not None, f"no output line for {image_part}"
    objs = line.get("objects") or []
    for o in objs:
        if o.get("class") == "handle":
            assert o.get("status") != "measured", f"{image_part}: handle is measured: {json.dumps(o)[:300]}"
            assert o.get("reason"), f"{image_part}: handle without a reason: {json.dumps(o)[:300]}"


# ---------------------------------------------------------------------------------------------
# Images

@case("image")
def zero_byte_image(d):
    f = good_images(d)
    write(d / f / "empty.jpg", b"")
    return Run(["detect", f], 1, err=["empty.jpg", "file is empty"], good=2, bad=[("empty.jpg", "file is empty")])


@case("image")
def truncated_png(d):
    f = good_images(d)
    data = (d / f / "000000.png").read_bytes()
    write(d / f / "half.png", data[: len(data) // 2])
    return Run(["detect", f], 1, err=["half.png"], good=2, bad=[("half.png", "half.png")])


@case("image")
def truncated_jpeg(d):
    f = good_images(d)
    jpeg = d / "whole.jpg"
    r = subprocess.run([CLI, "synth", "--out", str(d / "syn"), "--frames", "1", "--seed", "3", "-q"], capture_output=True)
    assert r.returncode == 0, r.stderr.decode()
    # The rendered frame as a JPEG (python3-opencv, as the training tools use), cut at 700 bytes.
    try:
        import cv2
    except ImportError:
        raise Skip("python3-opencv is needed to encode the JPEG")
    assert cv2.imwrite(str(jpeg), cv2.imread(str(d / "syn" / "frames" / "000000.png"))), "cannot write the JPEG"
    write(d / f / "cut.jpg", jpeg.read_bytes()[:700])
    return Run(["detect", f], 1, err=["cut.jpg", "truncated"], good=2, bad=[("cut.jpg", "truncated")])


@case("image")
def text_named_png(d):
    f = good_images(d)
    write(d / f / "notes.png", "this is a text file with a .png name\n")
    return Run(["detect", f], 1, err=["notes.png", "cannot decode"], good=2, bad=[("notes.png", "cannot decode")])


@case("image")
def png_named_jpg(d):
    f = good_images(d)
    shutil.copy(d / f / "000000.png", d / f / "really_png.jpg")  # decoders go by content: a good image
    return Run(["detect", f], 0, good=3)


@case("image")
def one_pixel_image(d):
    f = good_images(d)
    png(d / f / "dot.png", 1, 1)
    return Run(["detect", f], 0, good=3)


@case("image")
def bomb_header_png(d):
    f = good_images(d)
    png(d / f / "bomb.png", 60000, 60000, limit_rows=1)
    return Run(["detect", f], 1, err=["bomb.png", "pixels"], good=2, bad=[("bomb.png", "limit")])


@case("image")
def bomb_header_jpeg(d):
    f = good_images(d)
    jpeg_header_only(d / f / "bomb.jpg", 60000, 60000)
    return Run(["detect", f], 1, err=["bomb.jpg"], good=2, bad=[("bomb.jpg", "bomb.jpg")])


@case("image")
def bomb_below_raised_limit(d):
    # The limit is configurable: a 3000 x 3000 image is refused under --max-pixels 1000000.
    f = good_images(d)
    png(d / f / "big.png", 3000, 3000)
    return Run(["--max-image-pixels", "1000000", "detect", f], 1, err=["big.png", "1000000"], good=2,
               bad=[("big.png", "limit")])


@case("image")
def grey_16bit_rgba_float_images(d):
    # 16-bit, grey, 4-channel and float images where 8-bit colour is expected: converted, not refused.
    f = good_images(d)
    png(d / f / "grey.png", 64, 48, channels=1)
    png(d / f / "rgba.png", 64, 48, channels=4)
    png(d / f / "rgb16.png", 64, 48, channels=3, depth=16, fill=30000)
    png(d / f / "grey16.png", 64, 48, channels=1, depth=16, fill=30000)
    return Run(["detect", f], 0, good=6)


@case("image")
def directory_named_like_image(d):
    # A folder called folder.png inside an input folder is a folder (not descended without -r), not
    # a broken image; named on the command line it is an input folder holding no images.
    f = good_images(d)
    (d / f / "folder.png").mkdir()
    return Run(["detect", f, f + "/folder.png"], 0, good=2)


@case("image")
def unreadable_image(d):
    f = good_images(d)
    p = write(d / f / "secret.png", (d / f / "000000.png").read_bytes())
    os.chmod(p, 0)
    # In the folder (listing check) and named on the command line (open error).
    return Run(["detect", f, f + "/secret.png"], 1, err=["secret.png", "ermission"], good=2,
               bad=[("secret.png", "not readable (permission denied)"), ("secret.png", "Permission denied")], unprivileged=True)


# ---------------------------------------------------------------------------------------------
# Depth

@case("depth")
def depth_wrong_size(d):
    f = mixed_frames(d, companions=("_depth.png",))
    png(d / f / "000001_depth.png", 320, 240, channels=1, depth=16, fill=1500)
    return Run(["features", f, "--rig", "rig.yaml", "--sensor", "depth", "--boxes", "truth=" + str(truth_lines(d))],
               1, err=["000001_depth.png", "320"], good=1, bad=[("000001", "000001_depth.png")])


@case("depth")
def depth_8bit(d):
    f = mixed_frames(d, companions=("_depth.png",))
    png(d / f / "000001_depth.png", 640, 480, channels=1, depth=8, fill=15)
    return Run(["features", f, "--rig", "rig.yaml", "--sensor", "depth", "--boxes", "truth=" + str(truth_lines(d))],
               1, err=["000001_depth.png", "8-bit"], good=1, bad=[("000001", "8-bit")])


@case("depth")
def depth_rgb16(d):
    f = mixed_frames(d, companions=("_depth.png",))
    png(d / f / "000001_depth.png", 640, 480, channels=3, depth=16, fill=1500)
    return Run(["features", f, "--rig", "rig.yaml", "--sensor", "depth", "--boxes", "truth=" + str(truth_lines(d))],
               1, err=["000001_depth.png", "channels"], good=1, bad=[("000001", "channels")])


@case("depth")
def depth_saturated_65535(d):
    # 65.535 m everywhere (a 16-bit "no return" code): no measured handle, a reason instead.
    f = mixed_frames(d, companions=("_depth.png",))
    png(d / f / "000001_depth.png", 640, 480, channels=1, depth=16, fill=65535)
    return Run(["features", f, "--rig", "rig.yaml", "--sensor", "depth", "--boxes", "truth=" + str(truth_lines(d))],
               0, good=2, check=lambda lines, err: status_not_measured(lines, err, "000001"))


@case("depth")
def depth_in_metres_not_mm(d):
    # Metres written as 16-bit integers (1-3 "mm"): below every sensor's minimum range, invalid.
    f = mixed_frames(d, companions=("_depth.png",))
    png(d / f / "000001_depth.png", 640, 480, channels=1, depth=16, fill=2)
    return Run(["features", f, "--rig", "rig.yaml", "--sensor", "depth", "--boxes", "truth=" + str(truth_lines(d))],
               0, good=2, check=lambda lines, err: status_not_measured(lines, err, "000001"))


@case("depth")
def depth_all_zero(d):
    f = mixed_frames(d, companions=("_depth.png",))
    png(d / f / "000001_depth.png", 640, 480, channels=1, depth=16, fill=0)
    return Run(["-q", "features", f, "--rig", "rig.yaml", "--sensor", "depth", "--boxes", "truth=" + str(truth_lines(d))],
               0, good=2, check=lambda lines, err: (status_not_measured(lines, err, "000001"), quiet_stderr(err)))


def quiet_stderr(err):
    assert len(err.splitlines()) <= 3, f"-q run printed {len(err.splitlines())} stderr lines:\n{err[:800]}"


@case("depth")
def depth_float_nan_inf_negative(d):
    # A float depth image (TIFF, metres) with NaN, inf, negative and huge values.
    f = mixed_frames(d, companions=("_depth.png",))
    import_ok = True
    try:
        import numpy as np
        import cv2
    except ImportError:
        import_ok = False
    if import_ok:
        depth = cv2.imread(str(d / f / "000001_depth.png"), cv2.IMREAD_UNCHANGED).astype(np.float32) / 1000
        depth[::7, :] = np.nan
        depth[1::7, :] = np.inf
        depth[2::7, :] = -2.0
        depth[3::7, :] = 1e30
        (d / f / "000001_depth.png").unlink()
        cv2.imwrite(str(d / f / "000001_depth.tiff"), depth)
    return Run(["features", f, "--rig", "rig.yaml", "--sensor", "depth", "--boxes", "truth=" + str(truth_lines(d))],
               0, good=2, check=lambda lines, err: finite_numbers(lines))


def finite_numbers(lines):
    def walk(v, where):
        if isinstance(v, float):
            assert v == v and abs(v) < 1e6, f"{where}: {v}"
        elif isinstance(v, dict):
            for k, x in v.items():
                walk(x, where + "." + k)
        elif isinstance(v, list):
            for i, x in enumerate(v):
                walk(x, f"{where}[{i}]")
    for l in lines:
        for o in l.get("objects") or []:
            if o.get("status") == "measured":
                for k in ("p1", "p2", "v1"):
                    walk(o.get(k), l.get("image", "") + "." + k)


# ---------------------------------------------------------------------------------------------
# Gravity companions (<stem>_gravity.json, issue 34)

def gravity_run(d, text):
    f = mixed_frames(d, companions=("_depth.png",))
    write(d / f / "000001_gravity.json", text)
    return Run(["features", f, "--rig", "rig.yaml", "--sensor", "depth", "--boxes", "truth=" + str(truth_lines(d))],
               1, err=["000001_gravity.json"], good=1, bad=[("000001", "000001_gravity.json")])


@case("gravity")
def gravity_zero(d):
    return gravity_run(d, '{"gravity_in_camera": [0, 0, 0]}')


@case("gravity")
def gravity_not_json(d):
    return gravity_run(d, '{"gravity_in_camera": [0, 1,')


# ---------------------------------------------------------------------------------------------
# Laser scans and clouds

def laser_run(d, scan_text, code, err=(), bad=(), good=1, check=None, name="000001_scan.csv"):
    f = mixed_frames(d, companions=("_scan.csv",))
    write(d / f / name, scan_text)
    if name != "000001_scan.csv":
        (d / f / "000001_scan.csv").unlink()
    return Run(["features", f, "--rig", "rig.yaml", "--sensor", "laser", "--boxes", "truth=" + str(truth_lines(d))],
               code, err=err, good=good, bad=bad, check=check)


@case("scan")
def scan_empty(d):
    return laser_run(d, "", 1, err=["000001_scan.csv", "empty"], bad=[("000001", "empty")])


@case("scan")
def scan_header_only(d):
    return laser_run(d, "angle_rad,range_m\n", 1, err=["000001_scan.csv"], bad=[("000001", "000001_scan.csv")])


@case("scan")
def scan_one_point(d):
    return laser_run(d, "angle_rad,range_m\n0.1,2.0\n", 0, good=2,
                     check=lambda lines, err: status_not_measured(lines, err, "000001"))


@case("scan")
def scan_unsorted(d):
    rows = ["angle_rad,range_m"] + [f"{a:.4f},2.0" for a in (0.0, 0.02, 0.01, 0.03, 0.04)]
    return laser_run(d, "\n".join(rows) + "\n", 1, err=["000001_scan.csv", "evenly spaced"], bad=[("000001", "evenly spaced")])


@case("scan")
def scan_nan_inf_negative_huge(d):
    text = (MIXED / "frames" / "000001_scan.csv").read_text().splitlines()
    bad_values = ["nan", "inf", "-1", "1e300", "-inf"]
    out = [text[0]] + [l if i % 5 else l.split(",")[0] + "," + bad_values[(i // 5) % 5] for i, l in enumerate(text[1:])]
    return laser_run(d, "\n".join(out) + "\n", 0, good=2, check=lambda lines, err: finite_numbers(lines))


@case("scan")
def scan_non_numeric(d):
    return laser_run(d, "angle_rad,range_m\n0.0,2.0\n0.01,two\n", 1, err=["000001_scan.csv", "line 3"],
                     bad=[("000001", "line 3")])


@case("scan")
def scan_json_wrong_types(d):
    return laser_run(d, '{"angle_min": "a", "angle_increment": 0.01, "ranges": [1, 2]}', 1,
                     err=["000001_scan.json", "angle_min"], bad=[("000001", "angle_min")], name="000001_scan.json")


@case("scan")
def scan_json_huge_increment(d):
    return laser_run(d, '{"angle_min": 0, "angle_increment": 1e300, "ranges": [1, 2, 3]}', 1,
                     err=["000001_scan.json", "angle_increment"], bad=[("000001", "angle_increment")],
                     name="000001_scan.json")


@case("cloud")
def pcd_garbage_companion(d):
    f = good_images(d)
    write(d / f / "000001_cloud.pcd", "VERSION .7\nFIELDS q\nthis is not a pcd\n")
    return Run(["inputs", f], 1, err=["000001_cloud.pcd"], good=1, bad=[("000001", "000001_cloud.pcd")])


@case("cloud")
def pcd_nan_huge_points(d):
    f = good_images(d)
    write(d / f / "000001_cloud.pcd", "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\n"
          "HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA ascii\nnan nan nan\n1e38 0 1\n0.1 0.2 1.5\n")
    return Run(["inputs", f], 0, good=2)


# ---------------------------------------------------------------------------------------------
# Calibrations

def calib_run(d, text, err, name="rig.yaml"):
    write(d / name, text)
    return Run(["calib", "show", name], 1, err=[name] + list(err))  # the file is the input: 1


@case("calibration")
def rig_zero_focal(d):
    return calib_run(d, rig_text(**{"data: [525, 0, 319.5, 0, 525,": "data: [0, 0, 319.5, 0, 525,"}), ["fx"])


@case("calibration")
def rig_negative_focal(d):
    return calib_run(d, rig_text(**{"data: [525, 0, 319.5, 0, 525,": "data: [-525, 0, 319.5, 0, 525,"}), ["fx"])


@case("calibration")
def rig_tiny_focal(d):
    return calib_run(d, rig_text(**{"data: [525, 0, 319.5, 0, 525,": "data: [1e-300, 0, 319.5, 0, 525,"}), ["fx"])


@case("calibration")
def rig_zero_baseline(d):
    return calib_run(d, rig_text(**{"-0.089999999999999997": "0"}), ["baseline"])


@case("calibration")
def rig_absurd_baseline(d):
    return calib_run(d, rig_text(**{"-0.089999999999999997": "-90000"}), ["baseline"])


@case("calibration")
def rig_nan_in_matrix(d):
    return calib_run(d, rig_text(**{"data: [525, 0, 319.5, 0, 525,": "data: [.nan, 0, 319.5, 0, 525,"}), ["camera_matrix"])


@case("calibration")
def rig_missing_field(d):
    text = "\n".join(l for l in rig_text().splitlines() if "image_height" not in l) + "\n"
    return calib_run(d, text, ["image_height"])


@case("calibration")
def rig_non_numeric(d):
    return calib_run(d, rig_text(**{"image_width: 640": "image_width: wide"}), ["image_width"])


@case("calibration")
def rig_huge_image_size(d):
    return calib_run(d, rig_text(**{"image_width: 640": "image_width: 65536"}).replace("image_height: 480", "image_height: 65536"),
                     ["image_width"])


@case("calibration")
def rig_deep_yaml(d):
    return calib_run(d, "left: " + "[" * 20000 + "]" * 20000 + "\n", ["rig.yaml"])


@case("calibration")
def rig_aliased_yaml(d):
    # "Billion laughs": nine levels of aliases, each nine times the one before.
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, 10):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]")
    lines.append("left: *a9")
    return calib_run(d, "\n".join(lines) + "\n", ["rig.yaml"])


@case("calibration")
def rig_duplicate_keys(d):
    return calib_run(d, rig_text(**{"image_width: 640": "image_width: 640\n  image_width: 320"}), ["image_width"])


@case("calibration")
def camera_info_bad_bottom_row(d):
    text = ("image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [525, 0, 319.5, 0, 525, 239.5, 0.1, 0, 1]}\n"
            "distortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n")
    return calib_run(d, text, ["camera_matrix"], name="camera_info.yaml")


def cv_stereo(T="[-0.12, 0., 0.]", R="[1., 0., 0., 0., 1., 0., 0., 0., 1.]", M1="[700., 0., 400., 0., 701., 300., 0., 0., 1.]",
              D1_rows="1", extra=""):
    def m(name, rows, cols, data):
        return f"{name}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: {data}\n"
    return ("%YAML:1.0\n---\nimage_width: 800\nimage_height: 600\n" + m("M1", 3, 3, M1) +
            m("D1", D1_rows, 5, "[-0.1, 0.01, 0., 0., 0.]") + m("M2", 3, 3, "[702., 0., 401., 0., 703., 299., 0., 0., 1.]") +
            m("D2", 1, 5, "[-0.11, 0.012, 0., 0., 0.]") + m("R", 3, 3, R) + m("T", 3, 1, T) + extra)


def stereo_calib_files(d, T="[-0.06, 0., 0.]"):
    # What OpenCV's samples/cpp/stereo_calib writes: intrinsics.yml (M1 D1 M2 D2), extrinsics.yml
    # (R T R1 R2 P1 P2 Q), no image size.
    full = cv_stereo(T=T)
    head, body = "%YAML:1.0\n---\n", full.split("image_height: 600\n", 1)[1]
    intr, rest = body.split("R: !!opencv-matrix", 1)
    write(d / "intrinsics.yml", head + intr)
    write(d / "extrinsics.yml", head + "R: !!opencv-matrix" + rest)


@case("calibration")
def opencv_stereo_calib_no_image_size(d):
    # stereo_calib's two files have no image size: an error saying how to give it, never 640x480.
    stereo_calib_files(d)
    return Run(["calib", "show", "intrinsics.yml"], 1, err=["intrinsics.yml", "image_width", "--image-size"])


@case("calibration")
def opencv_stereo_baseline_in_squares(d):
    # T in chessboard squares (3.33 "m"): legal, converted, with a warning naming the file and the unit.
    stereo_calib_files(d, T="[-3.33, 0., 0.]")
    def check(lines, err):
        assert (d / "rig.yaml").exists(), "no rig.yaml written"
    return Run(["calib", "convert", "intrinsics.yml", "--image-size", "800x600", "--out", "rig.yaml"], 0,
               err=["warning", "extrinsics.yml", "3.33 m", "chessboard squares"], check=check)


@case("calibration")
def opencv_stereo_nan_T(d):
    return calib_run(d, cv_stereo(T="[.nan, 0., 0.]"), ["T"], name="stereo.yml")


@case("calibration")
def opencv_stereo_reflection_R(d):
    return calib_run(d, cv_stereo(R="[-1., 0., 0., 0., 1., 0., 0., 0., 1.]"), ["R", "rotation"], name="stereo.yml")


@case("calibration")
def opencv_stereo_tiny_focal(d):
    return calib_run(d, cv_stereo(M1="[1e-300, 0., 400., 0., 701., 300., 0., 0., 1.]"), ["fx"], name="stereo.yml")


@case("calibration")
def opencv_stereo_bad_K(d):
    return calib_run(d, cv_stereo(M1="[700., 0., 400., 0., 701., 300., 0., 1., 1.]"), ["M1"], name="stereo.yml")


@case("calibration")
def opencv_stereo_corrupt_rows(d):
    return calib_run(d, cv_stereo(D1_rows="2000000000"), ["D1"], name="stereo.yml")


@case("calibration")
def opencv_stereo_duplicate_key(d):
    return calib_run(d, cv_stereo(extra="image_width: 801\n"), ["image_width"], name="stereo.yml")


@case("calibration")
def missing_calibration(d):
    f = seq_frames(d, n=3)
    (d / "rig.yaml").unlink()
    return Run(["track", f], 2, err=["rig.yaml"])


@case("calibration")
def mono_rig_for_track(d):
    f = seq_frames(d, n=3)
    text = (d / "rig.yaml").read_text()
    write(d / "rig.yaml", text[: text.index("right:")])
    return Run(["track", f, "--rig", "rig.yaml"], 2, err=["rig.yaml", "right"])


# ---------------------------------------------------------------------------------------------
# Sequences, trajectories, truth files, keypoints

@case("sequence", timeout=120)
def right_image_missing_mid_sequence(d):
    f = seq_frames(d, n=6)
    (d / f / "000003_right.png").unlink()
    return Run(["-q", "track", f, "--rig", "rig.yaml", "--init", "blob"], 1, err=["000003"], good=5,
               bad=[("000003", "no right image (000003_right")])


@case("sequence", timeout=120)
def right_image_wrong_size(d):
    f = seq_frames(d, n=6)
    png(d / f / "000002_right.png", 320, 240)
    return Run(["-q", "track", f, "--rig", "rig.yaml", "--init", "blob"], 1, err=["000002_right.png"], good=5,
               bad=[("000002", "000002_right.png")])


@case("trajectory", timeout=120)
def hand_trajectory_time_backwards(d):
    f = seq_frames(d, n=4)
    lines = (d / "hand.csv").read_text().splitlines()
    lines[5], lines[6] = lines[6], lines[5]
    write(d / "hand.csv", "\n".join(lines) + "\n")
    return Run(["-q", "track", f, "--rig", "rig.yaml", "--init", "blob", "--hand", "hand.csv"], 2, err=["hand.csv", "line"])


@case("trajectory", timeout=120)
def hand_trajectory_nan(d):
    f = seq_frames(d, n=4)
    lines = (d / "hand.csv").read_text().splitlines()
    lines[4] = lines[4].split(",")[0] + ",nan,0,1"
    write(d / "hand.csv", "\n".join(lines) + "\n")
    return Run(["-q", "track", f, "--rig", "rig.yaml", "--init", "blob", "--hand", "hand.csv"], 2, err=["hand.csv", "line 5"])


@case("trajectory", timeout=120)
def hand_time_offset_past_trajectory(d):
    # Frames 60 s after the trajectory ends: the hand is not extrapolated; the fused object passes
    # vision through ("vision only") and says why (docs/schema.md).
    f = seq_frames(d, n=4)
    def check(lines, _err):
        fused = [o for l in lines for o in l.get("objects") or [] if o.get("source") == "fused"]
        assert fused, "no fused objects"
        for l in lines:
            objs = l.get("objects") or []
            stereo = next((o for o in objs if o.get("source") == "stereo"), None)
            for o in objs:
                if o.get("source") != "fused":
                    continue
                assert o.get("fusion_mode") == "vision only", json.dumps(o)[:400]
                assert "after the last hand sample" in o.get("reason", ""), json.dumps(o)[:400]
                if stereo and stereo.get("mp"):
                    assert o["mp"] == stereo["mp"], (o["mp"], stereo["mp"])
    return Run(["-q", "track", f, "--rig", "rig.yaml", "--init", "blob", "--hand", "hand.csv", "--time-offset", "60"],
               0, good=4, check=check)


@case("options")
def hand_frame_rate_nan(d):
    f = seq_frames(d, n=2)
    return Run(["track", f, "--hand", "hand.csv", "--frame-rate", "nan"], 2, err=["--frame-rate"])


@case("truth")
def truth_box_zero_size(d):
    f = mixed_frames(d, companions=("_depth.png",))
    def edit(o):
        for obj in o["objects"]:
            if obj["class"] == "handle" and o["frame"] == 1:
                obj["box"][2] = 0.0
    t = truth_lines(d, edit=edit)
    return Run(["features", f, "--rig", "rig.yaml", "--sensor", "depth", "--boxes", "truth=" + str(t)], 1,
               err=["truth.jsonl", "box"], good=1, bad=[("000001", "box")])


@case("truth")
def truth_box_outside_image(d):
    f = mixed_frames(d, companions=("_depth.png",))
    def edit(o):
        for obj in o["objects"]:
            if obj["class"] == "handle" and o["frame"] == 1:
                obj["box"] = [-900.0, 560.0, 34.0, 9.0]
    t = truth_lines(d, edit=edit)
    return Run(["features", f, "--rig", "rig.yaml", "--sensor", "depth", "--boxes", "truth=" + str(t)], 1,
               err=["truth.jsonl", "box"], good=1, bad=[("000001", "box")])


@case("truth")
def truth_file_garbage_line(d):
    f = mixed_frames(d, companions=("_depth.png",))
    t = truth_lines(d)
    text = pathlib.Path(t).read_text().splitlines()
    write(t, text[0] + "\n{not json\n" + text[1] + "\n")
    return Run(["features", f, "--rig", "rig.yaml", "--sensor", "depth", "--boxes", "truth=" + str(t)], 2,
               err=["truth.jsonl", "line 2"])


@case("keypoints")
def keypoints_fit_degenerate_boxes(d):
    def edit(o):
        for obj in o["objects"]:
            if obj["class"] == "handle":
                obj["box"] = [-900.0, 50.0, 0.0, 0.0]
    t = truth_lines(d, edit=edit)
    return Run(["keypoints", "fit", str(t), "--out", "kp.json"], 1, err=["truth.jsonl", "box"])


@case("keypoints")
def keypoint_model_garbage(d):
    f = mixed_frames(d, companions=("_depth.png",))
    write(d / "kp.json", '{"schema": "ajar/keypoints/1", "kinds": {"lever": {"alpha": "x"}}}')
    return Run(["features", f, "--rig", "rig.yaml", "--sensor", "depth", "--keypoints", "kp.json",
                "--boxes", "truth=" + str(truth_lines(d))], 2, err=["kp.json"])


# ---------------------------------------------------------------------------------------------
# Files and folders

@case("files", timeout=30)
def fifo_input(d):
    f = good_images(d)
    os.mkfifo(d / f / "pipe.png")
    return Run(["detect", f], 1, err=["pipe.png", "not a regular file"], good=2, bad=[("pipe.png", "not a regular file")])


@case("files", timeout=30)
def fifo_named_directly(d):
    f = good_images(d)
    os.mkfifo(d / "pipe.png")
    return Run(["detect", f, "pipe.png"], 1, err=["pipe.png", "not a regular file"], good=2)


@case("files")
def symlink_loop(d):
    f = good_images(d)
    os.symlink("loop_b.png", d / f / "loop_a.png")
    os.symlink("loop_a.png", d / f / "loop_b.png")
    os.symlink(".", d / f / "self")
    return Run(["detect", "-r", f], 1, err=["loop_a.png"], good=2, bad=[("loop_a.png", "loop_a.png")])


@case("files")
def dangling_symlink(d):
    f = good_images(d)
    os.symlink("gone.png", d / f / "dangling.png")
    return Run(["detect", "-r", f], 1, err=["dangling.png"], good=2, bad=[("dangling.png", "dangling.png")])


@case("files")
def names_with_spaces_and_quotes(d):
    f = good_images(d)
    weird = 'door "front" it\'s \\ 1.png'
    shutil.copy(d / f / "000000.png", d / f / weird)
    def check(lines, _err):
        assert any(l["image"].endswith(weird) for l in lines), [l["image"] for l in lines]
    return Run(["detect", f], 0, good=3, check=check)


@case("files")
def non_utf8_file_name(d):
    f = good_images(d)
    raw = os.fsencode(str(d / f)) + b"/caf\xe9_\xff.png"
    shutil.copy(d / f / "000000.png", raw)
    def check(lines, _err):
        names = [l["image"] for l in lines]
        # The real bytes come back with os.fsencode (surrogate escapes, as Python writes them).
        assert any(os.fsencode(n).endswith(b"caf\xe9_\xff.png") for n in names), names
    return Run(["detect", f], 0, good=3, check=check)


@case("files")
def unreadable_subfolder(d):
    f = good_images(d)
    (d / f / "locked").mkdir()
    shutil.copy(d / f / "000000.png", d / f / "locked" / "x.png")
    os.chmod(d / f / "locked", 0)
    return Run(["detect", "-r", f], 1, err=["locked", "cannot read folder"], good=2,
               bad=[("locked", "cannot read folder")], unprivileged=True)


@case("output")
def out_into_missing_folder(d):
    f = good_images(d)
    write(d / "afile", "x")
    return Run(["detect", f, "--out", "afile/out.jsonl"], 2, err=["afile"])


@case("output")
def out_is_a_directory(d):
    f = good_images(d)
    (d / "outdir").mkdir()
    return Run(["detect", f, "--out", "outdir"], 2, err=["outdir"])


@case("output")
def out_is_an_input(d):
    f = good_images(d)
    before = (d / f / "000000.png").read_bytes()
    def check(_lines, _err):
        assert (d / f / "000000.png").read_bytes() == before, "the input image was overwritten"
    return Run(["detect", f, "--out", f + "/000000.png"], 2, err=["000000.png"], check=check)


@case("output")
def out_read_only_place(d):
    f = good_images(d)
    return Run(["detect", f, "--out", "/proc/ajar_cannot_write_here.jsonl"], 2, err=["/proc/ajar_cannot_write_here.jsonl"])


@case("output")
def stdout_full_device(d):
    f = good_images(d)
    return Run(["detect", f], 2, err=["stdout", "write failed"], stdout_to="/dev/full")


@case("output")
def draw_unwritable_folder(d):
    f = seq_frames(d, n=3)
    write(d / "afile", "x")
    return Run(["-q", "track", f, "--rig", "rig.yaml", "--init", "blob", "--draw", "afile/pics"], 2, err=["afile"])


# ---------------------------------------------------------------------------------------------
# Models

@case("model")
def garbage_onnx_model(d):
    f = good_images(d)
    write(d / "m.onnx", bytes((i * 37 + 11) % 256 for i in range(4096)))
    return Run(["detect", f, "--model", "m.onnx"], 2, err=["m.onnx"])


@case("model")
def wrong_layout_onnx_model(d):
    # A re-scorer (crops in, one probability out) given as the detector.
    f = good_images(d)
    shutil.copy(ROOT / "tests" / "detect" / "data" / "tiny_rescorer.onnx", d / "r.onnx")
    return Run(["detect", f, "--model", "r.onnx"], 2, err=["r.onnx"])


@case("model")
def garbage_names_file(d):
    f = good_images(d)
    write(d / "bin.names", bytes(range(256)))
    return Run(["detect", f, "--names", "bin.names"], 2, err=["bin.names"])


@case("model")
def empty_names_file(d):
    f = good_images(d)
    write(d / "e.names", "\n\n  \n")
    return Run(["detect", f, "--names", "e.names"], 2, err=["e.names", "no names"])


@case("model")
def garbage_sidecar(d):
    f = good_images(d)
    for ext in ("onnx", "names"):
        shutil.copy(ROOT / "models" / f"handle_detector.{ext}", d / f"m.{ext}")
    write(d / "m.json", '{"input_size": 1e12, "layout": "ajar"}')
    return Run(["detect", f, "--model", "m.onnx"], 2, err=["m.json", "input_size"])


# ---------------------------------------------------------------------------------------------
# Absurd option values

@case("options")
def threads_absurd(d):
    f = good_images(d)
    return Run(["detect", f, "--threads", "99999"], 2, err=["--threads", "256"])


@case("options")
def tiles_absurd(d):
    f = good_images(d)
    return Run(["detect", f, "--tiles", "1000"], 2, err=["--tiles"])


@case("options")
def threshold_nan(d):
    f = good_images(d)
    return Run(["detect", f, "--threshold", "nan"], 2, err=["--threshold"])


@case("options")
def range_error_is_readable(d):
    f = good_images(d)
    def check(_lines, err):
        assert max(len(w) for w in err.split()) < 40, f"unreadable number in: {err[:400]}"
    return Run(["track", f, "--hand", "x.csv", "--time-offset", "1e300"], 2, err=["--time-offset"], check=check)


@case("options")
def synth_frames_negative(d):
    return Run(["synth", "--out", "s", "--frames", "-1"], 2, err=["frames", "-1"])


@case("options")
def synth_camera_height_nan(d):
    return Run(["synth", "--out", "s", "--frames", "1", "--camera-height-m", "nan"], 2, err=["--camera-height-m"])


@case("options")
def synth_pitch_nan(d):
    return Run(["synth", "--out", "s", "--frames", "1", "--pitch-deg", "nan"], 2, err=["--pitch-deg"])


def numeric_options(sub):
    """(name, kind) of every FLOAT / INT / UINT option in `ajar SUB --help`."""
    import re
    text = subprocess.run([CLI] + sub.split() + ["--help"], capture_output=True, text=True).stdout
    return re.findall(r"^\s+(?:-\w,)?(--[\w-]+) (FLOAT|INT|UINT)\b", text, re.M)


@case("options", timeout=900)
def every_numeric_option_absurd(d):
    # Every number option of every subcommand, read from its --help: 1e300 / -1e300 for floats,
    # +-2e9 for integers must be refused (exit 2) naming the option or field, before any work.
    S = ROOT / "datasets" / "samples"
    (d / "labels").mkdir()
    inputs = {"detect": [str(S / "mixed/frames/000000.png")], "inputs": [str(S / "mixed/frames/000000.png")],
              "features": [str(S / "mixed/frames/000000.png"), "--rig", str(S / "mixed/rig.yaml")],
              "track": [str(S / "sequence/frames")], "axis": [str(S / "sequence/frames")],
              "synth": ["--out", str(d / "s"), "--frames", "1"], "prior fit": [str(d / "labels"), "--out", str(d / "p.json")],
              "prior ablate": [str(S / "mixed/frames/000000.png")],
              "keypoints fit": [str(S / "mixed/truth.jsonl"), "--out", str(d / "kp.json")]}
    allowed = {("synth", "--seed", "2000000000")}  # any non-negative seed is a seed
    holes, tried = [], 0
    for sub, args in inputs.items():
        for opt, kind in numeric_options(sub):
            for v in (("1e300", "-1e300") if kind == "FLOAT" else ("2000000000", "-2000000000")):
                if (sub, opt, v) in allowed:
                    continue
                tried += 1
                r = subprocess.run([CLI, "-q"] + sub.split() + args + [f"{opt}={v}"], capture_output=True, text=True,
                                   stdin=subprocess.DEVNULL, timeout=120 * float(os.environ.get("AJAR_CORPUS_TIME_SCALE", "1")))
                field = opt[2:].replace("-", "_")
                if r.returncode != 2 or not (opt in r.stderr or field.split("_")[0] in r.stderr):
                    holes.append(f"ajar {sub} {opt}={v}: exit {r.returncode}: {r.stderr.strip()[:160]}")
    def check(_lines, _err):
        assert tried > 60, f"only {tried} option values tried: is --help parsed?"
        assert not holes, "numbers accepted or refused without naming the option:\n" + "\n".join(holes)
    return Run(["--version"], 0, check=check, stdout_to="/dev/null")


@case("options")
def input_size_absurd(d):
    f = good_images(d)
    return Run(["detect", f, "--input-size", "100000"], 2, err=["--input-size"])



# ---------------------------------------------------------------------------------------------
# Regressions: inputs the fuzz harnesses (fuzz/, make fuzz) found crashing, as the user meets them

@case("image")
def video_corrupt_and_truncated(d):
    # A text file named .mp4 and a video cut in half: error lines naming each; the good image goes on.
    f = good_images(d)
    write(d / f / "broken.mp4", "not a video")
    try:
        import cv2
        import numpy as np
    except ImportError:
        raise Skip("python3-opencv is needed to write the test video")
    w = cv2.VideoWriter(str(d / "whole.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10, (64, 48))
    for k in range(10):
        w.write(np.full((48, 64, 3), 20 * k, np.uint8))
    w.release()
    data = (d / "whole.avi").read_bytes()
    write(d / "half.avi", data[: len(data) // 2])
    def check(lines, err):
        frames = [l for l in lines if l.get("image", "").endswith("half.avi") and l.get("error") is None]
        assert len(frames) < 10, f"{len(frames)} frames of a half video"
    return Run(["detect", str(d / f / "broken.mp4"), str(d / f), "half.avi"], 1,
               err=["broken.mp4", "cannot open video"], bad=[("broken.mp4", "cannot open video")], check=check)


@case("fuzz regression")
def fuzz_png_header_overflow(d):
    # IHDR 4278202112 x 2303741695: w * h overflowed the pixel-limit check (UBSan).
    f = good_images(d)
    head = b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + b"IHDR" + struct.pack(">IIBBBBB", 0xFEFF0000, 0x89504EFF, 8, 2, 0, 0, 0)
    write(d / f / "huge.png", head + b"\0" * 64)
    return Run(["detect", f], 1, err=["huge.png", "pixels"], good=2, bad=[("huge.png", "pixels")])


@case("fuzz regression")
def fuzz_image_dicom_decoder_abort(d):
    # 0xFF 0xEE ...: OpenCV's imdecode handed it to its GDCM (DICOM) decoder, which aborted the
    # process. Only PNG/JPEG/BMP/TIFF/PNM/WebP are decoded now.
    f = good_images(d)
    write(d / f / "noise.jpg", b"\xff" + b"\xee" * 58 + b"&" + b"\xee" * 200)
    return Run(["detect", f], 1, err=["noise.jpg", "not an image file"], good=2, bad=[("noise.jpg", "not an image file")])


@case("fuzz regression")
def fuzz_depth_not_png_tiff_exr(d):
    f = mixed_frames(d, companions=("_depth.png",))
    write(d / f / "000001_depth.png", b"\xff" + b"\xee" * 300)
    return Run(["features", f, "--rig", "rig.yaml", "--sensor", "depth", "--boxes", "truth=" + str(truth_lines(d))],
               1, err=["000001_depth.png", "not an image file"], good=1, bad=[("000001", "not an image file")])


@case("fuzz regression")
def fuzz_depth_exr_magic_dicom_inside(d):
    # EXR magic, then PNG bytes and "DICM" at byte 128: imdecode gave it to the DICOM decoder,
    # which aborted.
    f = mixed_frames(d, companions=("_depth.png",))
    body = b"v/1\x01" + (b"\x89PNG\r\n\x1a\n" + b"\x00" * 116)[:124] + b"DICM" + b"\xe4\x0c\x10\x00" * 16
    write(d / f / "000001_depth.png", body)
    return Run(["features", f, "--rig", "rig.yaml", "--sensor", "depth", "--boxes", "truth=" + str(truth_lines(d))],
               1, err=["000001_depth.png"], good=1, bad=[("000001", "000001_depth.png")])


@case("fuzz regression")
def fuzz_profiles_wrong_type(d):
    # A number as a profile's "summary": nlohmann's type_error escaped LoadDetectorProfiles.
    f = good_images(d)
    (d / "models").mkdir()
    for ext in ("onnx", "names", "json"):
        shutil.copy(ROOT / "models" / f"handle_detector.{ext}", d / "models" / f"handle_detector.{ext}")
    write(d / "models" / "detector_profiles.json",
          '{"default": "fast", "profiles": {"fast": {"model": "handle_detector.onnx", "summary": 5}}}')
    return Run(["--model-dir", "models", "detect", f], 2, err=["detector_profiles.json", "summary"])


@case("fuzz regression")
def fuzz_keypoint_model_not_an_object(d):
    # A JSON number as the keypoint model: nlohmann's type_error escaped the reader.
    f = mixed_frames(d, companions=("_depth.png",))
    write(d / "kp.json", "5")
    return Run(["features", f, "--rig", "rig.yaml", "--sensor", "depth", "--keypoints", "kp.json",
                "--boxes", "truth=" + str(truth_lines(d))], 2, err=["kp.json", "schema"])


@case("fuzz regression")
def fuzz_sidecar_number_overflow(d):
    f = good_images(d)
    for ext in ("onnx", "names"):
        shutil.copy(ROOT / "models" / f"handle_detector.{ext}", d / f"m.{ext}")
    write(d / "m.json", '{"input_size": 8888888882060862008E000000010000000000000000000000}')
    return Run(["detect", f, "--model", "m.onnx"], 2, err=["m.json"])


@case("fuzz regression")
def fuzz_opencv_stereo_key_without_name(d):
    # A map entry with an empty key under D1: std::length_error from OpenCV's FileStorage parser.
    text = (b"%YAML:1.0\n---\nimage_width: 800\nimage_height: 600\nM1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
            b"   data: [ 700., 0., 400., 0., 701., 300., 0., 0., 1. ]\nD1: !!opencv-matrix\n   rows: 1\n   : 3\n   dt: d\n"
            b"   data: [ 700., 0., 400., 0., 701., 300., 0., 0., 1. ]\nD1: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
            b"   data: [ -1.0e-01, 1.0e-02, 0., 0., 0. ]\nM2: !! 0. ]\n")
    write(d / "stereo.yml", text)
    return Run(["calib", "show", "stereo.yml"], 1, err=["stereo.yml"])


@case("fuzz regression")
def fuzz_opencv_stereo_nul_bytes(d):
    # NUL bytes in the header line: a failed assertion (cv::Exception) inside OpenCV's parser.
    text = (b"%YAML:1.0\n--" + b"\0" * 90 + b"-\nimage_width: 800\nimage_heigh 06t:0\nM1: !!opencv -1.2\n   cols: 3\n"
            b"   dt: d\n   d\xf4ata: [ 700., 0., 1. ]\nT: !!opencv-matrix\n   rows: 3\n   \xff\xff\xff\xffcols: 1\n   dt: d\n"
            b"   data:$[ -1.2e-01, 0., 0. ] ")
    write(d / "rig.yaml", text)
    return Run(["calib", "show", "rig.yaml"], 1, err=["rig.yaml"])


@case("fuzz regression")
def fuzz_pcd_field_size(d):
    # SIZE 4 2 4: PCL's fromPCLPointCloud2 copied 4 bytes from a 2-byte field (heap overflow).
    f = good_images(d)
    write(d / f / "000001_cloud.pcd", "VERSION 0.7\nFIELDS x y z\nSIZE 4 2 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\nHEIGHT 1\n"
          "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA ascii\n0.1 0.2 1.5\n0.2 0.2 1.5\n0.3 0.2 1.5\n")
    return Run(["inputs", f], 1, err=["000001_cloud.pcd", "SIZE"], good=1, bad=[("000001", "SIZE 4 or 8")])


@case("fuzz regression", timeout=30)
def fuzz_opencv_stereo_parser_hang(d):
    # OpenCV 4.6's FileStorage YAML parser never returned on this (a repeated header line): the
    # OpenCV YAML flavour is read with yaml-cpp now.
    write(d / "stereo.yml", "%YAML:1.0\n------------------------YAML:1.0\n----------------`-------4---\n4---\n0")
    return Run(["calib", "show", "stereo.yml"], 1, err=["stereo.yml"])


@case("fuzz regression", timeout=30)
def fuzz_pcd_count_huge(d):
    # COUNT 555555555552 made PCL allocate gigabytes: the header is checked before PCL reads it.
    f = good_images(d)
    write(d / f / "000001_cloud.pcd", "# .PCD v0.7\nVERSION 5.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
          "COUNT 555555555552 1 1\nWIDTH 3\nPOINTS 3\nDATA ascii\n0.1 0.2 1.5\n0.2 0.2 1.5\n0.3 0.2 1.5\n")
    return Run(["inputs", f], 1, err=["000001_cloud.pcd", "COUNT"], good=1, bad=[("000001", "COUNT")])


@case("fuzz regression")
def fuzz_pcd_two_headers_half_float(d):
    # Two FIELDS lines and a 2-byte float: PCL's readBodyASCII freed memory it never allocated (ASan).
    f = good_images(d)
    write(d / f / "000001_cloud.pcd", "VERSION 0.7\nFIELDS x y z\nSIZE 2 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\nHEIGHT 1\n"
          "FIELDS x fz z\nPOINTS 3\nDATA ascii\n0.1 0.2 1.5\n0.2 0.2 1.5\n0.3 0.2 1.5\n")
    return Run(["inputs", f], 1, err=["000001_cloud.pcd", "given twice"], good=1, bad=[("000001", "given twice")])


@case("fuzz regression")
def fuzz_pcd_key_prefix(d):
    # PCL 1.13 reads any word starting with FIELDS as FIELDS ("FIELDS0PoCloud", "FIELDSVIEWPO..."):
    # three FIELDS lines the exact-key check did not see, and readBodyASCII freed memory it never
    # allocated (ASan bad-free). Only the exact header keys are accepted now.
    f = good_images(d)
    write(d / f / "000001_cloud.pcd", b"#SION 0.7\nFIELDS0PoCloud llll fi format\nFIELDSVIEWPOENSIZ 0 0\xff\xf3\n"
          b"POINTS 3\nFIELDS x y j\nSIZE 4 4 4\nTYPE F F F\nCOTNT 1 1 1\nWIDTH 3\nDATA ascii\n0.1 0.2 rm\n")
    return Run(["inputs", f], 1, err=["000001_cloud.pcd", "unknown key"], good=1, bad=[("000001", "unknown key")])


@case("fuzz regression")
def fuzz_jsonl_frame_huge(d):
    # "frame": 1.1e54 in a truth line: its conversion to int was undefined behaviour (UBSan).
    f = mixed_frames(d, companions=("_depth.png",))
    t = truth_lines(d)
    lines = pathlib.Path(t).read_text().splitlines()
    second = json.loads(lines[1])
    second["frame"] = 1.1e54
    write(t, lines[0] + "\n" + json.dumps(second) + "\n")
    return Run(["features", f, "--rig", "rig.yaml", "--sensor", "depth", "--boxes", "truth=" + str(t)], 2,
               err=["truth.jsonl", "line 2", "frame", "whole number"])


@case("fuzz regression")
def fuzz_prior_rows_huge(d):
    # "rows": 3.2e66 in a location prior: nlohmann's get<int>() of it was undefined behaviour (UBSan).
    f = mixed_frames(d, companions=("_depth.png",))
    prior = json.loads((ROOT / "models" / "handle_prior.json").read_text())
    prior["rows"] = 3.2e66
    write(d / "prior.json", json.dumps(prior))
    return Run(["features", f, "--rig", "rig.yaml", "--sensor", "depth", "--prior", "prior.json"], 2,
               err=["prior.json", "rows", "whole number"])


@case("fuzz regression")
def fuzz_keypoint_samples_huge(d):
    # The same conversion in the keypoint model's "samples" (found reading the code after the prior's).
    f = mixed_frames(d, companions=("_depth.png",))
    model = json.loads((ROOT / "models" / "keypoints.json").read_text())
    next(iter(model["kinds"].values()))["samples"] = -1e300
    write(d / "kp.json", json.dumps(model))
    return Run(["features", f, "--rig", "rig.yaml", "--sensor", "depth", "--keypoints", "kp.json",
                "--boxes", "truth=" + str(truth_lines(d))], 2, err=["kp.json", "samples", "whole number"])


@case("fuzz regression")
def fuzz_pcd_ascii_body_garbage(d):
    # A valid header, then comment lines, NUL and control bytes as "points": PCL 1.13's readBodyASCII
    # corrupted the heap (ASan bad-free). ASCII bodies are read by ajar now. The fuzzer's input:
    f = good_images(d)
    write(d / f / "000001_cloud.pcd", b'# .SIO 0.70\nFIELDS x f z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA ascii\n#\n\n#LDS x y\x01\x00\x00\x00\x00\x00\x00\x0fIELDS \xff\xf9I 0 0 x y z\xc7IE0I 0 1 0\xe0\xd5 0 0jx z\xc70 I0EP \x7f##I\n#\n#\n# \nFIELDS x y\x01\x00\x00\x00\x00\x00\x00\x0fIELDS \xff\xf9I 0 0 x y z\xc7IE0I 0 1 0\xe0\xd5 0 0jx z\xc70 I0EP  F an\n')
    # The same body behind fields x y z reaches the ASCII reader: an error naming the data line.
    body = (d / f / "000001_cloud.pcd").read_bytes().replace(b"FIELDS x f z", b"FIELDS x y z", 1)
    write(d / f / "000000_cloud.pcd", body)
    return Run(["inputs", f], 1, err=["000000_cloud.pcd", "PCD data line", "000001_cloud.pcd", "no 'y' field"], good=0,
               bad=[("000000", "not a number"), ("000001", "no 'y' field")])


@case("fuzz regression")
def fuzz_pcd_binary_body(d):
    # A header that passes every check (WIDTH 3 HEIGHT 3, DATA binary, enough bytes) with comment
    # and junk lines around it: PCL 1.13's readBodyBinary crashed (SIGSEGV). Binary bodies are read
    # by ajar now: 9 records of x y z, 7 of them finite. The fuzzer's input:
    f = good_images(d)
    write(d / f / "000001_cloud.pcd", b'# .P*#\n\n#{##I\n#\n#tSSS#udt\nVERSION 4.3\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\nHEIGHT 3\nVIEWPOINT F 0INT 0 0# s0 0# ZE\nDATA binary\nCOLUMNS\xff# ZE\nDATA binary\nCOLUMNS\xff`CD \xff\xff`\xad\xad\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad#u\xff\xffIO3\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 -1\nWIDTH\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad\xad@\xad 3\nHEIGHT 1\nVIEWPOINT 0 7 0 1 0 0 0\nPOINTS 3\nD \x00Z\x89\xff\xff_0\x00;\xb5\xb9\x0eION 0H.5\nna\x00\nSSann')
    def check(lines, err):
        c = [l for l in lines if l["image"].endswith("000001.png")][0]["companions"]
        assert c.get("cloud_points") == 7, c
    return Run(["inputs", f], 0, good=2, check=check)


@case("fuzz regression")
def fuzz_yolo_class_id_huge(d):
    # A class id of 2.2e74: its conversion to int was undefined behaviour (UBSan).
    write(d / "labels" / "a.txt", "1 0.5 0.5 0.1 0.1\n")
    write(d / "labels" / "b.txt", "0" + "2" * 75 + " 0.5 0.4 0.8 0.1\n")
    return Run(["prior", "fit", "labels", "--out", "prior.json"], 1, err=["b.txt", "class id"])

# ---------------------------------------------------------------------------------------------
# Runner

class Skip(Exception):
    pass


def parse_lines(text, where):
    lines = []
    for i, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            o = json.loads(line)
        except json.JSONDecodeError as e:
            raise AssertionError(f"{where}: line {i} is not JSON ({e}): {line[:200]}")
        assert o.get("schema") == "ajar/1", f"{where}: line {i} lacks schema ajar/1: {line[:200]}"
        lines.append(o)
    return lines


def run_case(name, work):
    kind, fn, timeout = CASES[name]
    d = work / name
    if d.exists():
        for p in d.rglob("*"):  # chmod'ed corpus files of a previous run
            if not p.is_symlink():
                try:
                    os.chmod(p, 0o755)
                except OSError:
                    pass
        shutil.rmtree(d)
    d.mkdir(parents=True)
    r = fn(d)
    scale = float(os.environ.get("AJAR_CORPUS_TIME_SCALE", "1"))  # sanitizer builds run slower
    t0 = time.monotonic()
    stdout = open(r.stdout_to, "wb") if r.stdout_to else subprocess.PIPE
    prefix = []
    if r.unprivileged and os.geteuid() == 0:
        if not shutil.which("setpriv"):
            raise AssertionError("running as root and no setpriv (util-linux) to drop to user nobody")
        os.chmod(d, 0o755)
        prefix = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"]
        reach = subprocess.run(prefix + ["sh", "-c", f'test -x "{CLI}" && cd "{d}"'], capture_output=True)
        if reach.returncode != 0:  # e.g. a checkout under /root (mode 700): nobody cannot run the tool
            raise Skip(f"user nobody cannot reach {CLI} or {d}; the permission check needs a checkout others can read")
    try:
        p = subprocess.run(prefix + [CLI] + r.args, cwd=d, stdout=stdout, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
                           timeout=timeout * scale, env={**os.environ, **r.env})
    except subprocess.TimeoutExpired:
        raise AssertionError(f"hang: `ajar {' '.join(r.args)}` did not return within {timeout * scale:.0f} s")
    finally:
        if r.stdout_to:
            stdout.close()
    secs = time.monotonic() - t0
    out = p.stdout.decode("utf-8", "surrogateescape") if p.stdout else ""
    err = p.stderr.decode("utf-8", "replace")
    cmd = "ajar " + " ".join(r.args)
    for mark in SANITIZER_MARKS:
        assert mark not in err, f"sanitizer report from `{cmd}`:\n{err[-4000:]}"
    assert p.returncode == r.code, f"`{cmd}` exited {p.returncode}, expected {r.code}; stderr:\n{err[-2000:]}"
    for s in r.err:
        assert s in err, f"`{cmd}`: stderr does not say {s!r}:\n{err[-2000:]}"
    text = (d / r.out).read_text() if r.out else out
    lines = parse_lines(text, cmd)
    if r.good is not None:
        good = [l for l in lines if l.get("error") is None]
        assert len(good) == r.good, f"`{cmd}`: {len(good)} good lines, expected {r.good}:\n{text[:1500]}"
    for inp, msg in r.bad:
        hit = [l for l in lines if inp in l.get("image", "") and l.get("error") and msg in l["error"]]
        assert hit, f"`{cmd}`: no error line for {inp!r} saying {msg!r}:\n{text[:1500]}"
    if r.check:
        r.check(lines, err)
    return kind, secs


def main():
    global CLI
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cli", help="the ajar binary")
    ap.add_argument("--work", default="/tmp/ajar_badinput", help="folder for the corpus files")
    ap.add_argument("--case", action="append", help="run only this kind (repeatable)")
    ap.add_argument("--list", action="store_true", help="print the kind names and exit")
    a = ap.parse_args()
    if a.list:
        print(";".join(CASES))
        return 0
    if not a.cli:
        ap.error("--cli is required")
    CLI = str(pathlib.Path(a.cli).resolve())
    work = pathlib.Path(a.work)
    work.mkdir(parents=True, exist_ok=True)
    failed, skipped = [], []
    names = a.case or list(CASES)
    for n in names:
        if n not in CASES:
            print(f"corpus: unknown kind {n}", file=sys.stderr)
            return 2
        try:
            kind, secs = run_case(n, work)
            print(f"ok    {n:40s} ({kind}, {secs:.1f} s)")
        except Skip as e:
            skipped.append(n)
            print(f"skip  {n}: {e}")
        except AssertionError as e:
            failed.append(n)
            print(f"FAIL  {n}: {e}")
    print(f"corpus: {len(names) - len(failed) - len(skipped)}/{len(names)} kinds handled cleanly" +
          (f"; skipped: {', '.join(skipped)}" if skipped else "") + (f"; failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


CLI = None
if __name__ == "__main__":
    sys.exit(main())
