//! PatchNCE on a hand-computed example and QS-Attn selection on crafted matrices.
use burn::tensor::{Device, Tensor, TensorData};
use gan::nce::{lowest_entropy_rows, patch_nce_loss, qs_select, row_entropies};

fn t2(v: &[f32], r: usize, c: usize) -> Tensor<2> {
    Tensor::from_data(TensorData::new(v.to_vec(), [r, c]), &Device::flex())
}

#[test]
fn patch_nce_matches_hand_computation() {
    // Two anchors in 2-D: q0 = (0.6, 0.8), q1 = (0, 1); k0 = (1, 0), k1 = (0, 1).
    // Row 0 logits: [q0·k0, −10 (masked diagonal), q0·k1] / τ = [0.6, −10, 0.8] / τ.
    // Row 1 logits: [q1·k1, q1·k0, −10] / τ = [1, 0, −10] / τ.
    let tau = 0.5f64;
    let q = t2(&[0.6, 0.8, 0.0, 1.0], 2, 2);
    let k = t2(&[1.0, 0.0, 0.0, 1.0], 2, 2);
    let l = |pos: f64, others: &[f64]| {
        let z: f64 = (pos / tau).exp() + others.iter().map(|o| (o / tau).exp()).sum::<f64>();
        -((pos / tau).exp() / z).ln()
    };
    let want = 0.5 * (l(0.6, &[-10.0, 0.8]) + l(1.0, &[0.0, -10.0]));
    // = 0.5 * (ln(1 + e^-21.2 + e^0.4) + ln(1 + e^-2 + e^-22)) ≈ 0.5 * (0.913015 + 0.126928)
    assert!((want - 0.519_97).abs() < 1e-4, "reference formula {want}");
    let got = patch_nce_loss(q, k, 1, tau).into_scalar::<f32>() as f64;
    assert!((got - want).abs() < 1e-5, "{got} vs {want}");
}

#[test]
fn patch_nce_negatives_stay_within_each_image() {
    // Batch 2 with one anchor each: the only negative is the masked diagonal, so the loss is
    // ≈ 0 whatever the other image holds (it would not be if negatives crossed images).
    let q = t2(&[1.0, 0.0, 0.0, 1.0], 2, 2);
    let k = t2(&[1.0, 0.0, 0.0, 1.0], 2, 2);
    let got: f32 = patch_nce_loss(q.clone(), k.clone(), 2, 0.07).into_scalar();
    assert!(got < 1e-5, "{got}");
    // As one image of 2 anchors the orthogonal negative does count: ln(1 + e^{-1/τ}) ≈ 6.2e-7
    // for τ = 0.07 … use τ = 1 so it is visible: ln(1 + e^-1 + e^-11).
    let one = patch_nce_loss(q, k, 1, 1.0).into_scalar::<f32>() as f64;
    let want = (1.0 + (-1.0f64).exp() + (-11.0f64).exp()).ln();
    assert!((one - want).abs() < 1e-5, "{one} vs {want}");
}

#[test]
fn qs_picks_lowest_entropy_rows_of_crafted_matrix() {
    // Rows: 0 uniform (max entropy), 1 one-hot-ish (lowest), 2 mildly peaked, 3 strongly peaked.
    let s = [
        0.0, 0.0, 0.0, 0.0, //
        0.0, 30.0, 0.0, 0.0, //
        1.0, 0.0, 0.0, 0.0, //
        0.0, 0.0, 6.0, 0.0,
    ];
    let scores = Tensor::<3>::from_data(TensorData::new(s.to_vec(), [1, 4, 4]), &Device::flex());
    let h = row_entropies(scores.clone());
    assert!(
        (h[0][0] - (4.0f32).ln()).abs() < 1e-5,
        "uniform row entropy {}",
        h[0][0]
    );
    assert!(h[0][1] < 1e-9_f32.max(1e-6));
    let (a, picks) = qs_select(scores, 2);
    assert_eq!(picks, vec![vec![1, 3]]);
    // The kept attention rows are softmax rows 1 and 3.
    let a: Vec<f32> = a.into_data().try_into_vec_as::<f32>().unwrap();
    assert_eq!(a.len(), 8);
    assert!((a[1] - 1.0).abs() < 1e-6);
    let e6 = 6f32.exp();
    assert!((a[4 + 2] - e6 / (e6 + 3.0)).abs() < 1e-6);
}

#[test]
fn lowest_entropy_rows_is_stable_on_ties() {
    assert_eq!(
        lowest_entropy_rows(&[0.5, 0.1, 0.1, 0.0, 0.1], 3),
        vec![3, 1, 2]
    );
    assert_eq!(lowest_entropy_rows(&[0.2, 0.1], 5), vec![1, 0]);
}
