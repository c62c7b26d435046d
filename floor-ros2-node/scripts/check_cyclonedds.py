#!/usr/bin/env python3
"""The node against an independent DDS: Eclipse Cyclone DDS, the DDS of rmw_cyclonedds_cpp.

Starts the `echo_node` example (loopback only, a fixed pose) and talks to it from a Cyclone
DDS participant (the `cyclonedds` Python package, whose wheel ships the C library), with
the ROS 2 types declared here as rmw names them on the wire (`rt/...`,
`pkg::msg::dds_::Type_`, XCDR1): camera frames in mono8, mono16 and bgr8 go out best effort,
the fixes and `map -> odom` come back and are checked (stamps exact, poses within 1e-9,
covariance layout), and an `/initialpose` must move the fixed pose. Cyclone is configured
for 127.0.0.1 only with multicast off, and the whole run re-executes itself in a private
network namespace whose only interface is `lo` when it can (root with `unshare` and `ip`).

    python3 -m pip install cyclonedds==11.0.1
    python3 floor-ros2-node/scripts/check_cyclonedds.py
"""

import json
import math
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field

DOMAIN = 44
INSIDE = "FLOOR_ROS2_NODE_IN_NETNS"
CYCLONE_LOOPBACK = (
    "<CycloneDDS><Domain id='any'><General>"
    "<Interfaces><NetworkInterface address='127.0.0.1'/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast></General>"
    "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
    "<MaxAutoParticipantIndex>11</MaxAutoParticipantIndex>"
    "<Peers><Peer address='127.0.0.1'/></Peers></Discovery>"
    "</Domain></CycloneDDS>"
)
FIXED = (1.5, -2.25, 0.75)
T0 = 1_700_000_000_000_000_000
PERIOD = 16_666_667


def reexec_isolated():
    if os.environ.get(INSIDE) or not shutil.which("unshare") or not shutil.which("ip"):
        return
    probe = subprocess.run(["unshare", "--net", "--", "ip", "link", "set", "lo", "up"],
                           capture_output=True)
    if probe.returncode != 0:
        print("check_cyclonedds: no private network namespace, running on the host's loopback")
        return
    env = dict(os.environ, **{INSIDE: "1"})
    cmd = ["unshare", "--net", "--", "sh", "-c",
           'ip link set lo up && exec "$0" "$@"', sys.executable, *sys.argv]
    sys.exit(subprocess.run(cmd, env=env).returncode)


def echo_node_binary():
    out = subprocess.run(
        ["cargo", "build", "-q", "-p", "floor-ros2-node", "--example", "echo_node",
         "--message-format=json"], check=True, capture_output=True, text=True).stdout
    for line in out.splitlines():
        msg = json.loads(line)
        if msg.get("reason") == "compiler-artifact" and msg.get("executable") \
                and msg["target"]["name"] == "echo_node":
            return msg["executable"]
    sys.exit("check_cyclonedds: echo_node not built")


def main():
    # Before the binary is needed and before anything opens a socket.
    binary = echo_node_binary()
    reexec_isolated()
    os.environ["CYCLONEDDS_URI"] = CYCLONE_LOOPBACK
    if os.environ.get(INSIDE):
        with open("/proc/self/net/dev") as f:
            ifaces = [l.split(":")[0].strip() for l in f.readlines()[2:]]
        assert ifaces == ["lo"], ifaces

    from cyclonedds.core import Qos, Policy
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.annotations import cdrv0, final
    from cyclonedds.idl.types import array, float64, int32, sequence, uint8, uint32
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    def ros(cls):
        # As rmw_cyclonedds_cpp declares them: final structs in XCDR1 (plain CDR).
        return final(cdrv0(cls))

    @ros
    @dataclass
    class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
        sec: int32 = 0
        nanosec: uint32 = 0

    @ros
    @dataclass
    class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
        stamp: Time = field(default_factory=Time)
        frame_id: str = ""

    @ros
    @dataclass
    class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
        x: float64 = 0.0
        y: float64 = 0.0
        z: float64 = 0.0

    @ros
    @dataclass
    class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
        x: float64 = 0.0
        y: float64 = 0.0
        z: float64 = 0.0

    @ros
    @dataclass
    class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
        x: float64 = 0.0
        y: float64 = 0.0
        z: float64 = 0.0
        w: float64 = 1.0

    @ros
    @dataclass
    class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
        position: Point = field(default_factory=Point)
        orientation: Quaternion = field(default_factory=Quaternion)

    @ros
    @dataclass
    class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
        pose: Pose = field(default_factory=Pose)
        covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)

    @ros
    @dataclass
    class PoseWithCovarianceStamped(
            IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovarianceStamped_"):
        header: Header = field(default_factory=Header)
        pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)

    @ros
    @dataclass
    class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
        linear: Vector3 = field(default_factory=Vector3)
        angular: Vector3 = field(default_factory=Vector3)

    @ros
    @dataclass
    class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
        twist: Twist = field(default_factory=Twist)
        covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)

    @ros
    @dataclass
    class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
        header: Header = field(default_factory=Header)
        child_frame_id: str = ""
        pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)
        twist: TwistWithCovariance = field(default_factory=TwistWithCovariance)

    @ros
    @dataclass
    class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
        translation: Vector3 = field(default_factory=Vector3)
        rotation: Quaternion = field(default_factory=Quaternion)

    @ros
    @dataclass
    class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
        header: Header = field(default_factory=Header)
        child_frame_id: str = ""
        transform: Transform = field(default_factory=Transform)

    @ros
    @dataclass
    class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
        transforms: sequence[TransformStamped] = field(default_factory=list)

    @ros
    @dataclass
    class Image(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
        header: Header = field(default_factory=Header)
        height: uint32 = 0
        width: uint32 = 0
        encoding: str = ""
        is_bigendian: uint8 = 0
        step: uint32 = 0
        data: sequence[uint8] = field(default_factory=list)

    def stamp(ns):
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def yaw_quat(yaw):
        return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))

    def quat_yaw(q):
        return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))

    def wrap(a):
        return (a + math.pi) % (2 * math.pi) - math.pi

    def compose(a, b):
        x, y, t = a
        c, s = math.cos(t), math.sin(t)
        return (x + c * b[0] - s * b[1], y + s * b[0] + c * b[1], wrap(t + b[2]))

    def inverse(a):
        x, y, t = a
        c, s = math.cos(t), math.sin(t)
        return (-(c * x + s * y), -(-s * x + c * y), wrap(-t))

    def close(a, b, what):
        ok = abs(a[0] - b[0]) < 1e-9 and abs(a[1] - b[1]) < 1e-9 and abs(wrap(a[2] - b[2])) < 1e-9
        assert ok, f"{what}: {a} != {b}"

    best_effort = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5))
    reliable = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
                   Policy.History.KeepLast(100))

    node = subprocess.Popen([binary, "--domain", str(DOMAIN), "--pose",
                             ",".join(str(v) for v in FIXED), "--seconds", "120"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        dp = DomainParticipant(DOMAIN)
        images = DataWriter(dp, Topic(dp, "rt/floor_camera/image_raw", Image), best_effort)
        odom = DataWriter(dp, Topic(dp, "rt/odom", Odometry), reliable)
        initial = DataWriter(dp, Topic(dp, "rt/initialpose", PoseWithCovarianceStamped),
                             Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
                                 Policy.History.KeepLast(1)))
        poses = DataReader(dp, Topic(dp, "rt/floor/pose", PoseWithCovarianceStamped), reliable)
        tfs = DataReader(dp, Topic(dp, "rt/tf", TFMessage), reliable)

        def frame(ns, encoding, w=32, h=24, v=7):
            if encoding == "mono8":
                data, step = [v] * (w * h), w
            elif encoding == "mono16":
                data, step = list((v * 257).to_bytes(2, "little")) * (w * h), 2 * w
            else:
                data, step = [v] * (3 * w * h), 3 * w
            return Image(header=Header(stamp=stamp(ns), frame_id="floor_camera"), height=h,
                         width=w, encoding=encoding, is_bigendian=0, step=step, data=data)

        def odometry(ns, pose):
            return Odometry(header=Header(stamp=stamp(ns), frame_id="odom"),
                            child_frame_id="base_link",
                            pose=PoseWithCovariance(
                                pose=Pose(position=Point(x=pose[0], y=pose[1]),
                                          orientation=yaw_quat(pose[2]))))

        def take(reader, until):
            while time.monotonic() < until:
                got = reader.take(N=1)
                if got:
                    return got[0]
                time.sleep(0.002)
            return None

        # Warm-up: until a fix comes back, discovery is done both ways.
        t = T0 - 1000 * PERIOD
        deadline = time.monotonic() + 30
        while True:
            assert time.monotonic() < deadline, "no fix from the node over Cyclone DDS"
            odom.write(odometry(t - 1, (0.0, 0.0, 0.0)))
            odom.write(odometry(t + 1, (0.0, 0.0, 0.0)))
            images.write(frame(t, "mono8"))
            p = take(poses, time.monotonic() + 0.25)
            if p is not None:
                break
        time.sleep(0.3)
        while poses.take(N=100) or tfs.take(N=100):
            pass

        checked = 0
        for k in range(30):
            ns = T0 + k * PERIOD
            before, after = ns - 5_000_000, ns + 7_000_000
            o_before = (0.01 * k, 0.02 * k, 0.05 * k)
            o_after = (0.01 * k + 0.003, 0.02 * k - 0.001, 0.05 * k + 0.01)
            odom.write(odometry(before, o_before))
            odom.write(odometry(after, o_after))
            time.sleep(0.003)
            images.write(frame(ns, ["mono8", "mono16", "bgr8"][k % 3]))
            p = take(poses, time.monotonic() + 5)
            assert p is not None, f"no fix for frame {k}"
            got = p.header.stamp.sec * 1_000_000_000 + p.header.stamp.nanosec
            assert got == ns, (got, ns)
            assert p.header.frame_id == "map"
            pos, q = p.pose.pose.position, p.pose.pose.orientation
            close((pos.x, pos.y, quat_yaw(q)), FIXED, "fix")
            cov = p.pose.covariance
            assert cov[0] == 1e-8 and cov[7] == 1e-8 and cov[35] == 1e-6, cov
            assert cov[14] == cov[21] == cov[28] == 1e6, cov
            tf = take(tfs, time.monotonic() + 5)
            assert tf is not None, f"no transform for frame {k}"
            ts = tf.transforms[0]
            assert ts.header.frame_id == "map" and ts.child_frame_id == "odom"
            assert ts.header.stamp.sec * 1_000_000_000 + ts.header.stamp.nanosec == ns
            f = 5 / 12
            o = (o_before[0] + f * (o_after[0] - o_before[0]),
                 o_before[1] + f * (o_after[1] - o_before[1]),
                 o_before[2] + f * wrap(o_after[2] - o_before[2]))
            tr, rot = ts.transform.translation, ts.transform.rotation
            close((tr.x, tr.y, quat_yaw(rot)), compose(FIXED, inverse(o)), "map -> odom")
            checked += 1

        # /initialpose moves the echo node's fixed pose.
        prior = (4.0, 5.0, -1.0)
        initial.write(PoseWithCovarianceStamped(
            header=Header(stamp=stamp(T0), frame_id="map"),
            pose=PoseWithCovariance(pose=Pose(position=Point(x=prior[0], y=prior[1]),
                                              orientation=yaw_quat(prior[2])))))
        moved = False
        for k in range(30, 80):
            images.write(frame(T0 + k * PERIOD, "mono8"))
            p = take(poses, time.monotonic() + 5)
            assert p is not None, f"no fix for frame {k}"
            pos, q = p.pose.pose.position, p.pose.pose.orientation
            if abs(pos.x - prior[0]) < 1e-9:
                close((pos.x, pos.y, quat_yaw(q)), prior, "fix after /initialpose")
                moved = True
                break
        assert moved, "/initialpose never reached the node"
    finally:
        node.terminate()
        out, err = node.communicate(timeout=10)
    where = "in a private network namespace" if os.environ.get(INSIDE) else "on this host's loopback"
    print(f"check_cyclonedds: {checked} frames (mono8, mono16, bgr8) and their map -> odom "
          f"round-tripped through Cyclone DDS {where}; /initialpose moved the fix")


if __name__ == "__main__":
    main()
