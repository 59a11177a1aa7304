use super::*;

/// Seeded uniform numbers in [0, 1) (a 64-bit LCG's high bits).
fn uniform(mut seed: u64) -> impl FnMut() -> f32 {
    move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 40) as f32 / (1u64 << 24) as f32
    }
}

#[test]
fn matches_brute_force_or_defers() {
    let mut rnd = uniform(7);
    // Two planes and a cluster, like a voxelised room corner.
    let mut pts = Vec::new();
    for _ in 0..2000 {
        let (u, v) = (rnd() * 4.0, rnd() * 3.0);
        pts.push([u, v, 0.0]);
        pts.push([u, 0.0, v]);
    }
    for _ in 0..200 {
        pts.push([2.0 + rnd() * 0.3, 1.0 + rnd() * 0.3, 1.0 + rnd() * 0.3]);
    }
    let g = NnGrid::new(&pts, 0.3).unwrap();
    let (mut found, mut unknown) = (0, 0);
    for _ in 0..3000 {
        let q = [rnd() * 5.0 - 0.5, rnd() * 4.0 - 0.5, rnd() * 1.0 - 0.3];
        for max_d in [0.05f32, 0.5, 2.0] {
            let max_d2 = max_d * max_d;
            let (bd, _) = pts
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    let d = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
                    (d, i)
                })
                .fold((f32::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a });
            match g.nearest_within(&q, max_d2) {
                Lookup::Found(i, d) => {
                    found += 1;
                    assert!(d <= max_d2);
                    assert_eq!(d, bd, "query {q:?}: grid {i} at {d}, brute force {bd}");
                }
                Lookup::None => assert!(bd > max_d2, "query {q:?}: missed a point at {bd}"),
                Lookup::Unknown => unknown += 1,
            }
        }
    }
    assert!(
        found > 1000 && unknown < 3000,
        "{found} found, {unknown} deferred"
    );
}

#[test]
fn self_knn_equals_per_query_knn_and_brute_force() {
    let mut rnd = uniform(11);
    // Two voxelised walls, a sparse line (the tree must answer there) and duplicates
    // (exact distance ties).
    let mut pts = Vec::new();
    for i in 0..40 {
        for j in 0..12 {
            let (u, v) = (i as f32 * 0.25, j as f32 * 0.25);
            pts.push([u + 0.02 * rnd(), v, 0.03 * rnd()]);
            pts.push([u, 0.03 * rnd(), v + 0.02 * rnd()]);
        }
    }
    for i in 0..30 {
        pts.push([i as f32 * 1.7, 5.0, 2.0]);
    }
    pts.extend_from_within(0..20);
    let g = NnGrid::new(&pts, 0.7).unwrap();
    for k in [1, 10, 20] {
        let lists = g.self_knn(k, |i, nn| (i, nn.map(|n| n.to_vec())));
        let mut top = TopK::new(k);
        let mut proven = 0;
        for (i, (idx, list)) in lists.iter().enumerate() {
            assert_eq!(*idx, i, "results come back in input order");
            let per_query = g.knn(&pts[i], &mut top).then(|| top.indices().to_vec());
            assert_eq!(list, &per_query, "k {k}, point {i}: batched vs per-query");
            if let Some(list) = list {
                proven += 1;
                let mut d: Vec<f32> = pts
                    .iter()
                    .map(|p| {
                        (p[0] - pts[i][0]).powi(2)
                            + (p[1] - pts[i][1]).powi(2)
                            + (p[2] - pts[i][2]).powi(2)
                    })
                    .collect();
                let kth = list.last().map(|&j| d[j as usize]).unwrap();
                d.sort_by(f32::total_cmp);
                assert_eq!(kth, d[k - 1], "k {k}, point {i}: k-th distance");
            }
        }
        // Each point is its own nearest; with more, the sparse line needs the tree.
        let sparse_left = if k == 1 { 0 } else { 30 };
        assert!(
            proven > pts.len() / 2 && proven <= pts.len() - sparse_left,
            "k {k}: {proven} proven"
        );
    }
}

#[test]
fn far_points_disable_the_grid() {
    assert!(NnGrid::new(&[[0.0, 0.0, 0.0], [1e9, 0.0, 0.0]], 0.5).is_none());
    assert!(NnGrid::new(&[[0.0, 0.0, 0.0]], 0.0).is_none());
}
