//! The speed-motivated formulations (`nets::conv_forward`'s im2col/widened paths,
//! `nce::qs_attention`'s row-first attention, host entropies) give Flex's plain results: values
//! and gradients agree to float rounding.
use burn::nn::PaddingConfig2d;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::tensor::{Device, Distribution, Tensor};
use gan::nce::{qs_attention, qs_select};
use gan::nets::conv_forward;

fn max_rel_diff(a: Tensor<4>, b: Tensor<4>) -> f32 {
    let a: Vec<f32> = a.into_data().try_into_vec_as::<f32>().unwrap();
    let b: Vec<f32> = b.into_data().try_into_vec_as::<f32>().unwrap();
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(1e-12);
    a.iter()
        .zip(&b)
        .fold(0.0f32, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

fn bias_rel_diff(a: Tensor<1>, b: Tensor<1>) -> f32 {
    let n = a.dims()[0];
    max_rel_diff(a.reshape([1, 1, 1, n]), b.reshape([1, 1, 1, n]))
}

/// Forward and x/weight/bias gradients of `conv_forward` against `Conv2d::forward`.
fn check(b: usize, ci: usize, co: usize, k: usize, pad: usize, side: usize) {
    let dev = Device::flex().autodiff();
    dev.seed(11);
    let mut conv: Conv2d = Conv2dConfig::new([ci, co], [k, k])
        .with_padding(PaddingConfig2d::Explicit(pad, pad, pad, pad))
        .init(&dev);
    // A non-zero bias, as trained weights have.
    conv.bias = conv
        .bias
        .map(|p| p.map(|t| t.add_scalar(0.3).detach().require_grad()));
    let x = Tensor::<4>::random([b, ci, side, side], Distribution::Uniform(-1.0, 1.0), &dev)
        .require_grad();
    // A non-uniform output gradient, so every weight tap gets a different signal.
    let run = |fast: bool| {
        let y = if fast {
            conv_forward(&conv, x.clone())
        } else {
            conv.forward(x.clone())
        };
        let g = (y.clone() * y.clone().sin()).sum().backward();
        let gx = x.grad(&g).unwrap();
        let gw = conv.weight.val().grad(&g).unwrap();
        let gb = conv.bias.as_ref().unwrap().val().grad(&g).unwrap();
        (y.detach().inner(), gx, gw, gb)
    };
    let (y0, gx0, gw0, gb0) = run(false);
    let (y1, gx1, gw1, gb1) = run(true);
    let tag = format!("b{b} {ci}->{co} k{k} p{pad} {side}²");
    assert_eq!(y0.dims(), y1.dims(), "{tag}");
    for (name, d) in [
        ("y", max_rel_diff(y1, y0)),
        ("dx", max_rel_diff(gx1, gx0)),
        ("dw", max_rel_diff(gw1, gw0)),
        ("db", bias_rel_diff(gb1, gb0)),
    ] {
        assert!(d < 1e-5, "{tag}: {name} differs by {d:e} (relative to max)");
    }
}

#[test]
fn conv_paths_match_flex_conv() {
    check(2, 1, 16, 7, 0, 40); // im2col, ≤ 4 input channels (G stem)
    check(2, 64, 64, 3, 0, 26); // rows (residual block)
    check(1, 16, 32, 4, 1, 48); // im2col, D layer (4×4, zero pad 1)
    check(2, 32, 16, 3, 1, 96); // rows (G up-conv at 96²)
    check(2, 16, 1, 7, 0, 102); // rows (G head, 7×7)
    check(1, 128, 1, 4, 1, 11); // rows (D head, 4×4, zero pad 1)
    check(2, 16, 32, 3, 1, 96); // Flex's conv (more outputs, large matrix)
    check(2, 8, 16, 3, 1, 128); // widened to 17 filters (8–16 outputs, large matrix)
    check(8, 8, 16, 3, 1, 64); // Flex's conv (batch > 4, large matrix)
}

#[test]
fn inference_conv_is_flex_conv_exactly() {
    // Without a weight gradient `conv_forward` is `Conv2d::forward`: bit-identical outputs, so
    // shipped models clean maps exactly as before.
    let dev = Device::flex();
    dev.seed(5);
    let conv: Conv2d = Conv2dConfig::new([32, 16], [3, 3])
        .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
        .init(&dev);
    let x = Tensor::<4>::random([1, 32, 20, 20], Distribution::Uniform(-1.0, 1.0), &dev);
    let a: Vec<f32> = conv_forward(&conv, x.clone())
        .into_data()
        .try_into_vec_as()
        .unwrap();
    let b: Vec<f32> = conv.forward(x).into_data().try_into_vec_as().unwrap();
    assert_eq!(a, b);
}

#[test]
fn qs_attention_matches_qs_select() {
    let dev = Device::flex().autodiff();
    dev.seed(2);
    let feat =
        Tensor::<4>::random([2, 8, 6, 5], Distribution::Normal(0.0, 1.0), &dev).require_grad();
    let n = 7;
    let fast = qs_attention(feat.clone(), n);
    let x = feat.clone().reshape([2, 8, 30]).swap_dims(1, 2);
    let (slow, _) = qs_select(x.clone().matmul(x.swap_dims(1, 2)), n);
    assert_eq!(fast.dims(), [2, n, 30]);
    let w = Tensor::<3>::random([2, n, 30], Distribution::Uniform(-1.0, 1.0), &dev);
    let gf = (fast.clone() * w.clone()).sum().backward();
    let gs = (slow.clone() * w).sum().backward();
    let r4 = |t: Tensor<3>| t.reshape([1, 2, n, 30]);
    let d = max_rel_diff(r4(fast.detach().inner()), r4(slow.detach().inner()));
    assert!(d < 1e-5, "attention rows differ by {d:e}");
    let (a, b) = (feat.grad(&gf).unwrap(), feat.grad(&gs).unwrap());
    let d = max_rel_diff(a, b);
    assert!(d < 1e-4, "feature gradients differ by {d:e}");
}

#[test]
fn reflect_pad_is_burns_reflect_pad() {
    use burn::tensor::ops::PadMode;
    use gan::nets::reflect;
    let dev = Device::flex().autodiff();
    dev.seed(4);
    for p in [1usize, 3] {
        let x = Tensor::<4>::random([2, 3, 9, 7], Distribution::Uniform(-1.0, 1.0), &dev)
            .require_grad();
        let a = reflect(x.clone(), p);
        let b = x.clone().pad([(p, p), (p, p)], PadMode::Reflect);
        assert_eq!(a.dims(), [2, 3, 9 + 2 * p, 7 + 2 * p]);
        let va: Vec<f32> = a.clone().into_data().try_into_vec_as().unwrap();
        let vb: Vec<f32> = b.clone().into_data().try_into_vec_as().unwrap();
        assert_eq!(va, vb, "values, pad {p}");
        let w = Tensor::<4>::random(a.dims(), Distribution::Uniform(-1.0, 1.0), &dev);
        let ga = x.grad(&(a * w.clone()).sum().backward()).unwrap();
        let gb = x.grad(&(b * w).sum().backward()).unwrap();
        let d = max_rel_diff(ga, gb);
        assert!(d < 1e-6, "gradients differ by {d:e}, pad {p}");
    }
}
