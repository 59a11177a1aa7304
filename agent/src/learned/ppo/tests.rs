use super::*;

#[test]
fn gae_matches_a_hand_computation() {
    // One env, three steps, γ = 0.5, λ = 0.5, no cut until the end.
    let r = [1.0, 0.0, 2.0];
    let v = [0.5, 1.0, 1.5];
    let nv = [1.0, 1.5, 4.0];
    let cut = [false, false, true];
    let (adv, ret) = gae(&r, &v, &nv, &cut, 1, 0.5, 0.5);
    // δ2 = 2 + 0.5·4 − 1.5 = 2.5; δ1 = 0 + 0.75 − 1 = −0.25; δ0 = 1 + 0.5 − 0.5 = 1.
    // A2 = 2.5; A1 = −0.25 + 0.25·2.5 = 0.375; A0 = 1 + 0.25·0.375 = 1.09375.
    for (a, want) in adv.iter().zip([1.09375f32, 0.375, 2.5]) {
        assert!((a - want).abs() < 1e-6, "{adv:?}");
    }
    assert!((ret[0] - 1.59375).abs() < 1e-6);
}

#[test]
fn gae_stops_at_episode_ends_and_keeps_envs_apart() {
    // Two envs interleaved; env 0 ends (done, next value 0) at t = 0.
    let r = [1.0, 0.0, 1.0, 0.0];
    let v = [0.0; 4];
    let nv = [0.0, 0.0, 0.0, 0.0];
    let cut = [true, false, true, true];
    let (adv, _) = gae(&r, &v, &nv, &cut, 2, 0.9, 0.9);
    assert_eq!(adv, vec![1.0, 0.0, 1.0, 0.0]);
    // Without the cut, the later reward of env 0 flows back: 1 + 0.81.
    let (adv, _) = gae(&r, &v, &nv, &[false, false, true, true], 2, 0.9, 0.9);
    assert!((adv[0] - 1.81).abs() < 1e-6 && adv[1] == 0.0, "{adv:?}");
}

#[test]
fn clipped_objective_stops_the_gradient_outside_the_clip_range() {
    let dev = Device::flex().autodiff();
    // Two samples, old policy uniform (log 1/3); logits make sample 0's ratio 1.5 (> 1 + ε)
    // with a positive advantage (clipped: no gradient), sample 1's ratio 1 (not clipped).
    // p_a = e^x / (e^x + 2) = 0.5 → x = ln 2 gives ratio 0.5 / (1/3) = 1.5.
    let x = 2.0f32.ln();
    let logits = Tensor::<2>::from_data(
        TensorData::new(vec![x, 0.0, 0.0, 0.0, 0.0, 0.0], [2, 3]),
        &dev,
    )
    .require_grad();
    let values = Tensor::<1>::from_data(TensorData::new(vec![1.0f32, 0.0], [2]), &dev);
    let third = (1.0f32 / 3.0).ln();
    let b = Batch {
        obs: Tensor::zeros([2, CHANNELS, 4, 4], &dev),
        actions: Tensor::from_data(TensorData::new(vec![0i64, 0], [2]), &dev),
        old_logp: Tensor::from_data(TensorData::new(vec![third, third], [2]), &dev),
        adv: Tensor::from_data(TensorData::new(vec![1.0f32, 1.0], [2]), &dev),
        returns: Tensor::from_data(TensorData::new(vec![0.0f32, 0.0], [2]), &dev),
    };
    let (loss, parts) = ppo_loss(logits.clone(), values, &b, 0.2, 0.5, 0.0);
    // policy = −mean(min(1.5, 1.2), min(1, 1)) = −1.1; value = mean(1, 0) = 0.5.
    assert!((parts.policy + 1.1).abs() < 1e-5, "{parts:?}");
    assert!((parts.value - 0.5).abs() < 1e-6, "{parts:?}");
    assert!((parts.clip_frac - 0.5).abs() < 1e-6, "{parts:?}");
    let entropy3 = (3.0f32).ln();
    assert!(parts.entropy < entropy3 && parts.entropy > 0.9 * entropy3 - 0.2);
    let g = logits.grad(&loss.backward()).expect("grad");
    let g = g.into_data().try_into_vec_as::<f32>().unwrap();
    assert!(
        g[..3].iter().all(|v| v.abs() < 1e-7),
        "clipped row has no gradient: {g:?}"
    );
    // Unclipped row: d(−½·p_0/p_old)/dlogit pushes action 0 up, the others down.
    assert!(g[3] < 0.0 && g[4] > 0.0 && g[5] > 0.0, "{g:?}");
}

#[test]
fn sampling_follows_the_cumulative_distribution() {
    let p = [0.2, 0.5, 0.3];
    assert_eq!(sample_action(&p, 0.0), 0);
    assert_eq!(sample_action(&p, 0.19), 0);
    assert_eq!(sample_action(&p, 0.2), 1);
    assert_eq!(sample_action(&p, 0.69), 1);
    assert_eq!(sample_action(&p, 0.71), 2);
    assert_eq!(sample_action(&p, 0.99999), 2);
}
