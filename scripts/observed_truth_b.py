#!/usr/bin/env python3
"""Make a copy of a `ganslam generate` training set whose clean domain (trainB/) shows only what
the robot could have cleaned: each trainA tile's true map (pairedB/) with every cell farther
than R cells (Chebyshev) from a cell the tile knows set to unknown (README, "Training the
shipped cpu-small model", experiment of 2026-12-20).

The generated trainB/ holds whole clean plans, which a partial observation can never look like,
so the discriminator tells them apart by the shape of the known area alone. Masked like this,
the two domains differ only in how clean the walls and free space are.

Usage: scripts/observed_truth_b.py DATASET OUT [R]
  DATASET with trainA/ and pairedB/; OUT gets links to DATASET's trainA/, pairedB/ and its
  JSON files, and a new trainB/ (one image per trainA image, same name). R defaults to 3 (the
  cleaner's reach). Needs numpy, pillow and scipy. Writes each image to a temp name first.
"""
import os
import sys

import numpy as np
from PIL import Image

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from registered_target_bound import classes, dilate  # noqa: E402

UNKNOWN = 205


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    src, out = sys.argv[1], sys.argv[2]
    reach = int(sys.argv[3]) if len(sys.argv) > 3 else 3
    for sub in ("trainA", "pairedB"):
        if not os.path.isdir(os.path.join(src, sub)):
            sys.exit(f"{os.path.join(src, sub)}: missing folder (need trainA/ and pairedB/)")
    os.makedirs(os.path.join(out, "trainB"), exist_ok=True)
    for name in ("trainA", "pairedB", "manifest.jsonl", "dataset.json", "summary.json"):
        link, target = os.path.join(out, name), os.path.abspath(os.path.join(src, name))
        if os.path.exists(target) and not os.path.lexists(link):
            os.symlink(target, link)
    names = sorted(n for n in os.listdir(os.path.join(src, "trainA")) if n.endswith(".png"))
    made = 0
    for n in names:
        truth_path = os.path.join(src, "pairedB", n)
        if not os.path.exists(truth_path):
            sys.exit(f"{truth_path}: no true map for trainA/{n}")
        a = classes(os.path.join(src, "trainA", n))
        t = np.array(Image.open(truth_path).convert("L"))
        if a.shape != t.shape:
            sys.exit(f"{truth_path}: {t.shape} differs from trainA/{n}'s {a.shape}")
        near = dilate(a != 0, reach)
        dst = os.path.join(out, "trainB", n)
        Image.fromarray(np.where(near, t, UNKNOWN).astype(np.uint8)).save(dst + ".tmp", "PNG")
        os.replace(dst + ".tmp", dst)
        made += 1
    print(f"{made} masked clean images in {os.path.join(out, 'trainB')} (reach {reach})")


if __name__ == "__main__":
    main()
