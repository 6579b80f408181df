"""`regolith ros` against an independent DDS implementation (Eclipse Cyclone DDS, Python).

Run by cyclone_check.sh inside a fresh network namespace. Cyclone plays the camera on
domain 17 (ROS_DOMAIN_ID): tf_static (reliable, transient local, sent before the node
starts), CameraInfo, RGB and depth built from the frame `regolith run` wrote
(WORK/run/sample_input), and subscribes to the five grids. Checked:
* every good frame (rgb8 + 16UC1, bgr8 + 16UC1, rgb8 + 32FC1) gets a hybrid grid stamped
  with its RGB stamp, frame base_link, the size, resolution and origin of `regolith run`'s
  summary.json, and values equal to round(q * 100 / 32768) (-1 for 65535) of
  WORK/run/hybrid_grid_q15.npy; the other four layers likewise;
* an unknown encoding, an RGB-depth size mismatch and an unknown camera frame each get one
  log line from the node, no grid, and the node goes on;
* the camera's writers deleted and created again: the next frame still gets its grids;
* with --overlays: /regolith/semantic_overlay and /regolith/roughness_overlay, rgb8, the
  RGB frame's header, pixels equal to `regolith run`'s semantic_overlay.png and
  roughness_overlay.png;
* SIGINT ends the node with status 0 and its summary line.
Then a closed-loop rate measurement (next frame when the last grid arrived) and a flood
(load.py: FLOOD_HZ open loop for FLOOD_S, faster than the pipeline): the node drops, its
counters account for every image sent, its memory stays bounded, the next frame still gets
its grids.
    cyclone_check.py REGOLITH WORK [SIDE]
With SIDE (e.g. 256 or 1024), the benchmark instead: the frame scaled up to SIDE x SIDE
(nearest neighbour, intrinsics scaled; the node downscales it again, so its grids are not
compared), node without overlays: closed loop, open loop at 2 Hz, then the flood.
"""
import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
from PIL import Image as PILImage
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import load
from rosmsgs import (CameraInfo, Header, Image, OccupancyGrid, Quaternion, TFMessage, Time,
                     Transform, TransformStamped, Vector3)

DOMAIN = 17
DEADLINE = time.monotonic() + 180
LAYERS = ['hybrid', 'semantic', 'roughness', 'appearance', 'geometry']
OVERLAYS = ['semantic_overlay', 'roughness_overlay']
failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print('FAIL:', what, flush=True)


def left():
    return DEADLINE - time.monotonic()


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


def main():
    regolith, work = sys.argv[1], sys.argv[2]
    run = os.path.join(work, 'run')
    cam = json.load(open(os.path.join(run, 'sample_input', 'camera.json')))
    cfg = json.load(open(os.path.join(run, 'summary.json')))['config']['grid']
    rgb = np.asarray(PILImage.open(os.path.join(run, 'sample_input', 'rgb.png')).convert('RGB'))
    depth = np.asarray(PILImage.open(os.path.join(run, 'sample_input', 'depth.png'))).astype('<u2')
    h, w = depth.shape
    check(rgb.shape == (h, w, 3), 'sample RGB and depth sizes agree')
    bench = int(sys.argv[3]) if len(sys.argv) > 3 else 0
    if bench and bench != w:
        f = bench // w
        rgb = np.repeat(np.repeat(rgb, f, axis=0), f, axis=1)
        depth = np.repeat(np.repeat(depth, f, axis=0), f, axis=1)
        h, w = depth.shape
        cam = dict(cam, fx=cam['fx'] * f, fy=cam['fy'] * f,
                   cx=(cam['cx'] + 0.5) * f - 0.5, cy=(cam['cy'] + 0.5) * f - 0.5)
    expected = {}
    for layer in LAYERS:
        q = np.load(os.path.join(run, f'{layer}_grid_q15.npy')).astype(np.int64)
        expected[layer] = np.where(q == 0xFFFF, -1, (q * 100 + 16384) // 32768).astype(np.int8)

    dp = DomainParticipant(DOMAIN)
    rel = Policy.Reliability.Reliable(max_blocking_time=100_000_000)
    tf_w = DataWriter(dp, Topic(dp, 'rt/tf_static', TFMessage),
                      qos=Qos(rel, Policy.Durability.TransientLocal, Policy.History.KeepLast(1)))
    # The world map check: base_link's pose in odom on /tf, the map on /regolith/map.
    world = None if bench else (
        DataWriter(dp, Topic(dp, 'rt/tf', TFMessage), qos=Qos(rel, Policy.History.KeepLast(10))),
        DataReader(dp, Topic(dp, 'rt/regolith/map', OccupancyGrid),
                   qos=Qos(rel, Policy.History.KeepLast(50))))
    cam_qos = Qos(rel, Policy.History.KeepLast(4))
    topics = {'rgb': Topic(dp, 'rt/camera/color/image_raw', Image),
              'depth': Topic(dp, 'rt/camera/depth/image_raw', Image),
              'info': Topic(dp, 'rt/camera/color/camera_info', CameraInfo)}

    def camera_writers():
        return {k: DataWriter(dp, t, qos=cam_qos) for k, t in topics.items()}
    grid_r = {layer: DataReader(dp, Topic(dp, f'rt/regolith/{layer}_grid', OccupancyGrid),
                                qos=Qos(rel, Policy.History.KeepLast(50)))
              for layer in LAYERS}
    if not bench:
        for name in OVERLAYS:
            grid_r[name] = DataReader(dp, Topic(dp, f'rt/regolith/{name}', Image),
                                      qos=Qos(rel, Policy.History.KeepLast(50)))
        # `regolith run` writes each overlay as the right-hand panel of a figure (input |
        # classes over input, title, legend): the node's picture must appear in it exactly.
        for name in OVERLAYS:
            expected[name] = np.asarray(
                PILImage.open(os.path.join(run, f'{name}.png')).convert('RGB'))

    optical = 'camera_color_optical_frame'
    pose = cam['camera_to_base_link']
    q = quat_from_matrix(np.array(pose['rotation']['matrix'], dtype=np.float64))
    t = pose['translation_m']
    # Sent before the node exists: it must still arrive (transient local).
    tf_w.write(TFMessage(transforms=[TransformStamped(
        header=Header(frame_id='base_link'), child_frame_id=optical,
        transform=Transform(translation=Vector3(*t), rotation=Quaternion(*q)))]))

    log_path = os.path.join(work, 'node.log')
    log = open(log_path, 'w')
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN))
    # Stats every second: the flood check reads its baseline from the last stats line.
    args = [regolith, 'ros', '--stats-secs', '1'] + (
        [] if bench else ['--overlays', '--world-map', 'odom'])
    node = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=env)
    try:
        run_checks(node, log_path, rgb, depth, w, h, cam, cfg, expected, camera_writers,
                   grid_r, optical, bench, world)
    finally:
        if node.poll() is None:
            node.send_signal(signal.SIGINT)
            try:
                node.wait(timeout=15)
            except subprocess.TimeoutExpired:
                node.kill()
                node.wait()
                check(False, 'node ended within 15 s of SIGINT')
        log.close()
    text = open(log_path).read()
    check(node.returncode == 0, f'node exit status 0 after SIGINT (got {node.returncode})')
    check('stopped:' in text, 'node printed its summary line')
    if load.pending:
        load.finish(text, check)
    print(text[-3000:])
    print('RESULT', 'ok' if not failures else f'{len(failures)} failure(s)')
    return 1 if failures else 0


def image_msgs(rgb, depth, w, h, stamp, optical, rgb_enc='rgb8', depth_enc='16UC1'):
    hdr = Header(stamp=Time(stamp // 10**9, stamp % 10**9), frame_id=optical)
    if rgb_enc == 'bgr8':
        data = rgb[:, :, ::-1]
    else:
        data = rgb
    rim = Image(header=hdr, height=h, width=w, encoding=rgb_enc, step=3 * w,
                data=list(np.ascontiguousarray(data).tobytes()))
    if depth_enc == '32FC1':
        d = (depth.astype(np.float64) / 1000.0).astype('<f4')
        dim = Image(header=hdr, height=depth.shape[0], width=depth.shape[1], encoding='32FC1',
                    step=4 * depth.shape[1], data=list(d.tobytes()))
    else:
        dim = Image(header=hdr, height=depth.shape[0], width=depth.shape[1], encoding=depth_enc,
                    step=2 * depth.shape[1], data=list(depth.astype('<u2').tobytes()))
    return rim, dim


def panel_in(fig, img):
    """Whether img (H x W x 3) appears pixel for pixel somewhere in fig."""
    h, w = img.shape[:2]
    if fig.shape[0] < h or fig.shape[1] < w:
        return False
    for y in range(fig.shape[0] - h + 1):
        rows = np.lib.stride_tricks.sliding_window_view(fig[y], (w, 3))[:, 0]
        for x in np.nonzero((rows == img[0]).all(axis=(1, 2)))[0]:
            if np.array_equal(fig[y:y + h, x:x + w], img):
                return True
    return False


def camera_info(cam, w, h, stamp, optical):
    k = [cam['fx'], 0.0, cam['cx'], 0.0, cam['fy'], cam['cy'], 0.0, 0.0, 1.0]
    return CameraInfo(header=Header(stamp=Time(stamp // 10**9, stamp % 10**9), frame_id=optical),
                      height=h, width=w, distortion_model='plumb_bob', d=[0.0] * 5, k=k,
                      r=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], p=k[:3] + [0.0] + k[3:6] + [0.0] + k[6:] + [0.0])


def stamp_of(g):
    return g.header.stamp.sec * 10**9 + g.header.stamp.nanosec


def run_checks(node, log_path, rgb, depth, w, h, cam, cfg, expected, camera_writers,
               grid_r, optical, bench, world):
    wr = camera_writers()

    def discover():
        """Every writer and reader matched with the node."""
        while left() > 0 and not (
                all(len(x.get_matched_subscriptions()) for x in wr.values())
                and all(len(r.get_matched_publications()) for r in grid_r.values())):
            check(node.poll() is None, 'node running during discovery')
            if failures:
                return
            time.sleep(0.1)
        check(left() > 0, 'node discovered by Cyclone')

    discover()
    received = {k: {} for k in grid_r}

    def collect():
        for layer, r in grid_r.items():
            for g in r.take(N=50):
                received[layer].setdefault(stamp_of(g), []).append(g)

    def send(stamp, **kw):
        rim, dim = image_msgs(rgb, depth, w, h, stamp, optical, **kw)
        wr['info'].write(camera_info(cam, w, h, stamp, optical))
        wr['rgb'].write(rim)
        wr['depth'].write(dim)
        load.sent_images(2)

    def good(stamp, **kw):
        t0 = time.monotonic()
        for _ in range(5):
            send(stamp, **kw)
            end = time.monotonic() + 4
            while time.monotonic() < end and left() > 0:
                collect()
                # Every topic read (the overlays too, when the node publishes them: they
                # go out after the grids, and the last frame's were once missed).
                if all(stamp in received[l] for l in received):
                    return time.monotonic() - t0
                time.sleep(0.005)
        check(False, f'grids for frame stamp {stamp} ({kw})')
        return None

    def bad(stamp, needle, **kw):
        before = open(log_path).read().count(needle)
        for _ in range(5):
            send_bad(stamp, **kw)
            end = time.monotonic() + 3
            while time.monotonic() < end:
                if open(log_path).read().count(needle) > before:
                    return
                time.sleep(0.05)
        check(False, f'node logged "{needle}" for stamp {stamp}')

    def send_bad(stamp, kind):
        rim, dim = image_msgs(rgb, depth, w, h, stamp, optical)
        if kind == 'encoding':
            rim.encoding = 'yuv422'
        elif kind == 'size':
            dim, _ = (image_msgs(rgb, depth[: h // 2, : w // 2], w, h, stamp, optical)[1], None)
        elif kind == 'transform':
            rim.header.frame_id = 'no_such_frame'
            dim.header.frame_id = 'no_such_frame'
        wr['info'].write(camera_info(cam, w, h, stamp, optical))
        wr['rgb'].write(rim)
        wr['depth'].write(dim)
        load.sent_images(2)

    s = 10**9
    peer = load.Peer(node, log_path, wr, received, collect, good, check, left,
                     image_msgs(rgb, depth, w, h, 0, optical),
                     camera_info(cam, w, h, 0, optical), w, h)
    if bench:
        good(1 * s)
        rate(good, w, h, s)
        peer.open_loop(2.0, 20, 200 * s)
        peer.flood(load.FLOOD_HZ, load.FLOOD_S, 300 * s, 400 * s)
        return
    good(1 * s)
    bad(2 * s, 'unknown encoding', kind='encoding')
    good(3 * s, rgb_enc='bgr8')
    bad(4 * s, 'wrong size', kind='size')
    good(5 * s, depth_enc='32FC1')
    bad(6 * s, 'no transform', kind='transform')
    good(7 * s)
    # The camera's writers go away (dds_delete) and come back with new GUIDs and sequence
    # numbers starting again.
    for x in wr.values():
        x.__del__()
    time.sleep(1.0)
    check(node.poll() is None, 'node running after its publishers left')
    wr.clear()
    wr.update(camera_writers())
    discover()
    good(8 * s)
    collect()
    check(node.poll() is None, 'node still running after the bad frames')
    for stamp in (2 * s, 4 * s, 6 * s):
        check(all(stamp not in received[l] for l in LAYERS), f'no grid for bad frame {stamp}')
    for layer in LAYERS:
        for stamp in (1 * s, 3 * s, 5 * s, 7 * s, 8 * s):
            for g in received[layer].get(stamp, []):
                check(g.header.frame_id == 'base_link', f'{layer} {stamp}: frame_id')
                check((g.info.width, g.info.height) == (cfg['cells_x'], cfg['cells_y']),
                      f'{layer} {stamp}: size {g.info.width}x{g.info.height}')
                check(abs(g.info.resolution - cfg['resolution_m']) < 1e-6,
                      f'{layer} {stamp}: resolution {g.info.resolution}')
                o = g.info.origin
                check([o.position.x, o.position.y] == cfg['origin_m'] and o.position.z == 0.0,
                      f'{layer} {stamp}: origin {o.position}')
                check((o.orientation.x, o.orientation.y, o.orientation.z, o.orientation.w)
                      == (0.0, 0.0, 0.0, 1.0), f'{layer} {stamp}: orientation')
                got = np.array(g.data, dtype=np.int8).reshape(cfg['cells_y'], cfg['cells_x'])
                diff = int((got != expected[layer]).sum())
                check(diff == 0, f'{layer} {stamp}: {diff} cells differ from regolith run')
    for name in OVERLAYS:
        fig = expected[name]
        for stamp in (1 * s, 3 * s, 5 * s, 7 * s, 8 * s):
            got = received[name].get(stamp, [])
            check(len(got) > 0, f'{name} for frame {stamp}')
            for m in got:
                check(m.header.frame_id == optical, f'{name} {stamp}: frame_id {m.header.frame_id}')
                check((m.encoding, m.width, m.height, m.step, m.is_bigendian)
                      == ('rgb8', w, h, 3 * w, 0),
                      f'{name} {stamp}: {m.encoding} {m.width}x{m.height} step {m.step}')
                if len(m.data) == rgb.size:
                    px = np.frombuffer(bytes(m.data), dtype=np.uint8).reshape(rgb.shape)
                    check(not np.array_equal(px, rgb), f'{name} {stamp}: blended, not the input')
                    check(panel_in(fig, px), f'{name} {stamp}: equal to the panel of '
                          f'regolith run\'s {name}.png')
                else:
                    check(False, f'{name} {stamp}: {len(m.data)} bytes')
        for stamp in (2 * s, 4 * s, 6 * s):
            check(stamp not in received[name], f'no {name} for bad frame {stamp}')
    print('checked frames:', {l: sorted(k // s for k in received[l]) for l in received},
          flush=True)

    peer.extra_out = world_map(world, log_path, good, cfg, expected['hybrid'], 9 * s)
    rate(good, w, h, s)
    peer.flood(load.FLOOD_HZ, load.FLOOD_S, 300 * s, 400 * s)


# `regolith ros --world-map`'s defaults: a 40 m square map centred on the first pose.
WORLD_SIZE_M = 40.0


def world_map(world, log_path, good, cfg, hybrid, stamp):
    """--world-map odom: no map while /tf has no pose in odom (said once in the log); then,
    with base_link at (2.3, -1.7) in odom (yaw 0, whole cells), the next frame's map is the
    40 m map centred there, holding that frame's hybrid grid cell for cell at the pose and
    nothing else. Returns the map's data bytes (the node publishes one per frame)."""
    tf_w, map_r = world
    check("no base_link pose in 'odom'" in open(log_path).read(),
          'node logged that it had no pose in odom')
    check(not [m for m in map_r.take(N=50)], 'no world map before a pose in odom')
    px, py = 2.3, -1.7
    tf_w.write(TFMessage(transforms=[TransformStamped(
        header=Header(stamp=Time(0, 0), frame_id='odom'), child_frame_id='base_link',
        transform=Transform(translation=Vector3(px, py, 0.0),
                            rotation=Quaternion(0.0, 0.0, 0.0, 1.0)))]))
    time.sleep(0.5)
    good(stamp)
    maps, end = [], time.monotonic() + 5
    while not maps and time.monotonic() < end:
        maps = [m for m in map_r.take(N=50) if stamp_of(m) == stamp]
        time.sleep(0.01)
    check(len(maps) == 1, f'one world map for frame {stamp} (got {len(maps)})')
    if not maps:
        return 0
    m = maps[0]
    res = cfg['resolution_m']
    n = math.ceil(round(WORLD_SIZE_M / res, 6))
    check(m.header.frame_id == 'odom', f'world map frame_id {m.header.frame_id}')
    check((m.info.width, m.info.height) == (n, n), f'world map {m.info.width}x{m.info.height}')
    o = m.info.origin.position
    check(abs(o.x - (px - WORLD_SIZE_M / 2)) < 1e-6 and abs(o.y - (py - WORLD_SIZE_M / 2)) < 1e-6,
          f'world map origin ({o.x}, {o.y}): centred on the first pose')
    got = np.array(m.data, dtype=np.int8).reshape(n, n)
    # The grid's cell (0, 0) corner, base_link coordinates, is at the pose plus origin_m.
    x0 = round((px + cfg['origin_m'][0] - o.x) / res)
    y0 = round((py + cfg['origin_m'][1] - o.y) / res)
    block = got[y0:y0 + cfg['cells_y'], x0:x0 + cfg['cells_x']]
    check(np.array_equal(block, hybrid),
          f'world map at the pose equals the hybrid grid ({int((block != hybrid).sum())} '
          f'cells differ)')
    outside = got.copy()
    outside[y0:y0 + cfg['cells_y'], x0:x0 + cfg['cells_x']] = -1
    check(int((outside != -1).sum()) == 0, 'world map unknown outside the frame\'s grid')
    print(f'world map: {n}x{n} in odom, frame {stamp // 10**9} at ({px}, {py}), '
          f'{int((got != -1).sum())} cells known', flush=True)
    return len(m.data)


def rate(good, w, h, s):
    """Closed-loop rate: the next frame as soon as the last one's grids arrived."""
    times = []
    for i in range(10):
        if left() < 10:
            break
        dt = good((100 + i) * s)
        if dt is not None:
            times.append(dt)
    if times:
        print(f'closed loop {w}x{h}: {len(times)} frames, {len(times) / sum(times):.2f} frames/s, '
              f'round trip mean {1e3 * sum(times) / len(times):.1f} ms, max {1e3 * max(times):.1f} ms',
              flush=True)


if __name__ == '__main__':
    sys.exit(main())
