#!/usr/bin/env python3
"""Pixel scores of a `ganslam eval` run where the robot looked (README, "Training the shipped
cpu-small model").

`ganslam eval` scores over every cell the true map knows: the whole plan, most of which an
exploration episode never saw, so no cleaner can move those cells. This re-scores its inputs and
outputs twice: over the cells the truth knows (as `ganslam eval`; the numbers match its report)
and over those within R cells (Chebyshev) of a cell the input knows, R = the cleaner's reach.
Usage: scripts/near_observed_scores.py DATASET EVAL_DIR [R]
  (DATASET with testA/ and pairedB/; EVAL_DIR with outputs/ from `ganslam eval`; R default 3)
Also counts how many known input cells the cleaner changed. Needs numpy, pillow and scipy.
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from registered_target_bound import classes, dilate, score  # noqa: E402


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    data, run = sys.argv[1], sys.argv[2]
    reach = int(sys.argv[3]) if len(sys.argv) > 3 else 3
    names = sorted(os.listdir(os.path.join(run, "outputs")))
    if not names:
        sys.exit(f"{run}/outputs: no cleaned maps (run `ganslam eval` first)")
    sums = {"truth-known": np.zeros(6), f"within {reach} cells of the input's known cells": np.zeros(6)}
    changed = known = 0
    for f in names:
        x = classes(os.path.join(data, "testA", f))
        t = classes(os.path.join(data, "pairedB", f))
        y = classes(os.path.join(run, "outputs", f))
        masks = [t != 0, (t != 0) & dilate(x != 0, reach)]
        for key, m in zip(sums, masks):
            sums[key] += np.concatenate([score(x, t, m)[:3], score(y, t, m)[:3]])
        changed += ((x != y) & (x != 0)).sum()
        known += (x != 0).sum()
    print(f"{len(names)} maps | occupied IoU in → out | free IoU in → out | wall F1 in → out")
    for key, s in sums.items():
        a = s / len(names)
        print(f"{key} | {a[0]:.3f} → {a[3]:.3f} | {a[1]:.3f} → {a[4]:.3f} | {a[2]:.3f} → {a[5]:.3f}")
    print(f"known input cells changed by the cleaner: {changed} of {known} ({100 * changed / max(known, 1):.2f} %)")


if __name__ == "__main__":
    main()
