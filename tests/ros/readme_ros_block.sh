#!/usr/bin/env bash
# README.md's ROS block, run as written (issue 35: "each README example runs as written"): in a
# scratch folder where build/ is the build tree and out/mixed.bag the bag the README's previous
# block writes, with ROS_HOME there. Its roscore takes ROS's default port 11311: when that is
# taken (a roscore of your own), the test is skipped (exit 77). Passes when the block exits 0 and
# printed the two task frames it asks for.
#   tests/ros/readme_ros_block.sh SOURCE_DIR BUILD_DIR WORK_DIR
set -uo pipefail
SRC=$1 BUILD=$2 WORK=$3
command -v roscore >/dev/null && command -v rostopic >/dev/null || { echo "SKIP: roscore / rostopic not found"; exit 77; }
if (exec 3<>/dev/tcp/127.0.0.1/11311) 2>/dev/null; then echo "SKIP: port 11311 is in use (a roscore is running)"; exit 77; fi
rm -rf "$WORK" && mkdir -p "$WORK/out" && cd "$WORK" || exit 1
ln -s "$BUILD" build
export ROS_HOME="$WORK/ros_home" ROS_LOG_DIR="$WORK/ros_log"
unset ROS_MASTER_URI ROS_HOSTNAME ROS_IP
"$BUILD/cli/ajar" -q bag write "$SRC/datasets/samples/mixed/frames" --rig "$SRC/datasets/samples/mixed/rig.yaml" \
  --bag out/mixed.bag --no-right --no-scan || exit 1
# The block: the lines between the ```sh fence after "roscore" and its closing fence.
awk '/^```sh$/{b=1; buf=""; next} /^```$/{if (b && buf ~ /roscore/) {printf "%s", buf; exit} b=0; next} b{buf=buf $0 "\n"}' \
  "$SRC/README.md" > block.sh
grep -q "ajar_ros_node" block.sh || { echo "FAIL: no ROS block found in README.md"; exit 1; }
echo "--- README block:"; cat block.sh; echo "---"
timeout 180 bash block.sh > block.out 2> block.err
rc=$?
pkill -f "$WORK/build/ros/ajar_ros_node" 2>/dev/null
cat block.out | head -60
if [ $rc -ne 0 ]; then echo "FAIL: the block exited $rc"; tail -20 block.err; exit 1; fi
n=$(grep -c "^    position:" block.out)
[ "$n" -ge 2 ] || { echo "FAIL: $n task frames printed, the block asks for 2"; tail -20 block.err; exit 1; }
grep -q "frame_id: \"camera\"" block.out || { echo "FAIL: no frame_id camera in the poses"; exit 1; }
echo "PASS: the README's ROS block printed $n task frames"
