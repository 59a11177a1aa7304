#!/usr/bin/env python3
"""Fixture for gan/tests/fid_inception.rs: pytorch-fid's own InceptionV3 with deterministic weights.

Full Inception-v3 weights are ~95 MB, too big to ship. Instead every parameter is a pure
function of (seed, state-dict key, element index) -- a splitmix64 hash, computed with exact
integer arithmetic and one rounding f64 -> f32 -- which `gan::eval::HashWeights` reproduces bit
for bit in Rust. Only the inputs (small grey map PNGs) and pytorch-fid's 2048-d pool3 features
are shipped.

The network is pytorch-fid's, not a re-implementation: `pytorch_fid.inception.InceptionV3`
(FIDInceptionA/C/E_1/E_2, bilinear resize to 299 with align_corners=False, [0,1] -> [-1,1]),
with its weight download replaced by the hash weights (loaded with load_state_dict(strict=True),
so the key set is exactly pytorch-fid's). Images are read as pytorch-fid's fid_score does (PIL
convert('RGB'), ToTensor).

    pip install numpy scipy pillow torch        # then, without their dependencies:
    pip install --no-deps torchvision pytorch-fid
    python3 scripts/inception_fixture.py gan/tests/fixtures/inception [--pth full.pth]

--pth also writes the full random state dict as a .pth (95 MB, not shipped) so that the
optional test `GANSLAM_INCEPTION_PTH=full.pth cargo test -p gan --test fid_inception` checks
loading a real pytorch-fid-layout checkpoint end to end. A tiny subset checkpoint (the first
conv block, zip and legacy serialisation) is always written for the loader tests.
"""
import argparse
import json
import os

import numpy as np
import torch
from PIL import Image

import pytorch_fid.inception as pfi
from pytorch_fid.fid_score import ImagePathDataset
import torchvision.transforms as TF

SEED = 0
GOLDEN = np.uint64(0x9E3779B97F4A7C15)
M1 = np.uint64(0xBF58476D1CE4E5B9)
M2 = np.uint64(0x94D049BB133111EB)


def fnv1a64(s):
    h = 0xCBF29CE484222325
    for b in s.encode("utf-8"):
        h ^= b
        h = (h * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def uniform(seed, name, n):
    """u_i in [0,1): splitmix64(h + i*GOLDEN) >> 11, times 2^-53 (exact in f64)."""
    with np.errstate(over="ignore"):
        h = np.uint64(fnv1a64(name) ^ seed)
        z = h + np.arange(n, dtype=np.uint64) * GOLDEN
        z = z + GOLDEN
        z = (z ^ (z >> np.uint64(30))) * M1
        z = (z ^ (z >> np.uint64(27))) * M2
        z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)).astype(np.float64) * (2.0 ** -53)


def param_value(seed, name, shape):
    n = int(np.prod(shape)) if len(shape) else 1
    u = uniform(seed, name, n)
    if name.endswith("conv.weight"):
        fan_in = int(np.prod(shape[1:]))
        v = (2.0 * u - 1.0) * np.sqrt(6.0 / fan_in)  # He-uniform: keeps ReLU activations O(1)
    elif name.endswith("bn.weight"):
        v = 0.8 + 0.4 * u
    elif name.endswith("bn.bias") or name.endswith("bn.running_mean"):
        v = 0.2 * (2.0 * u - 1.0)
    elif name.endswith("bn.running_var"):
        v = 0.5 + u
    else:  # fc.weight / fc.bias: unused by pool3 features
        v = 0.01 * (2.0 * u - 1.0)
    return torch.from_numpy(v.astype(np.float32).reshape(shape))


def hash_state_dict(seed):
    # Exactly the module pytorch_fid.inception.fid_inception_v3() builds, before its download.
    net = pfi._inception_v3(num_classes=1008, aux_logits=False, weights=None)
    net.Mixed_5b = pfi.FIDInceptionA(192, pool_features=32)
    net.Mixed_5c = pfi.FIDInceptionA(256, pool_features=64)
    net.Mixed_5d = pfi.FIDInceptionA(288, pool_features=64)
    net.Mixed_6b = pfi.FIDInceptionC(768, channels_7x7=128)
    net.Mixed_6c = pfi.FIDInceptionC(768, channels_7x7=160)
    net.Mixed_6d = pfi.FIDInceptionC(768, channels_7x7=160)
    net.Mixed_6e = pfi.FIDInceptionC(768, channels_7x7=192)
    net.Mixed_7b = pfi.FIDInceptionE_1(1280)
    net.Mixed_7c = pfi.FIDInceptionE_2(2048)
    sd = {}
    for k, t in net.state_dict().items():
        if k.endswith("num_batches_tracked"):
            sd[k] = torch.zeros((), dtype=torch.int64)
        else:
            sd[k] = param_value(seed, k, tuple(t.shape))
    return sd


def make_maps(rng):
    """Grey map PNGs in the map_saver palette (254 free, 0 occupied, 205 unknown)."""
    maps = []
    for h, w in [(64, 64), (96, 128), (310, 300)]:
        img = np.full((h, w), 205, np.uint8)
        y0, x0 = h // 8, w // 8
        img[y0 : h - y0, x0 : w - x0] = 254
        img[y0, x0 : w - x0] = 0
        img[h - y0 - 1, x0 : w - x0] = 0
        img[y0 : h - y0, x0] = 0
        img[y0 : h - y0, w - x0 - 1] = 0
        img[y0 : h - y0, w // 2] = 0  # a dividing wall with a door
        img[h // 2 - 3 : h // 2 + 3, w // 2] = 254
        noise = rng.random((h, w))
        img[(noise < 0.03) & (img == 254)] = 0  # speckle
        img[(noise > 0.97) & (img == 254)] = 205
        maps.append(img)
    return maps


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out_dir")
    ap.add_argument("--pth", help="also write the full random state dict here (not shipped)")
    a = ap.parse_args()
    os.makedirs(a.out_dir, exist_ok=True)
    torch.set_num_threads(2)

    sd = hash_state_dict(SEED)
    pfi.load_state_dict_from_url = lambda *args, **kw: sd
    model = pfi.InceptionV3([pfi.InceptionV3.BLOCK_INDEX_BY_DIM[2048]]).eval()

    rng = np.random.default_rng(7)
    files = []
    for i, m in enumerate(make_maps(rng)):
        p = os.path.join(a.out_dir, "map%d.png" % i)
        Image.fromarray(m, mode="L").save(p)
        files.append(p)
    ds = ImagePathDataset(files, transforms=TF.ToTensor())
    feats = []
    with torch.no_grad():
        for i in range(len(ds)):
            pred = model(ds[i].unsqueeze(0))[0]
            feats.append(pred.squeeze(3).squeeze(2)[0].double().tolist())
    doc = {
        "source": "scripts/inception_fixture.py: pytorch_fid %s InceptionV3 (torch %s), hash weights seed %d"
        % (__import__("pytorch_fid").__version__, torch.__version__, SEED),
        "seed": SEED,
        "images": [os.path.basename(f) for f in files],
        "features": feats,
        "keys": {k: list(v.shape) for k, v in sd.items()},
    }
    tmp = os.path.join(a.out_dir, "features.json.tmp")
    with open(tmp, "w") as f:
        json.dump(doc, f)
    os.replace(tmp, os.path.join(a.out_dir, "features.json"))

    # Tiny checkpoints of the first conv block, both serialisations, for the loader tests.
    sub = {k: v for k, v in sd.items() if k.startswith("Conv2d_1a_3x3.")}
    torch.save(sub, os.path.join(a.out_dir, "conv1a_zip.pth"))
    torch.save(sub, os.path.join(a.out_dir, "conv1a_legacy.pth"), _use_new_zipfile_serialization=False)
    if a.pth:
        torch.save(sd, a.pth)
    f = np.array(feats)
    print("features: %d x %d, mean %.4f, std %.4f, max %.4f" % (f.shape[0], f.shape[1], f.mean(), f.std(), f.max()))


if __name__ == "__main__":
    main()
