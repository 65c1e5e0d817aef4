#!/usr/bin/python3
"""ROS 1 round trip of ajar_ros_node (issue 35), with real ROS: a master on localhost, the node, a bag
made from a bundled sample by `ajar bag write` and played by `rosbag play`; every published line and
task frame is compared with the `ajar` tool's JSON on the same sample's files.

  node_roundtrip.py --ajar build/cli/ajar --node build/ros/ajar_ros_node --mode rgbd|stereo --work DIR

Checks: one ajar/1 line per bag frame (no lost message: header.seq 0..N-1 all answered), the task
frames (PoseWithCovarianceStamped) equal the CLI's to 1e-9 m / 1e-9 in the quaternion and
covariance, stamped with the image's stamp in the camera's frame; the markers arrive.
Exit code 0 = pass, 1 = a check failed, 77 = ROS missing (ctest SKIP_RETURN_CODE).
"""
import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "datasets" / "samples"
sys.path.insert(0, str(ROOT / "ros" / "tools"))
from ros_local import LocalMaster, stop  # noqa: E402


def fail(msg):
    print("FAIL: " + msg, file=sys.stderr)
    sys.exit(1)


def run(cmd, **kw):
    print("+ " + " ".join(str(c) for c in cmd), file=sys.stderr)
    subprocess.run([str(c) for c in cmd], check=True, **kw)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ajar", required=True)
    ap.add_argument("--node", required=True)
    ap.add_argument("--mode", choices=["rgbd", "stereo"], required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--timeout", type=float, default=240.0)
    a = ap.parse_args()
    for tool in ("rosmaster", "rosbag"):
        if shutil.which(tool) is None:
            print(f"SKIP: {tool} not found (Debian python3-rosmaster, python3-rosbag; scripts/install-deps)")
            return 77
    try:
        import rospy  # noqa: F401
        from geometry_msgs.msg import PoseWithCovarianceStamped
        from std_msgs.msg import String
        from visualization_msgs.msg import MarkerArray
    except ImportError as e:
        print(f"SKIP: {e} (Debian python3-rospy, python3-geometry-msgs, python3-visualization-msgs)")
        return 77

    work = Path(a.work)
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    sample = SAMPLES / ("mixed" if a.mode == "rgbd" else "sequence")
    rig = sample / "rig.yaml"
    bag = work / "sample.bag"
    ref = work / "cli.jsonl"
    # The bag, and the CLI's answer on the same files.
    if a.mode == "rgbd":
        run([a.ajar, "-q", "bag", "write", sample / "frames", "--rig", rig, "--bag", bag, "--no-right", "--no-scan"])
        run([a.ajar, "-q", "features", sample / "frames", "--rig", rig, "--sensor", "depth", "--detector-profile", "default",
             "-o", ref])
    else:
        run([a.ajar, "-q", "bag", "write", sample / "frames", "--rig", rig, "--bag", bag, "--no-depth", "--no-scan"])
        run([a.ajar, "-q", "track", sample / "frames", "--rig", rig, "-o", ref])
    cli = [json.loads(line) for line in ref.read_text().splitlines()]
    n = len(cli)

    procs = []
    node_log = open(work / "node.log", "w")
    try:
        local = LocalMaster(work)
        with local as env:
            lines, poses, markers = [], [], []
            rospy.init_node("ajar_test", anonymous=True, disable_signals=True)
            rospy.Subscriber("/ajar/result", String, lambda m: lines.append(json.loads(m.data)), queue_size=1000)
            rospy.Subscriber("/ajar/task_frames", PoseWithCovarianceStamped, lambda m: poses.append(m), queue_size=1000)
            rospy.Subscriber("/ajar/markers", MarkerArray, lambda m: markers.append(m), queue_size=1000)
            # The node: rig from the bag's camera_info (+ the rig file's camera height), default profile.
            height = [ln.split(":")[1].strip() for ln in rig.read_text().splitlines() if ln.startswith("camera_height_m")][0]
            cmd = [a.node, "__name:=ajar", "image:=/camera/image_raw", "camera_info:=/camera/camera_info",
                   "_queue_size:=1000", "_approximate_sync:=false", f"_camera_height_m:={height}", f"_mode:={a.mode}"]
            if a.mode == "rgbd":
                cmd += ["depth:=/camera/depth/image_raw", "_detector_profile:=default"]
            else:
                cmd += ["right/image:=/camera/right/image_raw", "right/camera_info:=/camera/right/camera_info"]
            print("+ " + " ".join(str(c) for c in cmd), file=sys.stderr)
            procs.append(subprocess.Popen([str(c) for c in cmd], env=env, stdout=node_log, stderr=subprocess.STDOUT))
            # Subscribed on both ends before the bag plays (--wait-for-subscribers covers the node's side).
            t0 = time.time()
            while True:
                if "/ajar" in local.subscribers("/camera/image_raw") and all(
                        any(n.startswith("/ajar_test") for n in local.subscribers(t)) for t in ("/ajar/result", "/ajar/task_frames")):
                    break
                if procs[-1].poll() is not None:
                    fail("ajar_ros_node exited: " + (work / "node.log").read_text()[-2000:])
                if time.time() - t0 > 60:
                    fail("the node did not subscribe in 60 s: " + (work / "node.log").read_text()[-2000:])
                time.sleep(0.2)
            time.sleep(1.0)  # publisher <-> subscriber connections of the test's own subscribers
            run(["rosbag", "play", "-q", "--wait-for-subscribers", bag], env=env)
            t0 = time.time()
            while len(lines) < n and time.time() - t0 < a.timeout:
                if procs[-1].poll() is not None:
                    break
                time.sleep(0.2)
            time.sleep(0.5)
            stop(procs)
            rospy.signal_shutdown("done")
    finally:
        stop(procs)
        node_log.close()
    log = (work / "node.log").read_text()
    print(log[-1500:], file=sys.stderr)

    # No lost message: one line per frame, in order.
    if len(lines) != n:
        fail(f"{len(lines)} lines for the {n} frames of the bag (lost messages)")
    if [ln.get("frame") for ln in lines] != list(range(n)):
        fail("frames answered out of order or missing: " + str([ln.get("frame") for ln in lines]))
    stamps = [1.0 + k / 15.0 for k in range(n)]
    # The same task frames as the CLI, in the same order.
    want, got_lines = [], []
    for k, (c, r) in enumerate(zip(cli, lines)):
        if r.get("error"):
            fail(f"frame {k}: the node's error {r['error']}")
        if abs(r["t_s"] - stamps[k]) > 1e-6:
            fail(f"frame {k}: t_s {r['t_s']} is not the image stamp {stamps[k]}")
        co = [o for o in (c.get("objects") or []) if o.get("task_frame")]
        ro = [o for o in (r.get("objects") or []) if o.get("task_frame")]
        if len(co) != len(ro):
            fail(f"frame {k}: {len(ro)} task frames, the CLI {len(co)}")
        for x, y in zip(co, ro):
            want.append((k, x["task_frame"]))
            got_lines.append(y["task_frame"])
    if len(poses) != len(want):
        fail(f"{len(poses)} PoseWithCovarianceStamped messages for the CLI's {len(want)} task frames")
    worst = 0.0
    frame_id = "camera"
    for (k, tf), line_tf, msg in zip(want, got_lines, poses):
        p = msg.pose.pose.position
        q = msg.pose.pose.orientation
        pos = [p.x, p.y, p.z]
        quat = [q.x, q.y, q.z, q.w]
        dp = max(abs(u - v) for u, v in zip(pos, tf["position"]))
        dl = max(abs(u - v) for u, v in zip(line_tf["position"], tf["position"]))
        # ajar/1 writes the quaternion x y z w, as geometry_msgs/Quaternion.
        wq = tf["orientation"]
        dq = max(abs(u - v) for u, v in zip(quat, wq))
        dc = max(abs(u - v) for u, v in zip(msg.pose.covariance, tf["covariance"])) if tf.get("covariance") else 0.0
        worst = max(worst, dp, dl)
        if dp > 1e-9 or dl > 1e-9 or dq > 1e-9 or dc > 1e-9:
            fail(f"frame {k}: task frame differs from the CLI's: position {dp:.3g} m (line {dl:.3g}), quaternion {dq:.3g}, "
                 f"covariance {dc:.3g}")
        if abs(msg.header.stamp.to_sec() - stamps[k]) > 1e-6:
            fail(f"frame {k}: pose stamp {msg.header.stamp.to_sec()} is not the image's {stamps[k]}")
        if msg.header.frame_id != frame_id or tf["frame_id"] != frame_id:
            fail(f"frame {k}: frame_id {msg.header.frame_id!r} (CLI {tf['frame_id']!r}), expected {frame_id!r}")
    if len(markers) != n:
        fail(f"{len(markers)} marker arrays for {n} frames")
    print(f"PASS: {a.mode}: {n} frames, {len(poses)} task frames equal to the CLI's (max position difference "
          f"{worst:.3g} m), no lost message")
    return 0


if __name__ == "__main__":
    sys.exit(main())
