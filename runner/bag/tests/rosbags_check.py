#!/usr/bin/env python3
"""Checks `regolith bag` and `regolith sim-bag` against an independent client, Python rosbags.

(a) rosbags writes a camera bag (bgr8 RGB, 32FC1 depth in metres with NaN sky, CameraInfo,
    tf_static with a two-link chain) of a flat ground plane seen by a tilted camera;
    `regolith bag` reads it; rosbags reads the output: every message decodes, each grid's
    metadata (resolution, size, origin, frame_id, stamp) is right, and its values equal
    round(q15 * 100 / 32768) (-1 for unknown) of the .npy layers `--layers-dir` wrote.
(b) `regolith sim-bag` writes a bag; rosbags reads every message of it and checks the topics,
    types, encodings, sizes and stamps; `regolith bag` then runs on it.

Usage: rosbags_check.py PATH_TO_REGOLITH WORK_DIR
"""

import math
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

TS = get_typestore(Stores.ROS2_JAZZY)
T0 = 1_700_000_000
W, H = 256, 256
FX = FY = 200.0
CX, CY = (W - 1) / 2, (H - 1) / 2
TILT = math.radians(30.0)
CAM_HEIGHT = 1.5
FRAMES = 3
PERIOD_NS = 100_000_000
DEPTH_DELAY_NS = 4_000_000

failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print('FAIL:', what)


def quat_from_matrix(m):
    """[x, y, z, w] of a rotation matrix (numpy, trace branch with fallbacks)."""
    tr = np.trace(m)
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        return [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    i = int(np.argmax(np.diag(m)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k]) * 2
    q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
    q[i] = s / 4
    q[j] = (m[j, i] + m[i, j]) / s
    q[k] = (m[k, i] + m[i, k]) / s
    return q


def header(stamp_ns, frame):
    Header = TS.types['std_msgs/msg/Header']
    Time = TS.types['builtin_interfaces/msg/Time']
    return Header(stamp=Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame_id=frame)


def transform(parent, child, rot, trans, stamp_ns):
    G = TS.types
    q = quat_from_matrix(rot)
    return G['geometry_msgs/msg/TransformStamped'](
        header=header(stamp_ns, parent),
        child_frame_id=child,
        transform=G['geometry_msgs/msg/Transform'](
            translation=G['geometry_msgs/msg/Vector3'](x=trans[0], y=trans[1], z=trans[2]),
            rotation=G['geometry_msgs/msg/Quaternion'](x=q[0], y=q[1], z=q[2], w=q[3]),
        ),
    )


def plane_depth():
    """Planar depth (m) of the ground seen by a camera CAM_HEIGHT up, pitched down TILT; NaN
    where the ray misses the ground or the ground is beyond 20 m."""
    v, _u = np.mgrid[0:H, 0:W].astype(np.float64)
    yn = (v - CY) / FY
    denom = math.cos(TILT) * yn + math.sin(TILT)
    with np.errstate(divide='ignore'):
        d = np.where(denom > 0, CAM_HEIGHT / denom, np.nan)
    d[d > 20.0] = np.nan
    return d.astype(np.float32)


def write_input(bag_dir):
    G = TS.types
    # Optical -> camera_link (REP-103 optical convention), camera_link -> base_link (tilt).
    opt_to_link = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    c, s = math.cos(TILT), math.sin(TILT)
    pitch = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # about +y: nose down
    depth = plane_depth()
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[..., 0] = 200  # blue channel first in bgr8
    rgb[..., 2] = np.arange(W, dtype=np.uint8)[None, :]
    with Writer(bag_dir, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        img_c = w.add_connection('/camera/color/image_raw', 'sensor_msgs/msg/Image', typestore=TS)
        dep_c = w.add_connection('/camera/depth/image_raw', 'sensor_msgs/msg/Image', typestore=TS)
        info_c = w.add_connection('/camera/color/camera_info', 'sensor_msgs/msg/CameraInfo', typestore=TS)
        tfs_c = w.add_connection('/tf_static', 'tf2_msgs/msg/TFMessage', typestore=TS)
        t0 = T0 * 10**9
        tfm = G['tf2_msgs/msg/TFMessage'](transforms=[
            transform('base_link', 'camera_link', pitch, [0.3, 0.0, CAM_HEIGHT], t0),
            transform('camera_link', 'camera_optical', opt_to_link, [0.0, 0.0, 0.0], t0),
        ])
        w.write(tfs_c, t0, TS.serialize_cdr(tfm, 'tf2_msgs/msg/TFMessage'))
        for i in range(FRAMES):
            st = t0 + i * PERIOD_NS
            info = G['sensor_msgs/msg/CameraInfo'](
                header=header(st, 'camera_optical'), height=H, width=W, distortion_model='plumb_bob',
                d=np.zeros(5), k=np.array([FX, 0, CX, 0, FY, CY, 0, 0, 1.0]),
                r=np.eye(3).flatten(), p=np.array([FX, 0, CX, 0, 0, FY, CY, 0, 0, 0, 1.0, 0]),
                binning_x=0, binning_y=0,
                roi=G['sensor_msgs/msg/RegionOfInterest'](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
            )
            w.write(info_c, st, TS.serialize_cdr(info, 'sensor_msgs/msg/CameraInfo'))
            img = G['sensor_msgs/msg/Image'](
                header=header(st, 'camera_optical'), height=H, width=W, encoding='bgr8',
                is_bigendian=0, step=W * 3, data=rgb.flatten())
            w.write(img_c, st + 1000, TS.serialize_cdr(img, 'sensor_msgs/msg/Image'))
            dmsg = G['sensor_msgs/msg/Image'](
                header=header(st + DEPTH_DELAY_NS, 'camera_optical'), height=H, width=W,
                encoding='32FC1', is_bigendian=0, step=W * 4,
                data=depth.flatten().view(np.uint8))
            w.write(dep_c, st + DEPTH_DELAY_NS + 1000, TS.serialize_cdr(dmsg, 'sensor_msgs/msg/Image'))
    files = sorted(bag_dir.glob('*.mcap'))
    assert len(files) == 1, files
    return files[0]


def schema_matches(conn):
    """Our ros2msg schema parses (rosbags' own .msg parser) to the typestore's fields."""
    types = get_types_from_msg(conn.msgdef.data, conn.msgtype)
    for name, (consts, fields) in types.items():
        ref = TS.fielddefs.get(name)
        if ref is None or [f[0] for f in fields] != [f[0] for f in ref[1]]:
            return False
    return conn.msgtype in types


def read_all(path):
    """Topic -> list of (log time, decoded message); checks each schema on the way."""
    out = {}
    with Reader(path) as r:
        for conn in r.connections:
            check(conn.ext.serialization_format == 'cdr', f'{conn.topic}: encoding cdr')
            check(len(conn.ext.offered_qos_profiles) == 1, f'{conn.topic}: one offered QoS profile')
            check(schema_matches(conn), f'{conn.topic}: schema text parses to {conn.msgtype}')
        for conn, ts, raw in r.messages():
            out.setdefault(conn.topic, []).append((ts, conn.msgtype, TS.deserialize_cdr(raw, conn.msgtype)))
    return out


def part_a(regolith, work):
    bag_dir = work / 'input_bag'
    inp = write_input(bag_dir)
    out = work / 'grids.mcap'
    layers = work / 'layers'
    subprocess.run([regolith, 'bag', str(inp), '--out', str(out), '--layers-dir', str(layers)], check=True)
    msgs = read_all(out)
    layer_names = ['hybrid', 'semantic', 'roughness', 'appearance', 'geometry']
    expect = {f'/regolith/{n}_grid' for n in layer_names}
    expect |= {'/regolith/semantic_overlay', '/regolith/roughness_overlay'}
    check(set(msgs) == expect, f'output topics {sorted(msgs)}')
    for name in ['semantic_overlay', 'roughness_overlay']:
        imgs = msgs.get(f'/regolith/{name}', [])
        check(len(imgs) == FRAMES, f'{name}: {len(imgs)} images')
        for i, (ts, _, m) in enumerate(imgs):
            st = T0 * 10**9 + i * PERIOD_NS
            check(m.encoding == 'rgb8' and len(m.data) == m.width * m.height * 3 and m.step == m.width * 3,
                  f'{name} {i}: rgb8 layout')
            check((m.header.stamp.sec, m.header.stamp.nanosec) == (st // 10**9, st % 10**9), f'{name} {i}: stamp')
    for name in layer_names:
        check_layer(msgs, layers, name)


def check_layer(msgs, layers, name):
    grids = msgs.get(f'/regolith/{name}_grid', [])
    check(len(grids) == FRAMES, f'{name}: {len(grids)} grids for {FRAMES} frames')
    for i, (ts, msgtype, g) in enumerate(grids):
        check(msgtype == 'nav_msgs/msg/OccupancyGrid', 'grid type')
        st = T0 * 10**9 + i * PERIOD_NS
        check((g.header.stamp.sec, g.header.stamp.nanosec) == (st // 10**9, st % 10**9), f'grid {i} stamp = RGB stamp')
        check(ts == st + 1000, f'grid {i} log time = RGB log time')
        check(g.header.frame_id == 'base_link', f'grid {i} frame_id')
        info = g.info
        check(abs(info.resolution - 0.1) < 1e-7, f'grid {i} resolution {info.resolution}')
        check((info.width, info.height) == (100, 100), f'grid {i} size')
        check(abs(info.origin.position.x + 5.0) < 1e-9 and abs(info.origin.position.y + 5.0) < 1e-9, f'grid {i} origin')
        check(info.origin.orientation.w == 1.0, f'grid {i} origin orientation')
        q15 = np.load(layers / f'{i:04d}_{name}_q15.npy')
        check(q15.shape == (100, 100), 'npy shape')
        expected = np.where(q15 == 0xFFFF, -1, (q15.astype(np.int64) * 100 + 16384) // 32768).astype(np.int8)
        data = np.asarray(g.data, dtype=np.int8)
        check(np.array_equal(data, expected.flatten()), f'{name} grid {i} values equal the .npy layer')
        check(np.count_nonzero(data >= 0) > 50, f'{name} grid {i}: known cells')
        if name != 'geometry':
            continue
        known = data[data >= 0]
        # Flat ground: a known share, and costs near 0 (edges of the seen area may be higher).
        check(known.size > 50, f'grid {i}: {known.size} known cells')
        check(np.median(known) <= 5, f'grid {i}: flat ground median cost {np.median(known) if known.size else None}')
        # Seen cells lie ahead of the robot: column index (x) above the centre.
        rows, cols = np.nonzero(data.reshape(100, 100) >= 0)
        check(cols.size > 0 and cols.min() >= 50, 'known cells are ahead of base_link (+x)')


# What `regolith sim-bag` (and `regolith sim --record`) write for the camera.
SIM_CAMERA_TOPICS = {
    '/camera/color/image_raw': 'sensor_msgs/msg/Image',
    '/camera/depth/image_raw': 'sensor_msgs/msg/Image',
    '/camera/color/camera_info': 'sensor_msgs/msg/CameraInfo',
    '/tf': 'tf2_msgs/msg/TFMessage',
    '/tf_static': 'tf2_msgs/msg/TFMessage',
}


def part_b(regolith, work):
    out = work / 'sim.mcap'
    subprocess.run([regolith, 'sim-bag', '--out', str(out), '--frames', '3', '--render-size', '256',
                    '--working-size', '256'], check=True)
    msgs = read_all(out)
    expect = dict(SIM_CAMERA_TOPICS)
    check({t: m[0][1] for t, m in msgs.items()} == expect, f'sim-bag topics {sorted(msgs)}')
    rgb = [m for _, _, m in msgs.get('/camera/color/image_raw', [])]
    depth = [m for _, _, m in msgs.get('/camera/depth/image_raw', [])]
    check(len(rgb) == 3 and len(depth) == 3, 'three RGB and depth frames')
    for a, b in zip(rgb, depth):
        check(a.encoding == 'rgb8' and b.encoding == '16UC1', 'encodings')
        check((a.width, a.height, len(a.data)) == (256, 256, 256 * 256 * 3), 'rgb size')
        check((b.width, b.height, len(b.data)) == (256, 256, 256 * 256 * 2), 'depth size')
        ta = a.header.stamp.sec * 10**9 + a.header.stamp.nanosec
        tb = b.header.stamp.sec * 10**9 + b.header.stamp.nanosec
        check(0 < tb - ta <= 10_000_000, 'depth a few ms after RGB')
        check(np.count_nonzero(np.frombuffer(bytes(b.data), '<u2')) > 0, 'depth has valid pixels')
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in rgb]
    check([s - stamps[0] for s in stamps] == [0, PERIOD_NS, 2 * PERIOD_NS], 'RGB at 10 Hz')
    st = msgs.get('/tf_static', [])
    check(len(st) == 1 and st[0][2].transforms[0].header.frame_id == 'base_link', 'tf_static base_link -> camera')
    out2 = work / 'sim_grids.mcap'
    subprocess.run([regolith, 'bag', str(out), '--out', str(out2)], check=True)
    grids = read_all(out2).get('/regolith/hybrid_grid', [])
    check(len(grids) == 3, 'sim-bag -> bag: three grids')
    check(all(np.count_nonzero(np.asarray(g.data) >= 0) > 0 for _, _, g in grids), 'sim grids have known cells')


def part_c(regolith, work):
    """`regolith sim --record`: rosbags reads the traverse bag, our nav_msgs/Path schema included."""
    out = work / 'sim_run'
    # --near-look off: the static camera mounting on /tf_static (with the look on, the mounting
    # rides on /tf with every frame; runner/tests/sim_record.rs checks that bag).
    subprocess.run([regolith, 'sim', '--scenes', '1', '--seed', '11', '--render-size', '256',
                    '--min-distance', '5', '--max-distance', '7', '--quiet', '--no-pictures',
                    '--near-look', 'off', '--record', '--out', str(out)], check=True)
    frames = json.load(open(out / 'scenes' / 'scene_00000.json'))['frames']
    msgs = read_all(out / 'bags' / 'scene_00000.mcap')
    expect = dict(SIM_CAMERA_TOPICS)
    expect |= {
        '/regolith/hybrid_grid': 'nav_msgs/msg/OccupancyGrid',
        '/regolith/map': 'nav_msgs/msg/OccupancyGrid',
        '/regolith/plan': 'nav_msgs/msg/Path',
    }
    check({t: m[0][1] for t, m in msgs.items()} == expect, f'sim --record topics {sorted(msgs)}')
    for t in expect:
        if t != '/tf_static':
            check(len(msgs.get(t, [])) == frames, f'{t}: one message per step ({frames})')
    for (_, _, m), (_, _, p), (_, _, tf) in zip(msgs['/regolith/map'], msgs['/regolith/plan'], msgs['/tf']):
        check(m.header.frame_id == 'odom' and p.header.frame_id == 'odom', 'map and plan in odom')
        check((m.info.width, m.info.height) == (400, 400) and abs(m.info.resolution - 0.1) < 1e-7, 'map size')
        check(m.header.stamp == p.header.stamp == tf.transforms[0].header.stamp, 'map, plan and tf share a stamp')
        if len(p.poses) > 0:
            r = tf.transforms[0].transform.translation
            q = p.poses[0].pose.position
            check(np.hypot(q.x - r.x, q.y - r.y) <= 0.0708, 'the plan starts at the rover')


def main():
    regolith, work = sys.argv[1], Path(sys.argv[2])
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    part_a(regolith, work)
    part_b(regolith, work)
    part_c(regolith, work)
    if failures:
        print(f'0 passed, {len(failures)} failed')
        sys.exit(1)
    print('rosbags: 1 passed, 0 failed')


if __name__ == '__main__':
    main()
