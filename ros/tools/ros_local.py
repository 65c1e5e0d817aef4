"""A private ROS 1 master on localhost for tests and measurements (issue 35): a free port, its own
ROS_HOME and log folder, so that runs never meet a user's roscore or each other.

    with LocalMaster(work_dir) as env:
        subprocess.Popen([...node...], env=env)
"""
import os
import socket
import subprocess
import time
from pathlib import Path


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LocalMaster:
    """`rosmaster --core` on a free localhost port; os.environ points rospy at it while inside."""

    def __init__(self, work, timeout_s=30.0):
        self.work = Path(work)
        self.timeout_s = timeout_s
        self.proc = None
        self.saved = None

    def __enter__(self):
        port = free_port()
        env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_IP="127.0.0.1",
                   ROS_HOME=str(self.work / "ros_home"), ROS_LOG_DIR=str(self.work / "ros_log"),
                   ROSCONSOLE_STDOUT_LINE_BUFFERED="1")
        env.pop("ROS_HOSTNAME", None)
        self.saved = dict(os.environ)
        os.environ.clear()
        os.environ.update(env)
        self.proc = subprocess.Popen(["rosmaster", "--core", "-p", str(port)], env=env, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL)
        import rosgraph
        self.master = rosgraph.Master("/ajar_local")
        t0 = time.time()
        while not self.master.is_online():
            if time.time() - t0 > self.timeout_s or self.proc.poll() is not None:
                self.__exit__(None, None, None)
                raise RuntimeError(f"the ROS master on port {port} did not come up in {self.timeout_s:.0f} s")
            time.sleep(0.2)
        return env

    def subscribers(self, topic):
        """Names of the nodes subscribed to `topic`."""
        _, subs, _ = self.master.getSystemState()
        return [n for t, nodes in subs if t == topic for n in nodes]

    def __exit__(self, *exc):
        if self.proc is not None:
            self.proc.send_signal(2)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        if self.saved is not None:
            os.environ.clear()
            os.environ.update(self.saved)
        return False


def stop(procs, timeout_s=10.0):
    """SIGINT (ROS's clean shutdown) to each process, newest first; kill what does not stop."""
    for p in reversed(procs):
        if p.poll() is None:
            p.send_signal(2)
    for p in reversed(procs):
        try:
            p.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            p.kill()
