#!/usr/bin/python3
"""Can ajar_ros_node keep up with a 30 Hz 640x480 RGB-D stream on this machine? (issue 35)

A 300-frame bag (the mixed sample's 12 RGB-D frames written 25 times by `ajar bag write --rate 30`)
is played in real time by `rosbag play` to the node, with the live settings (queue_size 1: the
node takes the newest frame and the queues drop the rest) and each detector profile. The node counts
the frames it processed and the ones dropped before it (gaps in header.seq), and its processing time;
a rospy subscriber counts the ajar/1 lines that arrive. Writes a Markdown table to --out.

  eval/ros_rate.py --ajar build/cli/ajar --node build/ros/ajar_ros_node --out eval/sections/ros_rate.md
"""
import argparse
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "ros" / "tools"))
from ros_local import LocalMaster, stop  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ajar", required=True)
    ap.add_argument("--node", required=True)
    ap.add_argument("--work", default="out/eval/ros_rate")
    ap.add_argument("--out", default="-")
    ap.add_argument("--profiles", default="fast,default")
    ap.add_argument("--loop", type=int, default=25, help="times the 12 sample frames are written (300 frames = 10 s)")
    ap.add_argument("--repeats", type=int, default=3, help="plays per profile (the table gives each and the median)")
    a = ap.parse_args()
    import rospy
    from std_msgs.msg import String

    work = Path(a.work)
    work.mkdir(parents=True, exist_ok=True)
    sample = ROOT / "datasets" / "samples" / "mixed"
    bag = work / "rgbd30.bag"
    subprocess.run([a.ajar, "-q", "bag", "write", str(sample / "frames"), "--rig", str(sample / "rig.yaml"), "--bag", str(bag),
                    "--rate", "30", "--loop", str(a.loop), "--no-right", "--no-scan"], check=True)
    frames = 12 * a.loop
    rows = []
    local = LocalMaster(work)
    with local as env:
        rospy.init_node("ajar_rate", anonymous=True, disable_signals=True)
        for profile in a.profiles.split(","):
            for rep in range(a.repeats):
                lines = []
                sub = rospy.Subscriber("/ajar/result", String, lambda m: lines.append(1), queue_size=1000)
                log_path = work / f"node_{profile}_{rep}.log"
                log = open(log_path, "w")
                node = subprocess.Popen([a.node, "__name:=ajar", "image:=/camera/image_raw", "depth:=/camera/depth/image_raw",
                                         "camera_info:=/camera/camera_info", "_queue_size:=1", f"_detector_profile:={profile}"],
                                        env=env, stdout=log, stderr=subprocess.STDOUT)
                t0 = time.time()
                while not ("/ajar" in local.subscribers("/camera/image_raw") and local.subscribers("/ajar/result")):
                    if time.time() - t0 > 60 or node.poll() is not None:
                        raise RuntimeError("the node did not start: " + log_path.read_text()[-1500:])
                    time.sleep(0.2)
                time.sleep(1.0)
                # The first frame loads the detector (the node makes its pipeline on the first frame):
                # a warm-up bag of 12 frames, not counted.
                warm = work / "warm.bag"
                if not warm.exists():
                    subprocess.run([a.ajar, "-q", "bag", "write", str(sample / "frames"), "--rig", str(sample / "rig.yaml"),
                                    "--bag", str(warm), "--rate", "2", "--no-right", "--no-scan", "--start", "1"], check=True)
                subprocess.run(["rosbag", "play", "-q", "--wait-for-subscribers", str(warm)], env=env, check=True,
                               stdout=subprocess.DEVNULL)
                time.sleep(1.0)
                before = len(lines)
                t_play = time.time()
                subprocess.run(["rosbag", "play", "-q", str(bag)], env=env, check=True, stdout=subprocess.DEVNULL)
                play_s = time.time() - t_play
                time.sleep(1.5)
                answered = len(lines) - before
                stop([node])
                log.close()
                sub.unregister()
                text = log_path.read_text()
                found = re.findall(r"ajar: (\d+) frames processed, (\d+) image messages dropped.*processing median ([\d.]+) ms, "
                                   r"p90 ([\d.]+) ms", text)
                if not found:
                    raise RuntimeError("no summary line in " + str(log_path) + ": " + text[-1500:])
                # The last summary: the node's exit (one more every 100 frames before it).
                processed, dropped, median_ms, p90_ms = int(found[-1][0]), int(found[-1][1]), float(found[-1][2]), float(found[-1][3])
                rows.append((profile, rep, frames, answered, frames - answered, median_ms, p90_ms))
                print(f"{profile} #{rep}: {answered} of {frames} frames answered ({100 * (frames - answered) / frames:.1f} % "
                      f"dropped), node median {median_ms:.1f} ms, p90 {p90_ms:.1f} ms per frame (processed {processed} "
                      f"with the warm-up, header.seq gaps {dropped})", file=sys.stderr)
        rospy.signal_shutdown("done")
    out = ["| profile | play | frames published (30 Hz) | answered | dropped | drop rate | node processing median / p90, ms |",
           "|---|---|---|---|---|---|---|"]
    for profile, rep, n, ans, drop, ms, p90 in rows:
        out.append(f"| {profile} | {rep + 1} | {n} | {ans} | {drop} | {100 * drop / n:.1f} % | {ms:.1f} / {p90:.1f} |")
    text = "\n".join(out) + "\n"
    if a.out == "-":
        print(text)
    else:
        Path(a.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
