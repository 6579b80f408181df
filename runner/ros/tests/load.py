"""Open-loop load on `regolith ros` for cyclone_check.py: a camera that publishes at a fixed
rate whatever the node does.

Images are serialised once (Cyclone's Python binding takes about 0.2-0.7 s to serialise a
3 MiB image) and each frame's stamp is patched into the CDR bytes, which go to the C
library's write directly (`ddspy_write`, what DataWriter.write calls after serialising), so
the camera's rate does not depend on the image size.

Accounting rule, in images (RGB and depth each count one), between two lines of the node's
counters (the last periodic `stats:` line before, the `stopped:` line at exit after):
    sent = rgb_received + depth_received + dropped_in_dds
    rgb_received + depth_received = 2 * pairs + dropped_unpaired + waiting
    pairs = published + bad
A sample lost before the node took it (replaced in the DDS reader cache, or lost on the
wire) is only seen as a gap in its writer's sequence numbers when a later sample of that
writer arrives: so the phase ends with a normal frame whose grids must come back, which
makes every earlier loss visible.
"""
import os
import re
import struct
import time

from cyclonedds._clayer import ddspy_write

# Faster than any CPU pipeline so far (about 150 ms a frame here): the node must drop.
FLOOD_HZ = float(os.environ.get('FLOOD_HZ', 50))
FLOOD_S = float(os.environ.get('FLOOD_S', 6))
# Memory, from RustDDS 0.15's constants (ros2-client 0.12's QosProfile cannot set others):
# - each subscribed topic's cache keeps up to 64 samples (its default resource limit,
#   collected on every sample over 64 KiB), so the readers may hold 64 frames' images;
#   allowed twice that (fragments being reassembled, decoded copies);
# - a writer cleans its history every 6 s (`cache_cleaning_period`), whatever its KeepLast
#   depth, so each publisher may hold up to 6 s of what the node published (grids and
#   overlays: measured 20 s floods at 256x256 levelled off 49 MiB up without overlays and
#   87 MiB with them, the difference being 6 s of the two overlays at the publish rate);
# - plus 32 MiB (allocator, pipeline, start-up of threads).
# And it must level off: growth over the flood's second half well under the first half's
# (queueing every frame would grow linearly).
CACHE_SAMPLES = 64
WRITER_CLEAN_S = 6.0

LINE = re.compile(
    r'(\d+) RGB, (\d+) depth received; (\d+) pairs, (\d+) published, (\d+) bad frames; '
    r'dropped: (\d+) in DDS \(sequence gaps\), (\d+) unpaired; (\d+) waiting to pair; '
    r'latency receive->publish mean ([\d.]+) ms, p95 ([\d.]+) ms, max ([\d.]+) ms')
FIELDS = ['rgb', 'depth', 'pairs', 'published', 'bad', 'dds', 'unpaired', 'waiting',
          'mean', 'p95', 'max']
FRAME = re.compile(r'frame \d+ \(RGB stamp (\d+)\.(\d{9})\): published .*?([\d.]+) ms after')

SENT = [0]
pending = []


def sent_images(n):
    SENT[0] += n


def counters(line):
    m = LINE.search(line)
    if not m:
        return None
    return {k: (float(v) if '.' in v else int(v)) for k, v in zip(FIELDS, m.groups())}


def last_counters(text, prefix):
    found = None
    for line in text.splitlines():
        if prefix in line:
            found = counters(line) or found
    return found


def node_latencies(text, stamps):
    """Node latency (ms) of each frame in `stamps`, from the node's per-frame lines."""
    out = {}
    for m in FRAME.finditer(text):
        st = int(m.group(1)) * 10**9 + int(m.group(2))
        if st in stamps:
            out[st] = float(m.group(3))
    return out


def memory(pid):
    """VmRSS and VmHWM (peak) of a process, MiB."""
    got = {}
    for line in open(f'/proc/{pid}/status'):
        k, _, v = line.partition(':')
        if k in ('VmRSS', 'VmHWM'):
            got[k] = int(v.split()[0]) / 1024
    return got


def pct(xs, q):
    """Nearest-rank quantile."""
    xs = sorted(xs)
    return xs[max(0, min(len(xs) - 1, int(-(-q * len(xs) // 1)) - 1))] if xs else float('nan')


def summary(xs):
    if not xs:
        return 'none'
    return (f'mean {sum(xs) / len(xs):.1f} / p95 {pct(xs, 0.95):.1f} / max {max(xs):.1f} ms')


class Prebuilt:
    """A message serialised once; `write(w, stamp)` sends it with another header stamp."""

    def __init__(self, msg, writer):
        ser = msg.serialize(use_version_2=writer._use_version_2)
        ser = ser.ljust((len(ser) + 3) & ~3, b'\0')
        # Plain CDR little-endian; the header's stamp (sec, nanosec) first, built as 0.
        assert ser[:2] == b'\x00\x01' and ser[4:12] == bytes(8), ser[:12]
        self.buf = bytearray(ser)

    def write(self, writer, stamp):
        struct.pack_into('<iI', self.buf, 4, stamp // 10**9, stamp % 10**9)
        ret = ddspy_write(writer._ref, bytes(self.buf))
        if ret < 0:
            raise RuntimeError(f'ddspy_write: {ret}')


class Peer:
    def __init__(self, node, log_path, wr, received, collect, good, check, left, images,
                 info, w, h):
        self.node, self.log_path, self.wr = node, log_path, wr
        self.received, self.collect, self.good, self.check, self.left = (
            received, collect, good, check, left)
        self.images, self.info, self.w, self.h = images, info, w, h
        self.pre = None
        self.sent, self.arrived = {}, {}
        # Bytes the node publishes per frame beyond what `received` holds (the world map).
        self.extra_out = 0

    def poll(self):
        """Takes what arrived; the first hybrid-grid arrival of each frame sent."""
        self.collect()
        now = time.monotonic()
        for st in self.sent:
            if st not in self.arrived and st in self.received['hybrid']:
                self.arrived[st] = now

    def log(self):
        return open(self.log_path).read()

    def idle_counters(self):
        """The node's counters once it is idle: with --stats-secs 1 any change gives a
        `stats:` line within 1.1 s, so when none came for 3 s (longer than a frame takes,
        even on a loaded machine) the last one is current."""
        while self.left() > 10:
            n = self.log().count('stats:')
            end = time.monotonic() + 3.0
            while time.monotonic() < end:
                self.collect()
                time.sleep(0.05)
            if self.log().count('stats:') == n:
                break
        return last_counters(self.log(), 'stats:')

    def send_frames(self, hz, n, base):
        """n frames at hz (open loop; stamps hz apart from base); the send times."""
        if self.pre is None:
            rim, dim = self.images
            self.pre = {'info': Prebuilt(self.info, self.wr['info']),
                        'rgb': Prebuilt(rim, self.wr['rgb']),
                        'depth': Prebuilt(dim, self.wr['depth'])}
        period = 1.0 / hz
        self.sent, self.arrived = {}, {}
        sent = self.sent
        self.rss = []
        t0 = time.monotonic() + 0.05
        for i in range(n):
            stamp = base + round(i * period * 1e9)
            while time.monotonic() < t0 + i * period:
                self.poll()
                time.sleep(0.001)
            for k in ('info', 'rgb', 'depth'):
                self.pre[k].write(self.wr[k], stamp)
            sent_images(2)
            sent[stamp] = time.monotonic()
            if i % max(1, int(hz / 2)) == 0:
                self.rss.append(round(memory(self.node.pid)['VmRSS']))
        return sent, time.monotonic() - t0

    def wait_grids(self, sent, seconds):
        """Collects for up to `seconds` after the last send; the arrivals."""
        end = time.monotonic() + seconds
        while time.monotonic() < end and self.left() > 5:
            self.poll()
            if len(self.arrived) == len(sent):
                break
            time.sleep(0.005)
        return dict(self.arrived)

    def open_loop(self, hz, n, base):
        """A camera at hz: every frame published, none dropped, latencies reported."""
        before = self.idle_counters()
        sent, dt = self.send_frames(hz, n, base)
        arrived = self.wait_grids(sent, 5.0)
        after = self.idle_counters()
        lat = node_latencies(self.log(), set(sent))
        rt = [1e3 * (arrived[s] - sent[s]) for s in arrived]
        times = sorted(arrived.values())
        fps = (len(times) - 1) / (times[-1] - times[0]) if len(times) > 1 else 0.0
        d = {k: after[k] - before[k] for k in ('published', 'dds', 'unpaired', 'bad')}
        print(f'open loop {self.w}x{self.h} at {hz:g} Hz: {n} frames sent in {dt:.1f} s, '
              f'{len(arrived)} got grids ({fps:.2f} frames/s published), node counted '
              f'{d["published"]} published, dropped {d["dds"]} in DDS + {d["unpaired"]} '
              f'unpaired, {d["bad"]} bad; node latency {summary(list(lat.values()))}; '
              f'round trip {summary(rt)}', flush=True)
        self.check(len(arrived) == n, f'open loop {hz} Hz: grids for all {n} frames')

    def flood(self, hz, secs, base, after_stamp):
        """Frames faster than the pipeline: drops counted, memory bounded, node alive."""
        before = self.idle_counters()
        self.check(before is not None, 'a stats line before the flood')
        if before is None:
            return
        stats_lines = self.log().count('stats:')
        sent_before = SENT[0]
        mem0 = memory(self.node.pid)
        n = int(hz * secs)
        sent, dt = self.send_frames(hz, n, base)
        arrived = self.wait_grids(sent, 3.0)
        mem1 = memory(self.node.pid)
        print(f'node VmRSS (MiB) every 0.5 s of the flood: {self.rss}', flush=True)
        self.check(self.node.poll() is None, 'node running after the flood')
        self.check(self.log().count('stats:') > stats_lines,
                   'a periodic stats line while the flood ran')
        # The normal frame after it: answered, and it makes every loss a visible gap.
        self.check(self.good(after_stamp) is not None, 'a normal frame after the flood')
        pending.append(dict(before=before, sent=SENT[0] - sent_before, frames=n, hz=hz, dt=dt,
                            got=len(arrived), mem0=mem0, mem1=mem1, side=self.w,
                            rss=self.rss, frame_bytes=sum(len(self.pre[k].buf) for k in self.pre),
                            out_bytes=self.published_bytes()))

    def published_bytes(self):
        """Data bytes the node publishes per frame: one message of every layer received
        (grids, and overlays where the node makes them), and `extra_out`."""
        total = self.extra_out
        for msgs in self.received.values():
            last = next((ms[-1] for ms in msgs.values() if ms), None)
            if last is not None:
                total += len(last.data)
        return total

    def __repr__(self):
        return f'Peer({self.w}x{self.h})'


def finish(text, check):
    """Checks the flood against the node's exit line."""
    end = last_counters(text, 'stopped:')
    check(end is not None, 'the exit line parses')
    if end is None:
        return
    for p in pending:
        b = p['before']
        d = {k: end[k] - b[k] for k in FIELDS[:8]}
        received = d['rgb'] + d['depth']
        grow = p['mem1']['VmHWM'] - p['mem0']['VmHWM']
        rate = d['published'] / max(p['dt'], 1e-3)
        readers = 2 * CACHE_SAMPLES * p['frame_bytes'] / 2**20
        writers = WRITER_CLEAN_S * rate * p['out_bytes'] / 2**20
        bound = readers + writers + 32
        rss = p['rss']
        mid = len(rss) // 2
        first, second = rss[mid] - rss[0], rss[-1] - rss[mid]
        print(f"flood {p['side']}x{p['side']} at {p['hz']:g} Hz: {p['frames']} frames "
              f"({p['sent']} images with the frame after) sent in {p['dt']:.1f} s; node: "
              f"{received} images received, {d['pairs']} pairs, {d['published']} published "
              f"({p['got']} flood frames' grids seen here), {d['bad']} bad, dropped "
              f"{d['dds']} in DDS + {d['unpaired']} unpaired, {d['waiting']} waiting; "
              f"VmHWM {p['mem0']['VmHWM']:.0f} -> {p['mem1']['VmHWM']:.0f} MiB (bound +{bound:.0f}), "
              f"VmRSS {p['mem0']['VmRSS']:.0f} -> {p['mem1']['VmRSS']:.0f} MiB", flush=True)
        check(p['sent'] == received + d['dds'],
              f"images sent {p['sent']} == received {received} + dropped in DDS {d['dds']}")
        check(received == 2 * d['pairs'] + d['unpaired'] + d['waiting'],
              f"received {received} == 2 x pairs {d['pairs']} + unpaired {d['unpaired']} + "
              f"waiting {d['waiting']}")
        check(d['pairs'] == d['published'] + d['bad'],
              f"pairs {d['pairs']} == published {d['published']} + bad {d['bad']}")
        check(d['bad'] == 0, 'no bad frame in the flood')
        check(d['dds'] + d['unpaired'] > 0, 'the flood made the node drop, and it said so')
        check(0 < d['published'] < p['frames'],
              f"some but not all flood frames published ({d['published']} of {p['frames']})")
        check(p['got'] <= d['published'], 'no more flood grids seen than the node published')
        check(grow <= bound, f'VmHWM grew {grow:.0f} MiB in the flood (bound {bound:.0f} MiB: '
              f'readers {readers:.0f}, writers {writers:.0f} ({rate:.1f} frames/s x '
              f'{p["out_bytes"] / 2**20:.2f} MiB x {WRITER_CLEAN_S:g} s), 32 more)')
        # Decelerating growth: RustDDS's topic cache still fills during a 6 s flood (on an
        # idle machine the node takes every sample, so the cache fills more slowly: seen
        # +41 then +14 MiB), while a queue without bound grows as fast in both halves. The
        # absolute bound above is the memory check; this one catches steady growth.
        check(second <= max(4, 0.6 * first),
              f'VmRSS levels off: +{first} MiB in the first half of the flood, +{second} in '
              f'the second (at most 0.6 x the first, or 4 MiB)')
