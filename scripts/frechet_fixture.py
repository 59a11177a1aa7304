#!/usr/bin/env python3
"""Reference Fréchet distances for gan/tests/fid_frechet.rs, computed as pytorch-fid does.

pytorch-fid (fid_score.calculate_frechet_distance) takes scipy.linalg.sqrtm of Σ1·Σ2, retries
with 1e-6 on both diagonals if that is not finite, and keeps the real part. The Rust port uses
symmetric eigendecompositions instead; this script writes inputs and scipy's answers so the
test can compare the two routes.

    pip install numpy scipy
    python3 scripts/frechet_fixture.py gan/tests/fixtures/inception/frechet_scipy.json
"""
import json
import sys

import numpy as np
from scipy import linalg


def frechet_pytorch_fid(mu1, sigma1, mu2, sigma2, eps=1e-6):
    # Same steps as pytorch-fid 0.3.0 fid_score.calculate_frechet_distance.
    diff = mu1 - mu2
    covmean, _ = linalg.sqrtm(sigma1.dot(sigma2), disp=False)
    if not np.isfinite(covmean).all():
        offset = np.eye(sigma1.shape[0]) * eps
        covmean = linalg.sqrtm((sigma1 + offset).dot(sigma2 + offset))
    if np.iscomplexobj(covmean):
        if not np.allclose(np.diagonal(covmean).imag, 0, atol=1e-3):
            raise ValueError("imaginary component %s" % np.max(np.abs(covmean.imag)))
        covmean = covmean.real
    return float(diff.dot(diff) + np.trace(sigma1) + np.trace(sigma2) - 2 * np.trace(covmean))


def features_case(rng, name, n1, n2, d):
    mix = rng.normal(size=(d, d)) / np.sqrt(d)
    a = rng.normal(size=(n1, d)) @ mix
    b = rng.normal(size=(n2, d)) @ (mix + 0.3 * rng.normal(size=(d, d)) / np.sqrt(d)) + 0.5
    a = a.astype(np.float32)
    b = b.astype(np.float32)
    stats = []
    for x in (a, b):
        x64 = x.astype(np.float64)
        stats.append((np.mean(x64, axis=0), np.cov(x64, rowvar=False)))
    dist = frechet_pytorch_fid(stats[0][0], stats[0][1], stats[1][0], stats[1][1])
    return {
        "name": name,
        "features_a": a.tolist(),
        "features_b": b.tolist(),
        "mean_a": stats[0][0].tolist(),
        "cov_a": stats[0][1].tolist(),
        "distance": dist,
    }


def cov_case(rng, name, d):
    m = []
    for _ in range(2):
        q = rng.normal(size=(d, d))
        m.append((rng.normal(size=d), q @ q.T / d + 0.01 * np.eye(d)))
    dist = frechet_pytorch_fid(m[0][0], m[0][1], m[1][0], m[1][1])
    return {
        "name": name,
        "mu1": m[0][0].tolist(),
        "sigma1": m[0][1].tolist(),
        "mu2": m[1][0].tolist(),
        "sigma2": m[1][1].tolist(),
        "distance": dist,
    }


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "gan/tests/fixtures/inception/frechet_scipy.json"
    rng = np.random.default_rng(20261214)
    doc = {
        "source": "scripts/frechet_fixture.py (numpy %s, scipy %s)" % (np.__version__, __import__("scipy").__version__),
        "feature_cases": [features_case(rng, "full_rank_16d", 60, 45, 16)],
        "cov_cases": [cov_case(rng, "spd_24d", 24), cov_case(rng, "spd_8d", 8)],
    }
    with open(out + ".tmp", "w") as f:
        json.dump(doc, f)
    import os

    os.replace(out + ".tmp", out)
    print("wrote", out)


if __name__ == "__main__":
    main()
