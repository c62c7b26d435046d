#!/usr/bin/env python3
"""Independent check of floor-ros2's bags and CDR with Python `rosbags` (no ROS install).

  check_bag.py read BAG_DIR POSES.tum
      Opens a bag written by floor-ros2 with rosbags' AnyReader (which builds its types from
      the message definitions stored in the bag), deserializes every message, and checks:
      the metadata (storage, topics, types, type hashes against rosbags' own RIHS01), the
      /floor/pose fixes against the TUM file (stamp exact, pose within 1e-9), the frame and
      covariance conventions, /tf's map -> odom composed with /odom against the fix, the
      /floor/image frames, and that rosbags serializes every message (with the Humble and the
      Jazzy type store) to the very bytes floor-ros2 wrote.

  check_bag.py poses BAG_DIR POSES.tum
      As `read`, for a bag of /floor/pose and optionally /floor/image (what `floor run
      --mcap [--mcap-images]` and `floor locate --mcap` write): topics, types, hashes, QoS,
      frame, covariance conventions, the fixes against the TUM file and the byte-for-byte
      re-serialization.

  check_bag.py write BAG_DIR EXPECTED_DIR
      Writes a bag with rosbags (MCAP storage): /floor/pose and /initialpose fixes, /odom,
      /floor/image in mono8, mono16 (both byte orders), bgr8 and rgb8, and, in EXPECTED_DIR,
      what floor-ros2's `read_bag` example must find: pose.tum, initialpose.tum, odom.tum,
      images.tsv.

Exits 0 when everything matches, 1 with a message on the first mismatch, 2 on bad usage.
"""

from __future__ import annotations

import math
import sys
from decimal import Decimal
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from ruamel.yaml import YAML
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

TOL = 1e-9
HUMBLE = get_typestore(Stores.ROS2_HUMBLE)
JAZZY = get_typestore(Stores.ROS2_JAZZY)
EXPECTED_TOPICS = {
    '/floor/pose': 'geometry_msgs/msg/PoseWithCovarianceStamped',
    '/floor/image': 'sensor_msgs/msg/Image',
    '/tf': 'tf2_msgs/msg/TFMessage',
    '/odom': 'nav_msgs/msg/Odometry',
}


class Mismatch(Exception):
    """A check failed."""


def check(cond: bool, what: str) -> None:
    if not cond:
        raise Mismatch(what)


def close(a: float, b: float, what: str) -> None:
    check(abs(a - b) <= TOL, f'{what}: {a!r} vs {b!r} (tolerance {TOL})')


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def tum_ns(text: str) -> int:
    """TUM seconds to integer nanoseconds, exactly (no float rounding)."""
    return int((Decimal(text) * 1_000_000_000).to_integral_exact())


def read_tum(path: Path) -> list[tuple[int, list[float]]]:
    out = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip() or line.startswith('#'):
            continue
        f = line.split()
        check(len(f) == 8, f'{path}:{n}: want 8 fields, got {len(f)}')
        out.append((tum_ns(f[0]), [float(x) for x in f[1:]]))
    return out


def yaw_of(q) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def se2(x: float, y: float, yaw: float):
    return (x, y, yaw)


def compose(a, b):
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def read_ours(bag: Path, tum: Path, poses_only: bool = False) -> None:
    """Checks a bag written by floor-ros2 (`poses_only`: a bag of `/floor/pose` alone, as
    `floor run --mcap` writes without odometry or images)."""
    expected = read_tum(tum)
    check((bag / 'metadata.yaml').is_file(), f'{bag}/metadata.yaml missing')
    poses, odoms, tfs, images = [], {}, {}, 0
    info = YAML(typ='safe').load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    check(info['version'] == 8 and info['storage_identifier'] == 'mcap', 'metadata version/storage')
    files = info['relative_file_paths']
    check(len(files) == 1 and (bag / files[0]).is_file(), f'relative_file_paths {files}')
    with AnyReader([bag]) as reader:
        check(reader.message_count == info['message_count'], 'message_count')
        topics = {c.topic: c for c in reader.connections}
        if poses_only:
            # Poses, and the frames when `floor run --mcap-images` asked for them.
            check(set(topics) in ({'/floor/pose'}, {'/floor/pose', '/floor/image'}),
                  f'topics {sorted(topics)}')
        else:
            check(set(topics) == set(EXPECTED_TOPICS), f'topics {sorted(topics)}')
        for topic, conn in topics.items():
            check(conn.msgtype == EXPECTED_TOPICS[topic], f'{topic} has type {conn.msgtype}')
            check(conn.ext.serialization_format == 'cdr', f'{topic} is not cdr')
            for store in (HUMBLE, JAZZY):
                want = store.hash_rihs01(conn.msgtype)
                check(conn.digest == want, f'{topic} hash {conn.digest} != rosbags {want}')
            qos = conn.ext.offered_qos_profiles
            check(len(qos) == 1, f'{topic}: {len(qos)} QoS profiles')
            check(qos[0].reliability.name == 'RELIABLE', f'{topic}: {qos[0]}')
            check(qos[0].durability.name == 'VOLATILE', f'{topic}: {qos[0]}')
        for conn, timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            # rosbags' own serializer gives the same bytes, with either distro's types.
            for store in (HUMBLE, JAZZY):
                again = store.serialize_cdr(store.deserialize_cdr(raw, conn.msgtype), conn.msgtype)
                check(bytes(again) == bytes(raw), f'{conn.topic} at {timestamp}: bytes differ')
            if conn.topic == '/floor/pose':
                check(msg.header.frame_id == 'map', f'frame {msg.header.frame_id!r}')
                check(stamp_ns(msg.header.stamp) == timestamp, 'log time != stamp')
                poses.append(msg)
            elif conn.topic == '/odom':
                odoms[timestamp] = msg
            elif conn.topic == '/tf':
                check(len(msg.transforms) == 1, 'one transform per /tf message')
                tfs[timestamp] = msg.transforms[0]
            elif conn.topic == '/floor/image':
                check(msg.encoding in ('mono8', 'bgr8'), f'encoding {msg.encoding}')
                bpp = 1 if msg.encoding == 'mono8' else 3
                check(msg.step == msg.width * bpp, f'step {msg.step}')
                check(len(msg.data) == msg.step * msg.height, 'image data size')
                images += 1

    check(len(poses) == len(expected), f'{len(poses)} fixes, TUM has {len(expected)}')
    for msg, (ns, want) in zip(poses, expected):
        check(stamp_ns(msg.header.stamp) == ns, f'stamp {stamp_ns(msg.header.stamp)} != {ns}')
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        for got, w, name in zip((p.x, p.y, p.z, q.x, q.y, q.z, q.w), want, 'x y z qx qy qz qw'.split()):
            close(got, w, f'fix at {ns} {name}')
        cov = msg.pose.covariance
        for axis in (2, 3, 4):
            check(cov[axis * 7] == 1e6, f'covariance[{axis * 7}] = {cov[axis * 7]}')
        for r in range(6):
            for c in range(6):
                if r != c and (r in (2, 3, 4) or c in (2, 3, 4)):
                    check(cov[r * 6 + c] == 0.0, f'covariance[{r * 6 + c}] not 0')
                check(cov[r * 6 + c] == cov[c * 6 + r], 'covariance not symmetric')
        if poses_only:
            continue
        # map -> odom composed with odom -> base_link is the fix.
        tf, odom = tfs[ns], odoms[ns]
        check(tf.header.frame_id == 'map' and tf.child_frame_id == 'odom', 'tf frames')
        t = tf.transform
        map_odom = se2(t.translation.x, t.translation.y, yaw_of(t.rotation))
        op = odom.pose.pose
        base = compose(map_odom, se2(op.position.x, op.position.y, yaw_of(op.orientation)))
        close(base[0], p.x, f'map->odom->base x at {ns}')
        close(base[1], p.y, f'map->odom->base y at {ns}')
        close(wrap(base[2] - yaw_of(q)), 0.0, f'map->odom->base yaw at {ns}')
    check(poses_only or images > 0, 'no /floor/image messages')
    print(
        f'{bag}: {len(poses)} fixes match {tum} within {TOL}; {len(tfs)} map->odom, '
        f'{images} images; every message re-serializes byte for byte (Humble and Jazzy types)'
    )


def fmt_tum(ns: int, x: float, y: float, q) -> str:
    return f'{ns // 10**9}.{ns % 10**9:09d} {x!r} {y!r} 0.0 {q[0]!r} {q[1]!r} {q[2]!r} {q[3]!r}'


def write_theirs(bag: Path, expected: Path) -> None:
    """Writes a bag with rosbags for floor-ros2's `read_bag` example."""
    ts = JAZZY
    T = ts.types
    expected.mkdir(parents=True, exist_ok=True)
    qos = []
    tum = {'pose': [], 'initialpose': [], 'odom': []}
    rows = []
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {
            '/floor/pose': w.add_connection('/floor/pose', 'geometry_msgs/msg/PoseWithCovarianceStamped', typestore=ts, offered_qos_profiles=qos),
            '/initialpose': w.add_connection('/initialpose', 'geometry_msgs/msg/PoseWithCovarianceStamped', typestore=ts),
            '/odom': w.add_connection('/odom', 'nav_msgs/msg/Odometry', typestore=ts),
            '/floor/image': w.add_connection('/floor/image', 'sensor_msgs/msg/Image', typestore=ts),
        }
        t0 = 1_650_000_000_000_000_000
        for i in range(25):
            ns = t0 + i * 33_333_333 + 7
            stamp = T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9)

            def pose_msg(frame: str, x: float, y: float, yaw: float, scale: float):
                # A non-unit quaternion (scale) must give the same yaw.
                q = (0.0, 0.0, scale * math.sin(yaw / 2), scale * math.cos(yaw / 2))
                cov = [0.0] * 36
                cov[0], cov[7], cov[35], cov[1], cov[6] = 1e-8 * (i + 1), 2e-8, 1e-6, 1e-9, 1e-9
                return T['geometry_msgs/msg/PoseWithCovarianceStamped'](
                    header=T['std_msgs/msg/Header'](stamp=stamp, frame_id=frame),
                    pose=T['geometry_msgs/msg/PoseWithCovariance'](
                        pose=T['geometry_msgs/msg/Pose'](
                            position=T['geometry_msgs/msg/Point'](x=x, y=y, z=0.0),
                            orientation=T['geometry_msgs/msg/Quaternion'](x=q[0], y=q[1], z=q[2], w=q[3]),
                        ),
                        covariance=np.array(cov, dtype=np.float64),
                    ),
                ), (q[0] / scale, q[1] / scale, q[2] / scale, q[3] / scale)

            x, y, yaw = 1.0 + 0.02 * i, 2.0 - 0.01 * i, wrap(0.3 * i)
            m, q = pose_msg('map', x, y, yaw, 1.0)
            w.write(conns['/floor/pose'], ns, ts.serialize_cdr(m, 'geometry_msgs/msg/PoseWithCovarianceStamped'))
            tum['pose'].append(fmt_tum(ns, x, y, q))
            if i % 5 == 0:
                m, q = pose_msg('map', -x, y, -yaw, 2.0)
                w.write(conns['/initialpose'], ns, ts.serialize_cdr(m, 'geometry_msgs/msg/PoseWithCovarianceStamped'))
                tum['initialpose'].append(fmt_tum(ns, -x, y, q))
            pm, q = pose_msg('odom', 0.1 * i, 0.0, wrap(-0.2 * i), 1.0)
            odom = T['nav_msgs/msg/Odometry'](
                header=pm.header,
                child_frame_id='base_link',
                pose=pm.pose,
                twist=T['geometry_msgs/msg/TwistWithCovariance'](
                    twist=T['geometry_msgs/msg/Twist'](
                        linear=T['geometry_msgs/msg/Vector3'](x=0.5, y=0.0, z=0.0),
                        angular=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.1),
                    ),
                    covariance=np.zeros(36, dtype=np.float64),
                ),
            )
            w.write(conns['/odom'], ns, ts.serialize_cdr(odom, 'nav_msgs/msg/Odometry'))
            tum['odom'].append(fmt_tum(ns, 0.1 * i, 0.0, q))

            # One small frame per encoding in turn; the expected grey computed here in floats.
            enc = ['mono8', 'mono16', 'mono16be', 'bgr8', 'rgb8'][i % 5]
            width, height = 4, 3
            pix = [((k * 37 + i * 11) % 256, (k * 91 + 5) % 256, (k * 53 + i) % 256) for k in range(width * height)]
            pad = 2  # row padding bytes, to exercise step > row
            data = bytearray()
            grey = []
            for r in range(height):
                for c in range(width):
                    R, G, B = pix[r * width + c]
                    if enc == 'mono8':
                        data.append(R)
                        grey.append(R)
                    elif enc.startswith('mono16'):
                        v = R * 256 + G
                        data += v.to_bytes(2, 'big' if enc == 'mono16be' else 'little')
                        grey.append(v)
                    else:
                        data += bytes((B, G, R) if enc == 'bgr8' else (R, G, B))
                        grey.append(0.299 * R + 0.587 * G + 0.114 * B)
                data += bytes(pad)
            bpp = {'mono8': 1, 'bgr8': 3, 'rgb8': 3}.get(enc, 2)
            img = T['sensor_msgs/msg/Image'](
                header=T['std_msgs/msg/Header'](stamp=stamp, frame_id='floor_camera'),
                height=height,
                width=width,
                encoding='mono16' if enc.startswith('mono16') else enc,
                is_bigendian=1 if enc == 'mono16be' else 0,
                step=width * bpp + pad,
                data=np.frombuffer(bytes(data), dtype=np.uint8),
            )
            w.write(conns['/floor/image'], ns, ts.serialize_cdr(img, 'sensor_msgs/msg/Image'))
            rows.append(f'{ns}\t{enc}\t{width}\t{height}\t' + ','.join(repr(float(g)) for g in grey))
    for name, lines in tum.items():
        (expected / f'{name}.tum').write_text('\n'.join(lines) + '\n')
    (expected / 'images.tsv').write_text('\n'.join(rows) + '\n')
    print(f'{bag}: written by rosbags; expectations in {expected}')


def main(argv: list[str]) -> int:
    if len(argv) != 4 or argv[1] not in ('read', 'poses', 'write'):
        print(__doc__, file=sys.stderr)
        return 2
    try:
        if argv[1] in ('read', 'poses'):
            read_ours(Path(argv[2]), Path(argv[3]), poses_only=argv[1] == 'poses')
        else:
            write_theirs(Path(argv[2]), Path(argv[3]))
    except Mismatch as e:
        print(f'check_bag: MISMATCH: {e}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
