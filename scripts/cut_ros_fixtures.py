#!/usr/bin/env python3
"""Cut the small ROS test fixtures in slam/tests/data/ros/ from the real bags in
../shared/data/real/bags/ (see slam/tests/data/ros/SOURCE.md), copying message bytes unchanged,
and print the values the reader tests compare against (decoded by rosbags, an independent reader).

Needs `pip install rosbags mcap`. Run from the repository root:
    python3 scripts/cut_ros_fixtures.py [SHARED_BAGS_DIR]
"""
import math
import shutil
import subprocess
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

BAGS = Path(sys.argv[1] if len(sys.argv) > 1 else '../shared/data/real/bags')
OUT = Path('slam/tests/data/ros')
TS = get_typestore(Stores.ROS2_HUMBLE)


def window(reader, topics, t0, t1, always=('/tf_static',)):
    """Messages of `topics` with log time in [t0, t1) s after the start, plus all of `always`."""
    start = reader.start_time
    conns = [c for c in reader.connections if c.topic in topics or c.topic in always]
    for c, t, raw in reader.messages(connections=conns):
        rel = (t - start) * 1e-9
        if c.topic in always or t0 <= rel < t1:
            yield c, t, raw


def cut_turtlebot():
    src = BAGS / 'turtlebot4_mac_first_floor'
    dst = OUT / 'turtlebot4_cut'
    shutil.rmtree(dst, ignore_errors=True)
    with AnyReader([src], default_typestore=TS) as r, Writer2(dst, version=8) as w:
        conns = {}
        for c, t, raw in window(r, {'/scan', '/odom', '/tf'}, 20.0, 21.5):
            if c.topic not in conns:
                conns[c.topic] = w.add_connection(c.topic, c.msgtype, typestore=TS,
                                                  offered_qos_profiles=c.ext.offered_qos_profiles)
            w.write(conns[c.topic], t, raw)
    return dst


def cut_neato():
    src = BAGS / 'neato_left_side.bag'
    dst = OUT / 'neato_cut.bag'
    dst.unlink(missing_ok=True)
    w = Writer1(dst)
    w.set_compression(Writer1.CompressionFormat.BZ2)
    w.chunk_threshold = 16 * 1024  # several chunks, so that a cut file still holds some
    with AnyReader([src], default_typestore=TS) as r, w:
        conns = {}
        for c, t, raw in window(r, {'/scan', '/stable_scan', '/odom', '/tf'}, 10.0, 12.0):
            key = (c.topic, c.id)
            if key not in conns:
                conns[key] = w.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data,
                                              md5sum=c.digest, callerid=c.ext.callerid)
            w.write(conns[key], t, raw)
    return dst


def to_mcap(db3_dir):
    dst = OUT / 'turtlebot4_cut.mcap'
    tmp = OUT / 'mcap_tmp'
    shutil.rmtree(tmp, ignore_errors=True)
    dst.unlink(missing_ok=True)
    subprocess.run(['rosbags-convert', '--src', str(db3_dir), '--dst', str(tmp),
                    '--dst-storage', 'mcap'], check=True)
    (mcap,) = tmp.glob('*.mcap')
    rechunk(mcap, dst)
    shutil.rmtree(tmp)
    return dst


def rechunk(src, dst):
    """Rewrite an MCAP in zstd chunks of 16 KiB (rosbags-convert writes one chunk), so that the
    zstd path is tested and a cut file still holds whole chunks. Records are copied as they are."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer
    with open(src, 'rb') as f, open(dst, 'wb') as out:
        r = make_reader(f)
        header = r.get_header()
        w = Writer(out, chunk_size=16 * 1024, compression=CompressionType.ZSTD)
        w.start(profile=header.profile, library=header.library)
        schemas, channels = {}, {}
        for schema, channel, message in r.iter_messages(log_time_order=False):
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding,
                                                          schemas[schema.id], channel.metadata)
            w.add_message(channels[channel.id], message.log_time, message.data,
                          message.publish_time, message.sequence)
        w.finish()


def stamp(h):
    return f'{h.stamp.sec}.{h.stamp.nanosec:09d}'


def expected(path):
    """Print what rosbags decodes: counts, then the first LaserScan, Odometry and TF."""
    with AnyReader([path], default_typestore=TS) as r:
        print(f'== {path}')
        for c in r.connections:
            print(f'  {c.topic} {c.msgtype} {c.msgcount}')
        seen = set()
        for c, t, raw in r.messages():
            if c.topic in seen:
                continue
            seen.add(c.topic)
            m = r.deserialize(raw, c.msgtype)
            if c.msgtype.endswith('LaserScan'):
                rr = list(m.ranges)
                nonfinite = sum(1 for x in rr if not math.isfinite(x))
                print(f'  {c.topic}: stamp {stamp(m.header)} frame {m.header.frame_id} '
                      f'angle_min {m.angle_min!r} angle_increment {m.angle_increment!r} '
                      f'range_min {m.range_min!r} range_max {m.range_max!r} n {len(rr)} '
                      f'nonfinite {nonfinite} r[0] {rr[0]!r} r[100] {rr[100]!r} r[300] {rr[300]!r}')
            elif c.msgtype.endswith('Odometry'):
                p, q = m.pose.pose.position, m.pose.pose.orientation
                print(f'  {c.topic}: stamp {stamp(m.header)} {m.header.frame_id}->{m.child_frame_id} '
                      f'p {p.x!r} {p.y!r} {p.z!r} q {q.x!r} {q.y!r} {q.z!r} {q.w!r}')
            elif c.msgtype.endswith('TFMessage'):
                for tr in m.transforms[:2]:
                    p, q = tr.transform.translation, tr.transform.rotation
                    print(f'  {c.topic}: {len(m.transforms)} transforms; stamp {stamp(tr.header)} '
                          f'{tr.header.frame_id}->{tr.child_frame_id} p {p.x!r} {p.y!r} {p.z!r} '
                          f'q {q.x!r} {q.y!r} {q.z!r} {q.w!r}')


if __name__ == '__main__':
    OUT.mkdir(parents=True, exist_ok=True)
    tb = cut_turtlebot()
    nb = cut_neato()
    mc = to_mcap(tb)
    for p in (tb, nb, mc):
        expected(p)
