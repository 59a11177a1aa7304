#!/usr/bin/env python3
"""PyTorch CPU baseline for `cargo run --release -p gan --example bench`: the same CUT networks
(antialiased ResNet generator, antialiased PatchGAN, PatchSampleF, PatchNCE with QS-Attn global
selection on the last two NCE layers, identity NCE, LSGAN, Adam 2e-4 (0.5, 0.999), batch 1) and
the same per-iteration schedule as gan::Trainer::step, on uniform random inputs.

    pip install torch          # plain PyPI wheel (no --index-url is reachable here)
    python3 scripts/torch_cut_bench.py [--iters 10] [--warmup 3] [--threads 2] [--infer-only] configs/gan/cpu-small.json

Prints one JSON line per measurement, with the same keys as the Rust bench.
"""
import json
import statistics
import sys
import time

import torch
import torch.nn as nn
import torch.nn.functional as F


def blur_down(x):
    c = x.shape[1]
    f = torch.tensor([1.0, 2.0, 1.0])
    k = (f[:, None] * f[None, :] / 16.0).repeat(c, 1, 1, 1)
    return F.conv2d(F.pad(x, (1, 1, 1, 1), mode="reflect"), k, stride=2, groups=c)


def blur_up(x):
    # CUT's Upsample(filt 4, replicate) is exactly bilinear x2, align_corners=False.
    return F.interpolate(x, scale_factor=2, mode="bilinear", align_corners=False)


class Block(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.c1, self.c2 = nn.Conv2d(c, c, 3), nn.Conv2d(c, c, 3)
        self.n = nn.InstanceNorm2d(c)

    def forward(self, x):
        h = F.relu(self.n(self.c1(F.pad(x, (1,) * 4, mode="reflect"))))
        return x + self.n(self.c2(F.pad(h, (1,) * 4, mode="reflect")))


class G(nn.Module):
    def __init__(self, m):
        super().__init__()
        g, cin, cout = m["ngf"], m["input_nc"], m["output_nc"]
        self.stem, self.d1, self.d2 = nn.Conv2d(cin, g, 7), nn.Conv2d(g, 2 * g, 3, padding=1), nn.Conv2d(2 * g, 4 * g, 3, padding=1)
        self.blocks = nn.ModuleList([Block(4 * g) for _ in range(m["n_blocks"])])
        self.u1, self.u2 = nn.Conv2d(4 * g, 2 * g, 3, padding=1), nn.Conv2d(2 * g, g, 3, padding=1)
        self.head = nn.Conv2d(g, cout, 7)
        nb = m["n_blocks"]
        n = lambda x: F.instance_norm(x)
        self.layers = (
            [lambda x: F.pad(x, (3,) * 4, mode="reflect"), self.stem, n, F.relu, self.d1, n, F.relu, blur_down, self.d2, n, F.relu, blur_down]
            + list(self.blocks)
            + [blur_up, self.u1, n, F.relu, blur_up, self.u2, n, F.relu, lambda x: F.pad(x, (3,) * 4, mode="reflect"), self.head, torch.tanh]
        )

    def forward(self, x, taps=(), encode_only=False):
        feats = []
        for i, l in enumerate(self.layers):
            x = l(x)
            if i in taps:
                feats.append(x)
                if encode_only and i == taps[-1]:
                    return feats
        return x, feats


class D(nn.Module):
    def __init__(self, m):
        super().__init__()
        ndf, nl = m["ndf"], m["n_layers_d"]
        self.first = nn.Conv2d(m["input_nc"], ndf, 4, padding=1)
        mids, c = [], ndf
        for k in range(1, nl):
            co = ndf * min(2 ** k, 8)
            mids.append(nn.Conv2d(c, co, 4, padding=1))
            c = co
        self.mids = nn.ModuleList(mids)
        co = ndf * min(2 ** nl, 8)
        self.last, self.out = nn.Conv2d(c, co, 4, padding=1), nn.Conv2d(co, 1, 4, padding=1)

    def forward(self, x):
        h = blur_down(F.leaky_relu(self.first(x), 0.2))
        for c in self.mids:
            h = blur_down(F.leaky_relu(F.instance_norm(c(h)), 0.2))
        return self.out(F.leaky_relu(F.instance_norm(self.last(h)), 0.2))


def tap_channels(m, layers):
    g = m["ngf"]
    return [m["input_nc"] if l == 0 else g if l <= 3 else 2 * g if l <= 7 else 4 * g for l in layers]


class PatchF(nn.Module):
    def __init__(self, chans, nc):
        super().__init__()
        self.mlps = nn.ModuleList([nn.Sequential(nn.Linear(c, nc), nn.ReLU(), nn.Linear(nc, nc)) for c in chans])

    def forward(self, l, feat, anchor):
        b, c, h, w = feat.shape
        flat = feat.reshape(b, c, h * w).permute(0, 2, 1)
        picked = flat[:, anchor, :] if anchor.dtype == torch.long else anchor @ flat
        x = self.mlps[l](picked.reshape(-1, c))
        return x / (x.norm(dim=1, keepdim=True) + 1e-7)


def qs_attention(feat, n):
    b, c, h, w = feat.shape
    x = feat.reshape(b, c, h * w).permute(0, 2, 1)
    a = torch.softmax(x @ x.transpose(1, 2), dim=2)
    ent = -(a * torch.log(a + 1e-20)).sum(2)
    idx = torch.argsort(ent.detach(), dim=1, stable=True)[:, :n]
    return torch.stack([a[i, idx[i]] for i in range(b)])


def patch_nce(q, k, tau):
    k = k.detach()
    p = q.shape[0]
    l_pos = (q * k).sum(1, keepdim=True)
    l_neg = q @ k.t()
    l_neg = l_neg.masked_fill(torch.eye(p, dtype=torch.bool), -10.0)
    logits = torch.cat([l_pos, l_neg], 1) / tau
    return F.cross_entropy(logits, torch.zeros(p, dtype=torch.long))


def bench(path, iters=10, warmup=3, infer_only=False):
    cfg = json.load(open(path))
    m = cfg["model"]
    s, layers, qs = m["size"], cfg["nce_layers"], cfg["qs_layers"]
    g, d = G(m), D(m)
    f = PatchF(tap_channels(m, layers), m["netf_nc"])
    opt = lambda p: torch.optim.Adam(p, lr=cfg["lr"], betas=(cfg["beta1"], cfg["beta2"]))
    og, od, of = opt(g.parameters()), opt(d.parameters()), opt(f.parameters())
    n = cfg["num_patches"]

    def step():
        a = torch.rand(1, m["input_nc"], s, s) * 2 - 1
        b = torch.rand(1, m["input_nc"], s, s) * 2 - 1
        fake, feats_k = g(torch.cat([a, b]), taps=layers)
        fake_b = fake[:1]
        od.zero_grad()
        ld = 0.5 * ((d(fake_b.detach()) ** 2).mean() + ((d(b) - 1) ** 2).mean())
        ld.backward()
        od.step()
        for p in d.parameters():
            p.requires_grad_(False)
        og.zero_grad(); of.zero_grad()
        lgan = ((d(fake_b) - 1) ** 2).mean() * cfg["lambda_gan"]
        feats_q = g(fake, taps=layers, encode_only=True)
        nce = 0.0
        for l, (fq, fk) in enumerate(zip(feats_q, feats_k)):
            hw = fk.shape[2] * fk.shape[3]
            anchor = qs_attention(fk, n) if l in qs else torch.randperm(hw)[:n]
            kk, qq = f(l, fk, anchor), f(l, fq, anchor)
            p = qq.shape[0] // 2
            nce = nce + 0.5 * (patch_nce(qq[:p], kk[:p], cfg["nce_t"]) + patch_nce(qq[p:], kk[p:], cfg["nce_t"])) / len(layers)
        (lgan + cfg["lambda_nce"] * nce).backward()
        og.step(); of.step()
        for p in d.parameters():
            p.requires_grad_(True)

    if infer_only:
        iters = warmup = 0
    for _ in range(warmup):
        step()
    # process_time() is the CPU time of all of the process's threads: on a shared, loaded box it
    # is the fairer number next to the Rust bench's cpu_median_s.
    times, cpus = [], []
    for _ in range(iters):
        t0, c0 = time.perf_counter(), time.process_time()
        step()
        times.append(time.perf_counter() - t0); cpus.append(time.process_time() - c0)
    if times:
        med = statistics.median(times)
        print(json.dumps({"bench": "train_iter", "impl": "torch", "torch": torch.__version__, "config": path,
                          "size": s, "threads": torch.get_num_threads(), "median_s": round(med, 4),
                          "min_s": round(min(times), 4), "max_s": round(max(times), 4),
                          "cpu_median_s": round(statistics.median(cpus), 4), "it_per_s": round(1 / med, 3),
                          "g_params": sum(p.numel() for p in g.parameters()),
                          "d_params": sum(p.numel() for p in d.parameters())}))
    with torch.no_grad():
        for side in sorted({256, s}, reverse=True):
            x = torch.rand(1, m["input_nc"], side, side) * 2 - 1
            for _ in range(2):
                g(x)
            ts, cs = [], []
            for _ in range(5):
                t0, c0 = time.perf_counter(), time.process_time()
                g(x)
                ts.append(time.perf_counter() - t0); cs.append(time.process_time() - c0)
            print(json.dumps({"bench": "g_inference", "impl": "torch", "config": path, "side": side,
                              "threads": torch.get_num_threads(), "median_s": round(statistics.median(ts), 4),
                              "cpu_median_s": round(statistics.median(cs), 4)}))


if __name__ == "__main__":
    # Same flags as the Rust bench: [--iters N] [--warmup W] [--threads T] [--infer-only] CONFIG.json...
    args, opts, infer_only = [], {"--iters": 10, "--warmup": 3, "--threads": 2}, False
    it = iter(sys.argv[1:])
    for a in it:
        if a == "--infer-only":
            infer_only = True
        elif a in opts:
            opts[a] = int(next(it))
        else:
            args.append(a)
    torch.manual_seed(0)
    # 2 = the Rust bench's rayon pool on the 2-core box; RAYON_NUM_THREADS=1 there is --threads 1.
    torch.set_num_threads(opts["--threads"])
    for p in args or ["configs/gan/cpu-small.json"]:
        bench(p, iters=opts["--iters"], warmup=opts["--warmup"], infer_only=infer_only)
