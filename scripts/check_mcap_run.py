#!/usr/bin/env python3
"""Check a `ganslam map ... --mcap RUN.mcap` file with two independent readers (PyPI `mcap` and
`rosbags`), as Foxglove / `ros2 bag play` would read it: profile ros2, cdr messages, ros2msg
schemas that rosbags can parse, and the last /map equal to the map_server map of the same run.

    pip install rosbags mcap numpy pillow pyyaml
    python3 scripts/check_mcap_run.py RUN.mcap MAPDIR/map.yaml
"""
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import yaml
from mcap.reader import make_reader
from PIL import Image
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore


def main(run, map_yaml):
    with open(run, 'rb') as f:
        reader = make_reader(f)
        header = reader.get_header()
        assert header.profile == 'ros2', header
        counts = Counter()
        for schema, channel, _ in reader.iter_messages():
            assert channel.message_encoding == 'cdr', channel
            assert schema.encoding == 'ros2msg', schema
            counts[channel.topic] += 1
    print('mcap reader:', dict(counts))

    # rosbags parses the embedded definitions itself (no type store given for them).
    ts = get_typestore(Stores.EMPTY)
    with AnyReader([Path(run)], default_typestore=ts) as r:
        conns = {c.topic: c for c in r.connections}
        last = None
        for c, t, raw in r.messages(connections=[conns['/map']]):
            last = r.deserialize(raw, c.msgtype)
        tfs = [r.deserialize(raw, c.msgtype) for c, t, raw in r.messages(connections=[conns['/tf']])]
        path = [r.deserialize(raw, c.msgtype) for c, t, raw in r.messages(connections=[conns['/path']])][-1]
    frames = {(tr.header.frame_id, tr.child_frame_id) for m in tfs for tr in m.transforms}
    assert frames == {('map', 'odom'), ('odom', 'base_link')}, frames
    print(f'rosbags: /map {last.info.width}x{last.info.height} at {last.info.resolution:.3f} m, '
          f'/tf frames {sorted(frames)}, /path {len(path.poses)} poses')

    meta = yaml.safe_load(open(map_yaml))
    img = np.array(Image.open(Path(map_yaml).parent / meta['image']))
    # map_saver trinary: 0 occupied, 254 free, 205 unknown; the PGM's first row is the top.
    expect = np.full(img.shape, -1, dtype=np.int8)
    expect[img == 0] = 100
    expect[img == 254] = 0
    expect = expect[::-1].reshape(-1)
    got = np.asarray(last.data, dtype=np.int8)
    assert got.shape == expect.shape, (got.shape, expect.shape)
    same = int((got == expect).sum())
    print(f'/map vs {map_yaml}: {same}/{got.size} cells equal')
    assert same == got.size
    assert abs(last.info.origin.position.x - meta['origin'][0]) < 1e-6
    print('OK')


if __name__ == '__main__':
    main(*sys.argv[1:3])
