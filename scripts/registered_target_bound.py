#!/usr/bin/env python3
"""Upper bounds of the GAN's registered paired target (README, "Training the shipped cpu-small
model"): score the target itself, as if it were the generator's output, against the truth.

Re-implements `gan::data::registered_target` and the eval's pixel metrics (over cells the truth
knows; wall boundary F1 within 1 cell) in numpy, so variants can be tried without training.
Usage: scripts/registered_target_bound.py DATASET [N]   (DATASET with testA/ and pairedB/)
Needs numpy, pillow and scipy.
"""
import os
import sys

import numpy as np
from PIL import Image
from scipy import ndimage


def classes(path):
    """0 unknown, 1 occupied, 2 free (map_saver palette: occupied 0, unknown 205, free 254)."""
    g = np.array(Image.open(path).convert("L"))
    c = np.zeros(g.shape, np.int8)
    c[g < 100] = 1
    c[g > 230] = 2
    return c


def dilate(m, r):
    """Chebyshev dilation by r cells."""
    return ndimage.binary_dilation(m, np.ones((2 * r + 1, 2 * r + 1), bool)) if r else m.copy()


def near1(x):
    y = x.copy()
    y[1:] |= x[:-1]
    y[:-1] |= x[1:]
    y[:, 1:] |= x[:, :-1]
    y[:, :-1] |= x[:, 1:]
    return y


def boundary(c):
    return (c == 1) & near1(c == 2)


def score(p, t, m=None):
    """Occupied IoU, free IoU, wall boundary F1 (1 cell), its precision and recall of `p` against
    `t` over the mask `m` (default: the cells `t` knows), as `ogm::metrics` scores them: a class
    or a boundary absent from both maps is a perfect match (1), present in one only a miss (0)."""
    if m is None:
        m = t != 0

    def iou(a, b):
        u = (a | b).sum()
        return (a & b).sum() / u if u else 1.0

    occ = iou((p == 1) & m, (t == 1) & m)
    free = iou((p == 2) & m, (t == 2) & m)
    bp, bt = boundary(p) & m, boundary(t) & m
    if not bp.any() and not bt.any():
        return np.array([occ, free, 1.0, 1.0, 1.0])
    prec = (bp & near1(bt)).sum() / bp.sum() if bp.any() else 0.0
    rec = (bt & near1(bp)).sum() / bt.sum() if bt.any() else 0.0
    f1 = 2 * prec * rec / (prec + rec) if prec + rec > 0 else 0.0
    return np.array([occ, free, f1, prec, rec])


def registered(a, b, radius=3, margin=6, min_blob=None, add_walls=True):
    """`gan::data::registered_target`; with `min_blob`, only occupied components smaller than
    that (8-connected cells) may be removed."""
    ao, af, ak, bo, bf = a == 1, a == 2, a != 0, b == 1, b == 2
    keep = ao & dilate(bo, margin)
    if min_blob is not None:
        lab, _ = ndimage.label(ao, structure=np.ones((3, 3)))
        keep |= ao & (np.bincount(lab.ravel()) >= min_blob)[lab]
    plan, input_wall_near, near_obs = dilate(bo | bf, margin), dilate(ao, margin), dilate(ak, radius)
    t = np.zeros_like(a)
    t[keep] = 1
    t[ao & ~keep & plan & bf] = 2
    t[af & plan] = 2
    t[~ak & near_obs & bf] = 2
    if add_walls:
        t[af & bo & ~input_wall_near] = 1
        t[~ak & near_obs & bo & ~input_wall_near] = 1
    return t


def main():
    root = sys.argv[1]
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 200
    names = sorted(os.listdir(os.path.join(root, "testA")))[:n]
    pairs = [(classes(os.path.join(root, "testA", f)), classes(os.path.join(root, "pairedB", f))) for f in names]
    rows = [
        ("input", lambda a, b: a),
        ("registered target, all corrections", lambda a, b: registered(a, b)),
        ("without added walls", lambda a, b: registered(a, b, add_walls=False)),
        ("without added walls, only blobs < 30 cells removed", lambda a, b: registered(a, b, min_blob=30, add_walls=False)),
    ]
    print(f"{len(pairs)} maps | occupied IoU | free IoU | wall F1 | precision | recall")
    for name, f in rows:
        s = sum(score(f(a, b), b) for a, b in pairs) / len(pairs)
        print(f"{name} | " + " | ".join(f"{v:.3f}" for v in s))


if __name__ == "__main__":
    main()
