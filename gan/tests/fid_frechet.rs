//! Fréchet distance: self-distance, closed-form Gaussians, and scipy's `sqrtm` route.
use gan::eval::frechet::{
    FeatureStats, frechet_distance, sqrt_psd, trace_sqrt_product, trace_sqrt_product_low_rank,
};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

fn fixture() -> Value {
    let p = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/inception/frechet_scipy.json"
    );
    let text = std::fs::read_to_string(p).expect("fixture present");
    serde_json::from_str(&text).expect("fixture parses")
}

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn mat_of(v: &Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = v.as_array().expect("rows").iter().map(vec_of).collect();
    DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

fn rows_f32(v: &Value) -> Vec<Vec<f32>> {
    v.as_array()
        .expect("rows")
        .iter()
        .map(|r| vec_of(r).into_iter().map(|x| x as f32).collect())
        .collect()
}

fn random_rows(rng: &mut ChaCha8Rng, n: usize, d: usize, shift: f32) -> Vec<Vec<f32>> {
    (0..n)
        .map(|_| {
            (0..d)
                .map(|j| rng.random_range(-1.0f32..1.0) * (1.0 + j as f32 * 0.1) + shift)
                .collect()
        })
        .collect()
}

#[test]
fn distance_of_a_set_with_itself_is_zero() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    // Full rank and rank deficient (n < d, as FID with few samples).
    for (n, d) in [(80, 12), (10, 32)] {
        let rows = random_rows(&mut rng, n, d, 0.0);
        let s = FeatureStats::from_rows(&rows).unwrap();
        let dist = frechet_distance(&s, &s).unwrap();
        let scale = s.cov.trace();
        assert!(
            dist.abs() < 1e-9 * scale,
            "n={n} d={d}: {dist} (trace {scale})"
        );
    }
    // A different set is not at distance 0.
    let a = FeatureStats::from_rows(&random_rows(&mut rng, 80, 12, 0.0)).unwrap();
    let b = FeatureStats::from_rows(&random_rows(&mut rng, 80, 12, 0.5)).unwrap();
    assert!(frechet_distance(&a, &b).unwrap() > 1.0);
}

#[test]
fn diagonal_gaussians_match_the_closed_form() {
    let mu1 = DVector::from_vec(vec![0.5, -1.0, 2.0, 0.0, 3.0]);
    let mu2 = DVector::from_vec(vec![0.0, 1.0, 2.5, -1.0, 3.0]);
    let v1 = [1.0, 4.0, 0.25, 2.0, 9.0];
    let v2 = [2.0, 1.0, 0.25, 0.5, 0.0]; // a zero variance too
    let s1 = FeatureStats::from_moments(
        mu1.clone(),
        DMatrix::from_diagonal(&DVector::from_row_slice(&v1)),
        100,
    );
    let s2 = FeatureStats::from_moments(
        mu2.clone(),
        DMatrix::from_diagonal(&DVector::from_row_slice(&v2)),
        100,
    );
    let expected: f64 = (&mu1 - &mu2).norm_squared()
        + v1.iter()
            .zip(&v2)
            .map(|(a, b)| a + b - 2.0 * (a * b).sqrt())
            .sum::<f64>();
    let got = frechet_distance(&s1, &s2).unwrap();
    assert!(
        (got - expected).abs() < 1e-10 * expected,
        "{got} vs {expected}"
    );
    // Rotating both Gaussians by the same orthogonal matrix changes nothing.
    let q = nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.1).into_inner();
    let mut r = DMatrix::<f64>::identity(5, 5);
    r.view_mut((1, 1), (3, 3)).copy_from(&q);
    let rot = |s: &FeatureStats| {
        FeatureStats::from_moments(&r * &s.mean, &r * &s.cov * r.transpose(), s.n)
    };
    let got_rot = frechet_distance(&rot(&s1), &rot(&s2)).unwrap();
    assert!(
        (got_rot - expected).abs() < 1e-9 * expected,
        "{got_rot} vs {expected}"
    );
}

#[test]
fn matrix_square_root_squares_back() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let a = DMatrix::from_fn(6, 6, |_, _| rng.random_range(-1.0..1.0));
    let spd = &a * a.transpose();
    let r = sqrt_psd(&spd);
    assert!((&r * &r - &spd).abs().max() < 1e-10);
    // Tr sqrt(S·S) = Tr S for PSD S.
    assert!((trace_sqrt_product(&spd, &spd) - spd.trace()).abs() < 1e-10);
}

#[test]
fn matches_scipy_sqrtm_route() {
    let fx = fixture();
    let mut checked = 0;
    for case in fx["cov_cases"].as_array().unwrap() {
        let s1 = FeatureStats::from_moments(
            DVector::from_vec(vec_of(&case["mu1"])),
            mat_of(&case["sigma1"]),
            0,
        );
        let s2 = FeatureStats::from_moments(
            DVector::from_vec(vec_of(&case["mu2"])),
            mat_of(&case["sigma2"]),
            0,
        );
        let want = case["distance"].as_f64().unwrap();
        let got = frechet_distance(&s1, &s2).unwrap();
        assert!(
            ((got - want) / want).abs() < 1e-6,
            "{}: {got} vs scipy {want}",
            case["name"]
        );
        checked += 1;
    }
    for case in fx["feature_cases"].as_array().unwrap() {
        let a = FeatureStats::from_rows(&rows_f32(&case["features_a"])).unwrap();
        let b = FeatureStats::from_rows(&rows_f32(&case["features_b"])).unwrap();
        // numpy.mean / numpy.cov(rowvar=False), unbiased.
        let mean = DVector::from_vec(vec_of(&case["mean_a"]));
        assert!((&a.mean - mean).abs().max() < 1e-12);
        assert!((&a.cov - mat_of(&case["cov_a"])).abs().max() < 1e-12);
        let want = case["distance"].as_f64().unwrap();
        let got = frechet_distance(&a, &b).unwrap();
        assert!(
            ((got - want) / want).abs() < 1e-6,
            "{}: {got} vs scipy {want}",
            case["name"]
        );
        checked += 1;
    }
    assert_eq!(checked, 3);
}

#[test]
fn bad_features_are_errors() {
    assert!(FeatureStats::from_rows(&[vec![1.0f32, 2.0]]).is_err());
    let err = FeatureStats::from_rows(&[vec![1.0f32, 2.0], vec![1.0]]).unwrap_err();
    assert!(err.to_string().contains("vector 1"), "{err}");
    assert!(FeatureStats::from_rows(&[vec![1.0f32, f32::NAN], vec![1.0, 2.0]]).is_err());
    let a = FeatureStats::from_rows(&[vec![1.0f32, 2.0], vec![0.0, 1.0]]).unwrap();
    let b = FeatureStats::from_rows(&[vec![1.0f32, 2.0, 3.0], vec![0.0, 1.0, 0.0]]).unwrap();
    assert!(frechet_distance(&a, &b).is_err());
}

#[test]
fn sample_space_route_equals_the_covariance_route() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    // Fewer samples than dimensions (the FID case), unequal set sizes, either order.
    for (n1, n2, d) in [(7, 12, 20), (15, 5, 20), (30, 30, 8)] {
        let a = FeatureStats::from_rows(&random_rows(&mut rng, n1, d, 0.0)).unwrap();
        let b = FeatureStats::from_rows(&random_rows(&mut rng, n2, d, 0.3)).unwrap();
        let full = trace_sqrt_product(&a.cov, &b.cov);
        let low =
            trace_sqrt_product_low_rank(a.centered.as_ref().unwrap(), b.centered.as_ref().unwrap());
        // The d×d route sums √ of rounding-level eigenvalues in the null space (≈1e-8 each
        // here), so the routes agree to ~1e-7, not to machine precision.
        assert!(
            (full - low).abs() < 1e-6 * full,
            "n=({n1},{n2}) d={d}: {full} vs {low}"
        );
        // frechet_distance picks the sample-space route here and agrees with the moments.
        let via_moments = frechet_distance(
            &FeatureStats::from_moments(a.mean.clone(), a.cov.clone(), n1),
            &FeatureStats::from_moments(b.mean.clone(), b.cov.clone(), n2),
        )
        .unwrap();
        let direct = frechet_distance(&a, &b).unwrap();
        assert!((via_moments - direct).abs() < 1e-6 * via_moments.max(1.0));
    }
}
