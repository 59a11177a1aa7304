#!/usr/bin/env python3
"""Read a `ganslam vectorize` DXF with ezdxf and check its layers and entity counts.

    python3 scripts/check_dxf.py OUT/plan.dxf

The counts must match plan.geojson beside it: one LINE on WALLS per wall, one closed
POLYLINE on ROOMS per room, one LINE on DOORS per door. Needs `pip install ezdxf`.
Exit status 0 when every check passes, 1 otherwise.
"""
import json
import sys
from collections import Counter
from pathlib import Path

try:
    import ezdxf
except ImportError:
    sys.exit("ezdxf is not installed: pip install ezdxf")


def main(path: Path) -> int:
    doc = ezdxf.readfile(path)
    msp = doc.modelspace()
    layers = {layer.dxf.name for layer in doc.layers}
    counts = Counter((e.dxftype(), e.dxf.layer) for e in msp)
    features = json.loads((path.parent / "plan.geojson").read_text())["features"]
    want = Counter(f["properties"]["layer"] for f in features)
    closed = sum(
        1 for e in msp.query('POLYLINE[layer=="ROOMS"]') if e.is_closed
    )
    checks = [
        ("DXF version", doc.dxfversion, "AC1009"),
        ("layers WALLS, ROOMS, DOORS", sorted({"WALLS", "ROOMS", "DOORS"} & layers), ["DOORS", "ROOMS", "WALLS"]),
        ("LINE on WALLS", counts[("LINE", "WALLS")], want["wall"]),
        ("closed POLYLINE on ROOMS", closed, want["room"]),
        ("POLYLINE on ROOMS", counts[("POLYLINE", "ROOMS")], want["room"]),
        ("LINE on DOORS", counts[("LINE", "DOORS")], want["door"]),
    ]
    ok = True
    for name, got, expected in checks:
        good = got == expected
        ok &= good
        print(f"{'ok ' if good else 'BAD'} {name}: {got} (expected {expected})")
    print(f"entities: {dict(counts)}")
    return 0 if ok else 1


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    sys.exit(main(Path(sys.argv[1])))
