//! A compact sparse SE(2) pose graph: Levenberg–Marquardt over (x, y, θ) per node, the normal
//! equations kept as 3×3 blocks (one diagonal block per node, one off-diagonal per edge) and
//! solved exactly by an envelope Cholesky under a reverse Cuthill–McKee ordering; optional Huber
//! loss per edge.
//!
//! Edge error (g2o's `EDGE_SE2`): with `Z = i_from_j` measured,
//! `e_t = R_Z^T (R_i^T (t_j − t_i) − t_Z)`, `e_θ = wrap(θ_j − θ_i − θ_Z)`, cost `eᵀ Ω e`.
// 3×3 matrix code reads best with explicit indices.
#![allow(clippy::needless_range_loop)]
use std::path::Path;

use ogm::{Pose2, wrap_angle};

pub type Mat3 = [[f64; 3]; 3];

/// Reading this text format: the shared file error (I/O, or a line that does not parse).
pub type PoseGraphError = crate::FileError;

#[derive(Clone, Debug, PartialEq)]
pub struct Edge {
    pub i: usize,
    pub j: usize,
    /// Measured `i_from_j`.
    pub measurement: Pose2,
    /// Information matrix over (x, y, θ).
    pub information: Mat3,
    /// Huber threshold on the whitened error norm √(eᵀΩe); `None` = plain least squares.
    pub huber: Option<f64>,
}

/// Diagonal information from per-axis weights (Cartographer-style: residual = weight · error).
pub fn diagonal_information(translation_weight: f64, rotation_weight: f64) -> Mat3 {
    let (t, r) = (
        translation_weight * translation_weight,
        rotation_weight * rotation_weight,
    );
    [[t, 0.0, 0.0], [0.0, t, 0.0], [0.0, 0.0, r]]
}

#[derive(Clone, Debug, Default)]
pub struct PoseGraph {
    pub poses: Vec<Pose2>,
    pub fixed: Vec<bool>,
    pub edges: Vec<Edge>,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OptimizeReport {
    pub initial_cost: f64,
    pub final_cost: f64,
    pub iterations: usize,
}

fn mat_vec(m: &Mat3, v: &[f64; 3]) -> [f64; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

fn mat_t_vec(m: &Mat3, v: &[f64; 3]) -> [f64; 3] {
    [
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    ]
}

/// `aᵀ · m · b` for 3×3 matrices.
fn at_m_b(a: &Mat3, m: &Mat3, b: &Mat3) -> Mat3 {
    let mut mb = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            mb[r][c] = (0..3).map(|k| m[r][k] * b[k][c]).sum();
        }
    }
    let mut out = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            out[r][c] = (0..3).map(|k| a[k][r] * mb[k][c]).sum();
        }
    }
    out
}

impl PoseGraph {
    pub fn add_node(&mut self, pose: Pose2, fixed: bool) -> usize {
        self.poses.push(pose);
        self.fixed.push(fixed);
        self.poses.len() - 1
    }

    pub fn add_edge(&mut self, edge: Edge) {
        self.edges.push(edge);
    }

    /// Error and Jacobians (w.r.t. node i and node j) of one edge.
    fn linearize(&self, e: &Edge) -> ([f64; 3], Mat3, Mat3) {
        let (pi, pj, z) = (self.poses[e.i], self.poses[e.j], e.measurement);
        let (si, ci) = pi.yaw.sin_cos();
        let (sz, cz) = z.yaw.sin_cos();
        let (dx, dy) = (pj.x - pi.x, pj.y - pi.y);
        // R_i^T d
        let (lx, ly) = (ci * dx + si * dy, -si * dx + ci * dy);
        let (ux, uy) = (lx - z.x, ly - z.y);
        let err = [
            cz * ux + sz * uy,
            -sz * ux + cz * uy,
            wrap_angle(pj.yaw - pi.yaw - z.yaw),
        ];
        // A = R_Z^T R_i^T = R(−(θ_i + θ_Z))
        let (sa, ca) = (pi.yaw + z.yaw).sin_cos();
        let a = [[ca, sa], [-sa, ca]];
        // d(R_i^T d)/dθ_i = (ly, −lx) … then rotated by R_Z^T.
        let (gx, gy) = (ly, -lx);
        let dth = [cz * gx + sz * gy, -sz * gx + cz * gy];
        let ji = [
            [-a[0][0], -a[0][1], dth[0]],
            [-a[1][0], -a[1][1], dth[1]],
            [0.0, 0.0, -1.0],
        ];
        let jj = [
            [a[0][0], a[0][1], 0.0],
            [a[1][0], a[1][1], 0.0],
            [0.0, 0.0, 1.0],
        ];
        (err, ji, jj)
    }

    fn edge_cost(&self, e: &Edge) -> (f64, f64) {
        let (err, _, _) = self.linearize(e);
        let s: f64 = (0..3)
            .map(|r| err[r] * mat_vec(&e.information, &err)[r])
            .sum::<f64>()
            .max(0.0);
        match e.huber {
            Some(d) if s.sqrt() > d => (2.0 * d * s.sqrt() - d * d, d / s.sqrt()),
            _ => (s, 1.0),
        }
    }

    /// Total (robustified) cost.
    pub fn cost(&self) -> f64 {
        self.edges.iter().map(|e| self.edge_cost(e).0).sum()
    }

    /// Levenberg–Marquardt; stops when the relative cost decrease falls under 1e-9.
    pub fn optimize(&mut self, max_iterations: usize) -> OptimizeReport {
        let n = self.poses.len();
        let initial = self.cost();
        let mut report = OptimizeReport {
            initial_cost: initial,
            final_cost: initial,
            iterations: 0,
        };
        if n == 0 || self.edges.is_empty() {
            return report;
        }
        let mut cost = initial;
        let mut lambda = 1e-4;
        for it in 0..max_iterations {
            report.iterations = it + 1;
            let mut diag = vec![[[0.0; 3]; 3]; n];
            let mut off: Vec<Mat3> = Vec::with_capacity(self.edges.len());
            let mut b = vec![[0.0; 3]; n];
            for e in &self.edges {
                let (err, ji, jj) = self.linearize(e);
                let (_, w) = self.edge_cost(e);
                let mut om = e.information;
                om.iter_mut().flatten().for_each(|v| *v *= w);
                let oe = mat_vec(&om, &err);
                let gi = mat_t_vec(&ji, &oe);
                let gj = mat_t_vec(&jj, &oe);
                let hii = at_m_b(&ji, &om, &ji);
                let hjj = at_m_b(&jj, &om, &jj);
                let hij = at_m_b(&ji, &om, &jj);
                for r in 0..3 {
                    b[e.i][r] += gi[r];
                    b[e.j][r] += gj[r];
                    for c in 0..3 {
                        diag[e.i][r][c] += hii[r][c];
                        diag[e.j][r][c] += hjj[r][c];
                    }
                }
                off.push(hij);
            }
            let mut accepted = false;
            for _ in 0..8 {
                let mut damped = diag.clone();
                for d in damped.iter_mut() {
                    for r in 0..3 {
                        d[r][r] += lambda * d[r][r] + 1e-9;
                    }
                }
                let rhs: Vec<[f64; 3]> = b
                    .iter()
                    .enumerate()
                    .map(|(k, g)| {
                        if self.fixed[k] {
                            [0.0; 3]
                        } else {
                            [-g[0], -g[1], -g[2]]
                        }
                    })
                    .collect();
                let dx = self.solve(&damped, &off, &rhs);
                let saved = self.poses.clone();
                for (k, p) in self.poses.iter_mut().enumerate() {
                    if !self.fixed[k] {
                        *p = Pose2::new(
                            p.x + dx[k][0],
                            p.y + dx[k][1],
                            wrap_angle(p.yaw + dx[k][2]),
                        );
                    }
                }
                let new_cost = self.cost();
                if new_cost.is_finite() && new_cost <= cost {
                    let rel = (cost - new_cost) / cost.max(1e-300);
                    cost = new_cost;
                    lambda = (lambda / 10.0).max(1e-12);
                    accepted = rel > 1e-9;
                    break;
                }
                self.poses = saved;
                lambda *= 10.0;
            }
            if !accepted {
                break;
            }
        }
        report.final_cost = cost;
        report
    }

    /// Solve H x = rhs exactly: free nodes are ordered by reverse Cuthill–McKee and the scalar
    /// system is factored by an envelope (skyline) Cholesky; fixed nodes stay at zero.
    fn solve(&self, diag: &[Mat3], off: &[Mat3], rhs: &[[f64; 3]]) -> Vec<[f64; 3]> {
        let n = diag.len();
        let mut x = vec![[0.0; 3]; n];
        // Node adjacency over free nodes.
        let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
        for e in &self.edges {
            if e.i != e.j && !self.fixed[e.i] && !self.fixed[e.j] {
                adj[e.i].push(e.j);
                adj[e.j].push(e.i);
            }
        }
        for a in adj.iter_mut() {
            a.sort_unstable();
            a.dedup();
        }
        let order = rcm(&adj, &self.fixed);
        let mut pos = vec![usize::MAX; n];
        for (k, &v) in order.iter().enumerate() {
            pos[v] = k;
        }
        let m = order.len() * 3;
        if m == 0 {
            return x;
        }
        // Envelope: first non-zero column of each scalar row (lower triangle).
        let mut first_block: Vec<usize> = (0..order.len()).collect();
        for e in &self.edges {
            let (pi, pj) = (pos[e.i], pos[e.j]);
            if pi == usize::MAX || pj == usize::MAX {
                continue;
            }
            let (lo, hi) = (pi.min(pj), pi.max(pj));
            first_block[hi] = first_block[hi].min(lo);
        }
        let first: Vec<usize> = (0..m).map(|r| first_block[r / 3] * 3).collect();
        let mut start = vec![0usize; m + 1];
        for r in 0..m {
            start[r + 1] = start[r] + (r - first[r] + 1);
        }
        let mut l = vec![0.0f64; start[m]];
        let idx = |r: usize, c: usize| start[r] + (c - first[r]);
        for (v, d) in diag.iter().enumerate() {
            let p = pos[v];
            if p == usize::MAX {
                continue;
            }
            for a in 0..3 {
                for b in 0..=a {
                    l[idx(3 * p + a, 3 * p + b)] += d[a][b];
                }
            }
        }
        for (e, h) in self.edges.iter().zip(off) {
            let (pi, pj) = (pos[e.i], pos[e.j]);
            if pi == usize::MAX || pj == usize::MAX || pi == pj {
                continue;
            }
            // h = H_ij (rows of i, columns of j); store in the lower triangle.
            for a in 0..3 {
                for b in 0..3 {
                    let (r, c, v) = if pi > pj {
                        (3 * pi + a, 3 * pj + b, h[a][b])
                    } else {
                        (3 * pj + b, 3 * pi + a, h[a][b])
                    };
                    l[idx(r, c)] += v;
                }
            }
        }
        // Envelope Cholesky in place.
        for i in 0..m {
            for j in first[i]..=i {
                let k0 = first[i].max(first[j]);
                let (ri, rj) = (idx(i, k0), idx(j, k0));
                let mut s = l[idx(i, j)];
                for k in 0..(j - k0) {
                    s -= l[ri + k] * l[rj + k];
                }
                if j == i {
                    if s.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                        return x; // not positive definite: no step
                    }
                    l[idx(i, i)] = s.sqrt();
                } else {
                    l[idx(i, j)] = s / l[idx(j, j)];
                }
            }
        }
        // Forward then back substitution.
        let mut y = vec![0.0f64; m];
        for (k, &v) in order.iter().enumerate() {
            y[3 * k..3 * k + 3].copy_from_slice(&rhs[v]);
        }
        for i in 0..m {
            let mut s = y[i];
            for c in first[i]..i {
                s -= l[idx(i, c)] * y[c];
            }
            y[i] = s / l[idx(i, i)];
        }
        for i in (0..m).rev() {
            y[i] /= l[idx(i, i)];
            let yi = y[i];
            for c in first[i]..i {
                y[c] -= l[idx(i, c)] * yi;
            }
        }
        for (k, &v) in order.iter().enumerate() {
            x[v] = [y[3 * k], y[3 * k + 1], y[3 * k + 2]];
        }
        x
    }

    /// Read a g2o SE(2) file (`VERTEX_SE2 id x y θ`, `EDGE_SE2 i j dx dy dθ I11 I12 I13 I22 I23
    /// I33`); vertex ids must be 0..n in any order. The first vertex is held fixed.
    pub fn read_g2o(path: &Path) -> Result<PoseGraph, PoseGraphError> {
        let text = std::fs::read_to_string(path).map_err(|source| PoseGraphError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut vertices: Vec<(usize, Pose2)> = Vec::new();
        let mut edges = Vec::new();
        for (k, line) in text.lines().enumerate() {
            let f: Vec<&str> = line.split_whitespace().collect();
            let err = |message: String| PoseGraphError::Line {
                path: path.to_path_buf(),
                line: k + 1,
                message,
            };
            let nums = |from: usize, n: usize| -> Result<Vec<f64>, PoseGraphError> {
                if f.len() < from + n {
                    return Err(err(format!(
                        "{}: expected {} numbers, found {}",
                        f[0],
                        n,
                        f.len().saturating_sub(from)
                    )));
                }
                f[from..from + n]
                    .iter()
                    .map(|s| {
                        s.parse::<f64>()
                            .ok()
                            .filter(|v| v.is_finite())
                            .ok_or_else(|| err(format!("{}: {s:?} is not a number", f[0])))
                    })
                    .collect()
            };
            match f.first().copied() {
                Some("VERTEX_SE2") => {
                    let v = nums(1, 4)?;
                    vertices.push((v[0] as usize, Pose2::new(v[1], v[2], v[3])));
                }
                Some("EDGE_SE2") => {
                    let v = nums(1, 11)?;
                    let (a, b, c, d, e, g) = (v[5], v[6], v[7], v[8], v[9], v[10]);
                    edges.push(Edge {
                        i: v[0] as usize,
                        j: v[1] as usize,
                        measurement: Pose2::new(v[2], v[3], v[4]),
                        information: [[a, b, c], [b, d, e], [c, e, g]],
                        huber: None,
                    });
                }
                _ => {}
            }
        }
        vertices.sort_by_key(|v| v.0);
        let mut g = PoseGraph::default();
        for (k, (id, p)) in vertices.iter().enumerate() {
            if *id != k {
                return Err(PoseGraphError::Line {
                    path: path.to_path_buf(),
                    line: 0,
                    message: format!("vertex ids must be 0..n without gaps; missing {k}"),
                });
            }
            g.add_node(*p, k == 0);
        }
        for e in &edges {
            if e.i >= g.poses.len() || e.j >= g.poses.len() {
                return Err(PoseGraphError::Line {
                    path: path.to_path_buf(),
                    line: 0,
                    message: format!("edge {}–{} names a missing vertex", e.i, e.j),
                });
            }
        }
        g.edges = edges;
        Ok(g)
    }
}

/// Reverse Cuthill–McKee order of the free nodes (each connected component from a
/// minimum-degree node), which keeps the envelope of the pose-graph Hessian narrow.
fn rcm(adj: &[Vec<usize>], fixed: &[bool]) -> Vec<usize> {
    let n = adj.len();
    let mut seen = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut by_degree: Vec<usize> = (0..n).filter(|&v| !fixed[v]).collect();
    by_degree.sort_by_key(|&v| (adj[v].len(), v));
    for &s in &by_degree {
        if seen[s] {
            continue;
        }
        seen[s] = true;
        let mut queue = std::collections::VecDeque::from([s]);
        while let Some(v) = queue.pop_front() {
            order.push(v);
            let mut next: Vec<usize> = adj[v].iter().copied().filter(|&u| !seen[u]).collect();
            next.sort_by_key(|&u| (adj[u].len(), u));
            for u in next {
                seen[u] = true;
                queue.push_back(u);
            }
        }
    }
    order.reverse();
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A square loop of 4×10 nodes, odometry drifting 1° per step, and one loop edge.
    fn drifted_loop(huber: Option<f64>) -> (PoseGraph, Vec<Pose2>) {
        let step = Pose2::new(0.5, 0.0, 0.0);
        let turn = Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let mut truth = vec![Pose2::default()];
        for k in 1..40 {
            let mut p = truth[k - 1].compose(&step);
            if k % 10 == 0 {
                p = p.compose(&turn);
            }
            truth.push(p);
        }
        let mut g = PoseGraph::default();
        let drift = Pose2::new(0.0, 0.0, 1f64.to_radians());
        let mut est = Pose2::default();
        g.add_node(est, true);
        let info = diagonal_information(100.0, 100.0);
        for k in 1..40 {
            let z = truth[k - 1].inverse().compose(&truth[k]);
            est = est.compose(&z.compose(&drift));
            g.add_node(est, false);
            g.add_edge(Edge {
                i: k - 1,
                j: k,
                measurement: z,
                information: info,
                huber: None,
            });
        }
        g.add_edge(Edge {
            i: 39,
            j: 0,
            measurement: truth[39].inverse().compose(&truth[0]),
            information: info,
            huber,
        });
        (g, truth)
    }

    #[test]
    fn loop_edge_removes_drift() {
        let (mut g, truth) = drifted_loop(None);
        let before = (g.poses[39].x - truth[39].x).hypot(g.poses[39].y - truth[39].y);
        assert!(before > 1.0);
        let r = g.optimize(50);
        assert!(r.final_cost < 1e-12 * r.initial_cost.max(1.0), "{r:?}");
        for (p, t) in g.poses.iter().zip(&truth) {
            assert!((p.x - t.x).hypot(p.y - t.y) < 1e-5, "{p:?} vs {t:?}");
        }
    }

    #[test]
    fn huber_limits_a_wrong_loop_edge() {
        let (mut g, truth) = drifted_loop(None);
        // Remove the drift from the chain measurements by re-creating poses; then add a bogus
        // loop edge 3 m off. With Huber it bends the chain far less than without.
        for (k, p) in g.poses.iter_mut().enumerate() {
            *p = truth[k];
        }
        let bogus = Edge {
            i: 20,
            j: 0,
            measurement: truth[20]
                .inverse()
                .compose(&truth[0])
                .compose(&Pose2::new(3.0, 0.0, 0.0)),
            information: diagonal_information(100.0, 100.0),
            huber: None,
        };
        let mut plain = g.clone();
        plain.add_edge(bogus.clone());
        plain.optimize(50);
        let mut robust = g.clone();
        robust.add_edge(Edge {
            huber: Some(1.0),
            ..bogus
        });
        robust.optimize(50);
        let dev = |g: &PoseGraph| (g.poses[20].x - truth[20].x).hypot(g.poses[20].y - truth[20].y);
        assert!(
            dev(&robust) < 0.5 * dev(&plain),
            "{} vs {}",
            dev(&robust),
            dev(&plain)
        );
    }

    #[test]
    fn intel_g2o_if_present() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../shared/data/real/posegraph/input_INTEL.g2o");
        if !p.exists() {
            eprintln!("skipping: {} not found", p.display());
            return;
        }
        let mut g = PoseGraph::read_g2o(&p).unwrap();
        assert_eq!((g.poses.len(), g.edges.len()), (1228, 1483));
        // From its odometry initial guess this graph is hard for Gauss–Newton (large heading
        // errors); LM must still make steady progress: χ² 5.15e6 → < 5 % in 30 iterations.
        let r = g.optimize(30);
        eprintln!("intel g2o: {r:?}");
        assert!(r.final_cost < 0.05 * r.initial_cost, "{r:?}");
    }

    #[test]
    fn g2o_errors_name_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.g2o");
        std::fs::write(&p, "VERTEX_SE2 0 0 0 0\nEDGE_SE2 0 1 0 0\n").unwrap();
        let e = PoseGraph::read_g2o(&p).unwrap_err().to_string();
        assert!(
            e.contains("bad.g2o:2:") && e.contains("expected 11 numbers"),
            "{e}"
        );
    }
}
