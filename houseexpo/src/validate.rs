//! Plan validation: finite numbers, a safe id, ≥ 3 vertices, a bbox that matches the vertices,
//! non-zero area, and no two edges crossing.
//!
//! Two levels of simplicity: [`Plan::validate`] requires a *weakly simple* polygon — edges may
//! touch (a vertex resting on another edge) or fold back along themselves (zero-width wall
//! ends), but no two edges may properly cross. 1,287 of the 33,697 real plans (3.8 %) touch or
//! fold back like this and render fine with the original code, so rejecting them would throw
//! away real data. [`Plan::validate_strict`] additionally demands a strictly simple polygon (no
//! repeated vertex, no fold-back, no touching edges). A crossing that passes exactly through a
//! vertex is reported only by the strict check.
//!
//! Geometry is checked exactly on integer micrometres: every coordinate is snapped to 1 µm
//! (HouseExpo uses a 1 cm grid, so nothing moves), which makes the orientation tests exact in
//! i128 instead of guessing with a floating-point epsilon.

use crate::{Plan, PlanError};

/// Largest accepted |coordinate| in metres (HouseExpo plans span at most ~100 m).
pub const MAX_COORD_M: f64 = 1.0e5;
/// Tolerance between `bbox` and the extent of `verts`, in metres.
pub const BBOX_TOL_M: f64 = 1.0e-6;
const MICROS_PER_M: f64 = 1.0e6;

impl Plan {
    /// Check every rule of the format (weakly simple polygon); `file` names the plan in errors.
    pub fn validate(&self, file: &str) -> Result<(), PlanError> {
        self.validate_level(file, false)
    }

    /// [`Plan::validate`] plus a strictly simple polygon: no repeated vertices, no edge
    /// folding back onto its neighbour, no edges touching.
    pub fn validate_strict(&self, file: &str) -> Result<(), PlanError> {
        self.validate_level(file, true)
    }

    fn validate_level(&self, file: &str, strict: bool) -> Result<(), PlanError> {
        check_id(&self.id, file)?;
        if self.verts.len() < 3 {
            return Err(PlanError::invalid(
                file,
                "verts",
                format!("{} vertices; a polygon needs at least 3", self.verts.len()),
            ));
        }
        for (i, v) in self.verts.iter().enumerate() {
            if !v.iter().all(|c| c.is_finite() && c.abs() <= MAX_COORD_M) {
                return Err(PlanError::invalid(
                    file,
                    "verts",
                    format!(
                        "vertex {i} is [{}, {}]; expected finite numbers within ±{MAX_COORD_M} m",
                        v[0], v[1]
                    ),
                ));
            }
        }
        for (name, boxes) in &self.room_category {
            for (j, b) in boxes.iter().enumerate() {
                if !b.iter().all(|c| c.is_finite()) {
                    return Err(PlanError::invalid(
                        file,
                        "room_category",
                        format!("box {j} of `{name}` is {b:?}; expected finite numbers"),
                    ));
                }
            }
        }
        self.check_bbox(file)?;
        let pts: Vec<[i64; 2]> = self
            .verts
            .iter()
            .map(|v| {
                [
                    (v[0] * MICROS_PER_M).round() as i64,
                    (v[1] * MICROS_PER_M).round() as i64,
                ]
            })
            .collect();
        check_polygon(&pts, strict)
            .map_err(|e| PlanError::invalid(file, "verts", e.describe(&self.verts)))
    }

    fn check_bbox(&self, file: &str) -> Result<(), PlanError> {
        let b = &self.bbox;
        if !b.min.iter().chain(b.max.iter()).all(|c| c.is_finite()) {
            return Err(PlanError::invalid(
                file,
                "bbox",
                format!("{b:?}; expected finite numbers"),
            ));
        }
        let (lo, hi) = extent(&self.verts);
        for axis in 0..2 {
            let name = ["x", "y"][axis];
            if (b.min[axis] - lo[axis]).abs() > BBOX_TOL_M {
                return Err(PlanError::invalid(
                    file,
                    "bbox",
                    format!(
                        "min {name} is {} but the vertices' minimum {name} is {}",
                        b.min[axis], lo[axis]
                    ),
                ));
            }
            if (b.max[axis] - hi[axis]).abs() > BBOX_TOL_M {
                return Err(PlanError::invalid(
                    file,
                    "bbox",
                    format!(
                        "max {name} is {} but the vertices' maximum {name} is {}",
                        b.max[axis], hi[axis]
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// Component-wise (min, max) of a point list.
pub(crate) fn extent(verts: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for v in verts {
        for a in 0..2 {
            lo[a] = lo[a].min(v[a]);
            hi[a] = hi[a].max(v[a]);
        }
    }
    (lo, hi)
}

/// Ids become output file names, so only plain file-name characters are accepted.
fn check_id(id: &str, file: &str) -> Result<(), PlanError> {
    let ok = !id.is_empty()
        && id.len() <= 200
        && !id.starts_with('.')
        && id
            .bytes()
            .all(|c| c.is_ascii_alphanumeric() || c == b'_' || c == b'-' || c == b'.');
    if ok {
        Ok(())
    } else {
        Err(PlanError::invalid(
            file,
            "id",
            format!(
                "{id:?}; expected 1–200 characters of [A-Za-z0-9_.-] not starting with '.' (it names the output files)"
            ),
        ))
    }
}

/// Why a polygon is not simple, by edge index (edge i runs from vertex i to vertex i+1 mod n).
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum PolygonFault {
    RepeatedVertex(usize),
    Spike(usize),
    Touch(usize, usize),
    Crossing(usize, usize),
    ZeroArea,
}

impl PolygonFault {
    fn describe(&self, verts: &[[f64; 2]]) -> String {
        let n = verts.len();
        let v = |i: usize| verts[i % n];
        match *self {
            PolygonFault::RepeatedVertex(i) => format!(
                "vertex {} repeats vertex {i} ({:?}); expected a simple polygon",
                (i + 1) % n,
                v(i)
            ),
            PolygonFault::Spike(i) => format!(
                "edges {i} and {} fold back onto each other at vertex {} ({:?}); expected a simple polygon",
                (i + 1) % n,
                (i + 1) % n,
                v(i + 1)
            ),
            PolygonFault::Touch(a, b) => format!(
                "edge {a} ({:?}→{:?}) touches edge {b} ({:?}→{:?}); expected a strictly simple polygon",
                v(a),
                v(a + 1),
                v(b),
                v(b + 1)
            ),
            PolygonFault::Crossing(a, b) => format!(
                "edge {a} ({:?}→{:?}) crosses edge {b} ({:?}→{:?}); expected a simple polygon",
                v(a),
                v(a + 1),
                v(b),
                v(b + 1)
            ),
            PolygonFault::ZeroArea => "the polygon has zero area".to_string(),
        }
    }
}

fn orient(a: [i64; 2], b: [i64; 2], c: [i64; 2]) -> i128 {
    let (abx, aby) = ((b[0] - a[0]) as i128, (b[1] - a[1]) as i128);
    let (acx, acy) = ((c[0] - a[0]) as i128, (c[1] - a[1]) as i128);
    abx * acy - aby * acx
}

/// `c` lies within the bounding box of `a`–`b` (used once `a, b, c` are known collinear).
fn within(a: [i64; 2], b: [i64; 2], c: [i64; 2]) -> bool {
    c[0] >= a[0].min(b[0])
        && c[0] <= a[0].max(b[0])
        && c[1] >= a[1].min(b[1])
        && c[1] <= a[1].max(b[1])
}

#[derive(Debug, PartialEq, Eq)]
pub(crate) enum Meet {
    Apart,
    /// They share a point that is an endpoint of one of them, or overlap collinearly.
    Touch,
    /// Their interiors cross at a single point.
    Cross,
}

/// How closed segments `p1p2` and `q1q2` meet (exact).
pub(crate) fn segments_meet(p1: [i64; 2], p2: [i64; 2], q1: [i64; 2], q2: [i64; 2]) -> Meet {
    let d1 = orient(q1, q2, p1).signum();
    let d2 = orient(q1, q2, p2).signum();
    let d3 = orient(p1, p2, q1).signum();
    let d4 = orient(p1, p2, q2).signum();
    if d1 * d2 < 0 && d3 * d4 < 0 {
        return Meet::Cross;
    }
    let touch = (d1 == 0 && within(q1, q2, p1))
        || (d2 == 0 && within(q1, q2, p2))
        || (d3 == 0 && within(p1, p2, q1))
        || (d4 == 0 && within(p1, p2, q2));
    if touch { Meet::Touch } else { Meet::Apart }
}

#[cfg(test)]
fn segments_touch(p1: [i64; 2], p2: [i64; 2], q1: [i64; 2], q2: [i64; 2]) -> bool {
    segments_meet(p1, p2, q1, q2) != Meet::Apart
}

/// Simple-polygon test in O(n + pairs sharing a bucket): edges go into a uniform grid of
/// about n buckets and only edges sharing a bucket are compared, each pair once. `strict`:
/// also reject repeated vertices, fold-backs and touching edges (else only crossings).
pub(crate) fn check_polygon(p: &[[i64; 2]], strict: bool) -> Result<(), PolygonFault> {
    let n = p.len();
    let e = |i: usize| (p[i], p[(i + 1) % n]);
    for i in (0..n).filter(|_| strict) {
        let (a, b) = e(i);
        if a == b {
            return Err(PolygonFault::RepeatedVertex(i));
        }
    }
    for i in (0..n).filter(|_| strict) {
        let (a, b) = e(i);
        let c = p[(i + 2) % n];
        let dot = (b[0] - a[0]) as i128 * (c[0] - b[0]) as i128
            + (b[1] - a[1]) as i128 * (c[1] - b[1]) as i128;
        if orient(a, b, c) == 0 && dot < 0 {
            return Err(PolygonFault::Spike(i));
        }
    }
    let twice_area: i128 = (0..n)
        .map(|i| {
            let (a, b) = e(i);
            a[0] as i128 * b[1] as i128 - b[0] as i128 * a[1] as i128
        })
        .sum();
    if twice_area == 0 {
        return Err(PolygonFault::ZeroArea);
    }
    if n <= 3 {
        // Every pair of edges is adjacent: they can only overlap (spike), never cross.
        return Ok(());
    }

    let (mut lo, mut hi) = ([i64::MAX; 2], [i64::MIN; 2]);
    for q in p {
        for a in 0..2 {
            lo[a] = lo[a].min(q[a]);
            hi[a] = hi[a].max(q[a]);
        }
    }
    let side = (n as f64).sqrt().ceil().max(1.0);
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1);
    let cell = ((span as f64 / side).ceil() as i64).max(1);
    let cols = ((hi[0] - lo[0]) / cell + 1) as usize;
    let rows = ((hi[1] - lo[1]) / cell + 1) as usize;
    let cell_of = |x: i64, y: i64| (((x - lo[0]) / cell) as usize, ((y - lo[1]) / cell) as usize);
    let bounds = |i: usize| {
        let (a, b) = e(i);
        (
            [a[0].min(b[0]), a[1].min(b[1])],
            [a[0].max(b[0]), a[1].max(b[1])],
        )
    };

    // Bucket lists in CSR form: count, prefix-sum, fill.
    let mut start = vec![0usize; cols * rows + 1];
    for i in 0..n {
        let (bl, bh) = bounds(i);
        let (c0, r0) = cell_of(bl[0], bl[1]);
        let (c1, r1) = cell_of(bh[0], bh[1]);
        for r in r0..=r1 {
            for c in c0..=c1 {
                start[r * cols + c + 1] += 1;
            }
        }
    }
    for k in 1..start.len() {
        start[k] += start[k - 1];
    }
    let mut fill = start.clone();
    let mut items = vec![0usize; start[cols * rows]];
    for i in 0..n {
        let (bl, bh) = bounds(i);
        let (c0, r0) = cell_of(bl[0], bl[1]);
        let (c1, r1) = cell_of(bh[0], bh[1]);
        for r in r0..=r1 {
            for c in c0..=c1 {
                items[fill[r * cols + c]] = i;
                fill[r * cols + c] += 1;
            }
        }
    }

    for r in 0..rows {
        for c in 0..cols {
            let bucket = &items[start[r * cols + c]..start[r * cols + c + 1]];
            for (k, &i) in bucket.iter().enumerate() {
                let (il, ih) = bounds(i);
                for &j in &bucket[k + 1..] {
                    let (a, b) = (i.min(j), i.max(j));
                    if b == a + 1 || (a == 0 && b == n - 1) {
                        continue; // neighbours: only their shared vertex, checked above
                    }
                    let (jl, jh) = bounds(j);
                    let ol = [il[0].max(jl[0]), il[1].max(jl[1])];
                    let oh = [ih[0].min(jh[0]), ih[1].min(jh[1])];
                    if ol[0] > oh[0] || ol[1] > oh[1] {
                        continue;
                    }
                    // Test each pair only in the bucket holding its overlap's low corner.
                    if cell_of(ol[0], ol[1]) != (c, r) {
                        continue;
                    }
                    let (p1, p2) = e(a);
                    let (q1, q2) = e(b);
                    match segments_meet(p1, p2, q1, q2) {
                        Meet::Cross => return Err(PolygonFault::Crossing(a, b)),
                        Meet::Touch if strict => return Err(PolygonFault::Touch(a, b)),
                        _ => {}
                    }
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(p: &[[i64; 2]]) -> bool {
        let n = p.len();
        for a in 0..n {
            for b in a + 1..n {
                if b == a + 1 || (a == 0 && b == n - 1) {
                    continue;
                }
                if segments_touch(p[a], p[(a + 1) % n], p[b], p[(b + 1) % n]) {
                    return false;
                }
            }
        }
        true
    }

    #[test]
    fn square_is_simple_and_bowtie_is_not() {
        let sq = [[0, 0], [0, 10], [10, 10], [10, 0]];
        assert_eq!(check_polygon(&sq, true), Ok(()));
        let bowtie = [[0, 0], [10, 10], [10, 0], [0, 6]];
        assert_eq!(
            check_polygon(&bowtie, true),
            Err(PolygonFault::Crossing(0, 2))
        );
        assert_eq!(
            check_polygon(&bowtie, false),
            Err(PolygonFault::Crossing(0, 2))
        );
    }

    #[test]
    fn touching_vertex_and_spike_and_repeat_are_faults() {
        // A collinear extra vertex is fine; vertex 5 resting on edge 1 (the top) is not.
        let collinear = [[0, 0], [0, 10], [10, 10], [10, 0], [5, 0]];
        assert_eq!(check_polygon(&collinear, true), Ok(()));
        let touch = [[0, 0], [0, 10], [10, 10], [10, 0], [6, 0], [5, 10], [4, 0]];
        assert_eq!(check_polygon(&touch, true), Err(PolygonFault::Touch(1, 4)));
        let pinch = [[0, 0], [0, 10], [5, 5], [10, 10], [10, 0], [5, 5]];
        assert!(matches!(
            check_polygon(&pinch, true),
            Err(PolygonFault::Touch(_, _))
        ));
        // A zero-width wall end: up to (5, 8) and back down the same line.
        let spike = [
            [0, 0],
            [0, 10],
            [10, 10],
            [10, 0],
            [5, 0],
            [5, 8],
            [5, 3],
            [4, 0],
        ];
        assert_eq!(check_polygon(&spike, true), Err(PolygonFault::Spike(4)));
        let rep = [[0, 0], [0, 10], [0, 10], [10, 0]];
        assert_eq!(
            check_polygon(&rep, true),
            Err(PolygonFault::RepeatedVertex(1))
        );
        // The weak level (what HouseExpo needs) accepts touching, fold-backs and repeats.
        for p in [&touch[..], &pinch, &spike, &rep] {
            assert_eq!(check_polygon(p, false), Ok(()), "{p:?}");
        }
        let flat = [[0, 0], [5, 0], [10, 0]];
        assert_eq!(check_polygon(&flat, true), Err(PolygonFault::Spike(1)));
        assert_eq!(check_polygon(&flat, false), Err(PolygonFault::ZeroArea));
        let symmetric_bowtie = [[0, 0], [10, 10], [10, 0], [0, 10]];
        assert_eq!(
            check_polygon(&symmetric_bowtie, false),
            Err(PolygonFault::ZeroArea)
        );
    }

    #[test]
    fn bucketed_check_agrees_with_brute_force_on_random_polygons() {
        // Deterministic LCG; star-shaped polygons with jitter are sometimes simple, sometimes not.
        let mut s: u64 = 0x9e3779b97f4a7c15;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 33) as i64
        };
        let (mut simple, mut not) = (0, 0);
        for _ in 0..300 {
            let n = 4 + (next() % 40) as usize;
            let mut p: Vec<[i64; 2]> = (0..n)
                .map(|k| {
                    let t = k as f64 / n as f64 * std::f64::consts::TAU;
                    let r = 100.0 + (next() % 400) as f64;
                    [
                        (r * t.cos()) as i64 + next() % 150,
                        (r * t.sin()) as i64 + next() % 150,
                    ]
                })
                .collect();
            p.dedup();
            if p.len() < 4 || p.first() == p.last() {
                continue;
            }
            let fast = check_polygon(&p, true);
            if matches!(
                fast,
                Err(PolygonFault::Spike(_)) | Err(PolygonFault::ZeroArea)
            ) {
                continue;
            }
            assert_eq!(fast.is_ok(), brute(&p), "{p:?}");
            if fast.is_ok() { simple += 1 } else { not += 1 }
        }
        assert!(simple > 20 && not > 20, "simple {simple}, not {not}");
    }
}
