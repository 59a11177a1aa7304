#!/usr/bin/env python3
"""Side-by-side benchmark of the Rust 3-D front end (slam::lidar3d) against small_gicp and
kiss-icp (PyPI), on the real data in ../shared/data/real/lidar3d/.

    python3 scripts/gicp_compare.py [--venv DIR] [--json OUT.json]

1. small_gicp pair (source.ply / target.ply + T_target_source.txt): small_gicp.align() with its
   defaults (voxel 0.25 m, 10-NN covariances, 1 m correspondences, 20 LM iterations, 0.1° / 1 mm)
   on ONE thread, median of 15 runs, against our GICP with the same settings on one thread.
2. The 4 KITTI frames: kiss-icp (default config, no deskew) frame-to-frame motion against our
   DLO odometry and plain scan-to-scan GICP.
3. Per-scan DLO odometry time on full-resolution synthetic VLP-16 sweeps: the 12 × 10 m flat
   (~2,300 points per scan) and the 48 × 36 m hall (~7,500, the issue's size).
4. small_gicp doing the same per-scan work on the same hall sweeps (crop, voxel + 10-NN
   covariances + k-d tree, S2S from the constant-velocity guess, S2M against the keyframe
   submap, DLO's convergence settings, one thread), against our odometry's CPU time per scan.

The peers are installed into a private virtual environment (default /tmp/ganslam-gicp-venv);
the product never depends on them. Timings are wall-clock on this machine; both sides run in
the same invocation, so the ratio is what to read.
"""
import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT.parent / "shared" / "data" / "real" / "lidar3d"
PEERS = ["numpy", "small_gicp==1.0.1", "kiss-icp==1.3.0"]


def ensure_venv(venv: Path) -> Path:
    py = venv / "bin" / "python"
    if not py.exists():
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    subprocess.run([str(py), "-m", "pip", "install", "-q", *PEERS], check=True)
    return py


PEER_CODE = r'''
import json, sys, time
import numpy as np
import small_gicp
from pathlib import Path
data = Path(sys.argv[1])

def read_ply_xyz(p):
    b = p.read_bytes()
    head, body = b.split(b"end_header\n", 1)
    props = [l.split()[-1] for l in head.decode().splitlines() if l.startswith("property")]
    assert b"binary_little_endian" in head and all(l.split()[1] == "float" for l in head.decode().splitlines() if l.startswith("property"))
    a = np.frombuffer(body, dtype="<f4").reshape(-1, len(props))
    return a[:, [props.index("x"), props.index("y"), props.index("z")]].astype(np.float64)

out = {}
d = data / "small_gicp"
src, tgt = read_ply_xyz(d / "source.ply"), read_ply_xyz(d / "target.ply")
ref = np.loadtxt(d / "T_target_source.txt")
times = []
for _ in range(15):
    t0 = time.perf_counter()
    r = small_gicp.align(tgt, src, downsampling_resolution=0.25, max_correspondence_distance=1.0, num_threads=1)
    times.append((time.perf_counter() - t0) * 1e3)
E = np.linalg.inv(r.T_target_source) @ ref
out["small_gicp"] = dict(total_ms=float(np.median(times)), iterations=int(r.iterations),
    trans_err_m=float(np.linalg.norm(E[:3, 3])),
    rot_err_rad=float(np.arccos(np.clip((np.trace(E[:3, :3]) - 1) / 2, -1, 1))),
    T=r.T_target_source.tolist())

from kiss_icp.config import KISSConfig
from kiss_icp.kiss_icp import KissICP
cfg = KISSConfig()
cfg.data.deskew = False
cfg.data.max_range = 100.0
cfg.data.min_range = 0.0
cfg.mapping.voxel_size = cfg.data.max_range / 100.0
odo = KissICP(cfg)
poses, kt = [], []
for i in range(4):
    pts = np.fromfile(data / "kitti_patchwork" / f"{i:06d}.bin", dtype="<f4").reshape(-1, 4)[:, :3].astype(np.float64)
    t0 = time.perf_counter()
    odo.register_frame(pts, np.zeros(0))
    kt.append((time.perf_counter() - t0) * 1e3)
    poses.append(odo.last_pose.copy())
rel = []
for a, b in zip(poses, poses[1:]):
    D = np.linalg.inv(a) @ b
    rel.append([float(D[0, 3]), float(D[1, 3]), float(D[2, 3]), float(np.arctan2(D[1, 0], D[0, 0]))])
out["kiss_icp"] = dict(rel=rel, ms=kt)
print("PEERS " + json.dumps(out))
'''


HALL_CODE = r'''
# small_gicp doing our per-scan DLO work on the same hall sweeps, one thread, DLO's settings:
# crop cube 1 m, voxel 0.25 m + 10-NN covariances + k-d tree (preprocess_points), S2S GICP
# against the previous scan from the constant-velocity guess (1 m, 32 iterations, 2e-3 rad /
# 0.01 m), S2M GICP from that guess against the keyframe submap (0.5 m). Keyframes are the
# scans where our odometry made one (keyframes.txt); the submap is rebuilt after each (0.5 m
# voxels, 20-NN covariances), timed apart, as our submap stage is. Thread CPU time.
import json, sys, time
import numpy as np
import small_gicp
from pathlib import Path
d = Path(sys.argv[1])
files = sorted(d.glob("*.bin"))
keys = {int(l) for l in (d / "keyframes.txt").read_text().split()}
truth = [np.vstack([np.array(l.split(), float).reshape(3, 4), [0, 0, 0, 1]])
         for l in (d / "truth.txt").read_text().splitlines()]
eps = dict(num_threads=1, max_iterations=32, rotation_epsilon=2e-3, translation_epsilon=0.01)
prev = prev_tree = submap = submap_tree = None
kf_world = []
pose, delta = np.eye(4), np.eye(4)
ms, crop_ms, pre_ms, s2s_ms, s2m_ms, sub_ms, s2s_it, s2m_it, npts, se = ([] for _ in range(10))
for i, f in enumerate(files):
    raw = np.fromfile(f, dtype="<f4").reshape(-1, 4)[:, :3].astype(np.float64)
    t0 = time.thread_time()
    raw = raw[np.isfinite(raw).all(axis=1)]
    pts = raw[~(np.abs(raw) <= 1.0).all(axis=1)]
    t1 = time.thread_time()
    cloud, tree = small_gicp.preprocess_points(pts, downsampling_resolution=0.25, num_neighbors=10, num_threads=1)
    t2 = time.thread_time()
    if prev is not None:
        r = small_gicp.align(prev, cloud, prev_tree, init_T_target_source=delta,
                             max_correspondence_distance=1.0, **eps)
        s2s_it.append(r.iterations)
        guess = pose @ r.T_target_source
        t3 = time.thread_time()
        r = small_gicp.align(submap, cloud, submap_tree, init_T_target_source=guess,
                             max_correspondence_distance=0.5, **eps)
        s2m_it.append(r.iterations)
        new = r.T_target_source
        t4 = time.thread_time()
        delta, pose = np.linalg.inv(pose) @ new, new
        ms.append((t4 - t0) * 1e3); crop_ms.append((t1 - t0) * 1e3); pre_ms.append((t2 - t1) * 1e3)
        s2s_ms.append((t3 - t2) * 1e3); s2m_ms.append((t4 - t3) * 1e3)
        npts.append(cloud.size())
    prev, prev_tree = cloud, tree
    se.append(np.sum((pose[:3, 3] - truth[i][:3, 3]) ** 2))
    if i in keys:
        t5 = time.thread_time()
        kf_world.append(small_gicp.voxelgrid_sampling(pts, 0.5, num_threads=1).points()[:, :3] @ pose[:3, :3].T + pose[:3, 3])
        submap, submap_tree = small_gicp.preprocess_points(np.vstack(kf_world), downsampling_resolution=0.5, num_neighbors=20, num_threads=1)
        sub_ms.append((time.thread_time() - t5) * 1e3)
med = lambda v: float(np.median(v)) if v else float("nan")
print("HALL " + json.dumps(dict(scans=len(files), points_median=med(npts), cpu_ms_median=med(ms),
    cpu_ms_mean=float(np.mean(ms)), crop_ms=med(crop_ms), preprocess_ms=med(pre_ms), s2s_ms=med(s2s_ms),
    s2m_ms=med(s2m_ms), s2s_iterations_mean=float(np.mean(s2s_it)), s2m_iterations_mean=float(np.mean(s2m_it)),
    submap_rebuilds=len(sub_ms), submap_ms_mean=float(np.mean(sub_ms)) if sub_ms else 0.0,
    ate_m=float(np.sqrt(np.mean(se))))))
'''


def run_rust() -> dict:
    cmd = ["cargo", "test", "--release", "-p", "slam", "--test", "lidar3d_bench", "--",
           "--ignored", "--nocapture", "--test-threads", "1", "bench_"]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"cargo bench run failed:\n{p.stdout}\n{p.stderr}")
    res = {}
    for line in p.stdout.splitlines():
        m = re.search(r"BENCH (\{.*\})", line)
        if m:
            j = json.loads(m.group(1))
            res[j["name"]] = j
    return res


def run_hall(py: Path) -> dict:
    """Dumps the hall sweeps with our keyframes and the true poses, then runs HALL_CODE on them."""
    import tempfile
    with tempfile.TemporaryDirectory(prefix="ganslam-hall-") as d:
        cmd = ["cargo", "test", "--release", "-p", "slam", "--test", "lidar3d_bench", "--",
               "--ignored", "--nocapture", "--test-threads", "1", "dump_hall_sweeps"]
        p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True,
                           env={**os.environ, "GANSLAM_HALL_DUMP": d})
        if p.returncode != 0:
            sys.exit(f"dumping the hall sweeps failed:\n{p.stdout}\n{p.stderr}")
        p = subprocess.run([str(py), "-c", HALL_CODE, d], capture_output=True, text=True, check=True)
        return json.loads(p.stdout.split("HALL ", 1)[1])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--venv", default=os.environ.get("GICP_VENV", "/tmp/ganslam-gicp-venv"))
    ap.add_argument("--json", help="write all numbers here")
    a = ap.parse_args()
    if not (DATA / "small_gicp").is_dir():
        sys.exit(f"missing {DATA}/small_gicp: nothing to compare")
    venv = Path(a.venv)
    if Path(sys.prefix).resolve() == venv.resolve():
        py = venv / "bin" / "python"  # re-run below: the peers are installed already
    else:
        py = ensure_venv(venv)
        try:
            import numpy  # noqa: F401  (the report below needs it)
        except ImportError:
            # The system Python may lack numpy: run the whole script in the peers' venv instead.
            os.execv(str(py), [str(py), str(Path(__file__).resolve()), *sys.argv[1:]])
    rust = run_rust()  # builds first, so the peers' timing does not overlap our compile
    p = subprocess.run([str(py), "-c", PEER_CODE, str(DATA)], capture_output=True, text=True, check=True)
    peers = json.loads(p.stdout.split("PEERS ", 1)[1])
    sg, ours = peers["small_gicp"], rust["small_gicp_pair"]
    print("== small_gicp pair (one thread, median of 15) ==")
    print(f"{'':12} {'total ms':>9} {'iters':>5} {'trans err m':>12} {'rot err rad':>12}")
    print(f"{'small_gicp':12} {sg['total_ms']:9.2f} {sg['iterations']:5d} {sg['trans_err_m']:12.6f} {sg['rot_err_rad']:12.6f}")
    print(f"{'ganslam':12} {ours['total_ms']:9.2f} {ours['iterations']:5d} {ours['trans_err_m']:12.6f} {ours['rot_err_rad']:12.6f}")
    print(f"speed-up {sg['total_ms'] / ours['total_ms']:.2f}x; our preprocess {ours['preprocess_ms']:.2f} ms + register {ours['register_ms']:.2f} ms")
    import numpy as np
    # Ours is printed row-major (see lidar3d_bench.rs).
    Ts, To = np.array(sg["T"]), np.array(ours["T"]).reshape(4, 4)
    if True:
        D = np.linalg.inv(Ts) @ To
        print(f"ganslam vs small_gicp solution: {np.linalg.norm(D[:3, 3]) * 1e3:.4f} mm, "
              f"{np.degrees(np.arccos(np.clip((np.trace(D[:3, :3]) - 1) / 2, -1, 1))):.5f} deg")
    k = rust["kitti_frames"]
    print("\n== KITTI frames: frame-to-frame motion (x, y, z m; yaw rad) ==")
    for i, (kr, dr, sr) in enumerate(zip(peers["kiss_icp"]["rel"], k["dlo_rel"], k["s2s_rel"])):
        dd = np.linalg.norm(np.array(kr[:3]) - np.array(dr[:3]))
        ds = np.linalg.norm(np.array(kr[:3]) - np.array(sr[:3]))
        print(f"{i}->{i + 1} kiss-icp {np.round(kr, 4).tolist()}  dlo {np.round(dr, 4).tolist()} (|Δ| {dd * 100:.2f} cm)"
              f"  s2s {np.round(sr, 4).tolist()} (|Δ| {ds * 100:.2f} cm)")
    print(f"kiss-icp ms/frame {np.round(peers['kiss_icp']['ms'], 1).tolist()}, ganslam DLO ms/frame (1 thread) {k['dlo_ms']}")
    print("\n== synthetic VLP-16 DLO odometry (one thread) ==")
    stages = ["filters", "covariances", "S2S", "submap", "S2M", "keyframes"]
    for name in ["vlp16_odometry", "vlp16_odometry_large"]:
        v = rust.get(name)
        if v is None:
            print(f"{name}: missing from the Rust output")
            continue
        split = ", ".join(f"{s} {t:.2f}" for s, t in zip(stages, v["stage_ms_mean"]))
        print(f"{name}: {v['filtered_points_median']:.0f} pts, median {v['cpu_ms_median']:.2f} CPU ms/scan "
              f"({v['ms_median']:.2f} wall), ATE {v['ate_m'] * 100:.2f} cm, {v['keyframes']} keyframes; "
              f"stage wall ms: {split}")
        print(json.dumps(v))
    hall = run_hall(py)
    ours = rust.get("vlp16_odometry_large")
    print("\n== the same per-scan work on the hall sweeps: small_gicp vs ganslam (one thread, CPU ms) ==")
    print(f"small_gicp: median {hall['cpu_ms_median']:.2f} ms/scan ({hall['crop_ms']:.2f} of it the crop in numpy), "
          f"preprocess {hall['preprocess_ms']:.2f}, S2S {hall['s2s_ms']:.2f}, S2M {hall['s2m_ms']:.2f}; "
          f"ATE {hall['ate_m'] * 100:.2f} cm; {hall['points_median']:.0f} pts")
    if ours is not None:
        rest = hall["cpu_ms_median"] - hall["crop_ms"]
        print(f"ganslam:    median {ours['cpu_ms_median']:.2f} ms/scan, ATE {ours['ate_m'] * 100:.2f} cm; "
              f"{hall['cpu_ms_median'] / ours['cpu_ms_median']:.2f}x faster ({rest / ours['cpu_ms_median']:.2f}x "
              f"without small_gicp's numpy crop)")
    print(json.dumps(hall))
    if a.json:
        Path(a.json).write_text(json.dumps({"rust": rust, "peers": peers, "hall_small_gicp": hall}, indent=1))


if __name__ == "__main__":
    main()
