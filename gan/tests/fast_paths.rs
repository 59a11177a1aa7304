//! The speed-motivated formulations (`kernels::conv_forward`'s im2col/widened paths,
//! `kernels::norm_act`, `nce::qs_attention`'s row-first attention, host entropies) give Flex's
//! plain results: values and gradients agree to float rounding.
use burn::nn::InstanceNormConfig;
use burn::nn::PaddingConfig2d;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::tensor::activation::{leaky_relu, relu};
use burn::tensor::module::interpolate;
use burn::tensor::ops::{InterpolateMode, InterpolateOptions};
use burn::tensor::{Device, Distribution, Tensor};
use gan::kernels::norm_act::{norm_act, takes_fused_op};
use gan::kernels::{conv_forward, conv_reflect};
use gan::kernels::{direct_conv, winograd};
use gan::nce::{qs_attention, qs_select};
use gan::nets::reflect as reflect_pad;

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
    check_mode(b, ci, co, k, pad, side, false);
}

/// `reflect`: `conv_reflect(conv, x, pad)` against `conv.forward(reflect(x, pad))` for a conv
/// without padding of its own.
fn check_mode(b: usize, ci: usize, co: usize, k: usize, pad: usize, side: usize, reflect: bool) {
    let dev = Device::flex().autodiff();
    dev.seed(11);
    let own_pad = if reflect { 0 } else { pad };
    let mut conv: Conv2d = Conv2dConfig::new([ci, co], [k, k])
        .with_padding(PaddingConfig2d::Explicit(
            own_pad, own_pad, own_pad, own_pad,
        ))
        .init(&dev);
    // A non-zero bias, as trained weights have.
    conv.bias = conv
        .bias
        .map(|p| p.map(|t| t.add_scalar(0.3).detach().require_grad()));
    let x = Tensor::<4>::random([b, ci, side, side], Distribution::Uniform(-1.0, 1.0), &dev)
        .require_grad();
    // A non-uniform output gradient, so every weight tap gets a different signal.
    let run = |fast: bool| {
        let y = match (fast, reflect) {
            (true, false) => conv_forward(&conv, x.clone()),
            (false, false) => conv.forward(x.clone()),
            (true, true) => conv_reflect(&conv, x.clone(), pad),
            (false, true) => conv.forward(reflect_pad(x.clone(), pad)),
        };
        let g = (y.clone() * y.clone().sin()).sum().backward();
        let gx = x.grad(&g).unwrap();
        let gw = conv.weight.val().grad(&g).unwrap();
        let gb = conv.bias.as_ref().unwrap().val().grad(&g).unwrap();
        (y.detach().inner(), gx, gw, gb)
    };
    // Training on Flex, both forms run as fused ops: the row split, and im2col for ≤ 4 inputs.
    let w = conv.weight.val();
    if ci > 4 {
        assert!(gan::kernels::fused_conv::conv_rows(&x, &w, None, pad, reflect).is_some());
    } else {
        assert!(gan::kernels::fused_conv::conv_im2col(&x, &w, None, pad).is_some());
    }
    let (y0, gx0, gw0, gb0) = run(false);
    let (y1, gx1, gw1, gb1) = run(true);
    let tag = format!("b{b} {ci}->{co} k{k} p{pad} {side}² reflect {reflect}");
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
    check(1, 1, 16, 4, 1, 33); // im2col, zero pad 1 (D's first conv)
    check(2, 3, 5, 3, 2, 9); // im2col, pad 2
    check(2, 64, 64, 3, 0, 26); // rows (residual block)
    check(1, 16, 32, 4, 1, 48); // im2col, D layer (4×4, zero pad 1)
    check(2, 32, 16, 3, 1, 96); // rows (G up-conv at 96²)
    check(2, 16, 1, 7, 0, 102); // rows (G head, 7×7)
    check(1, 128, 1, 4, 1, 11); // rows (D head, 4×4, zero pad 1)
    check(2, 16, 32, 3, 1, 96); // Flex's conv (more outputs, large matrix)
    check(2, 8, 16, 3, 1, 128); // widened to 17 filters (8–16 outputs, large matrix)
    check(8, 8, 16, 3, 1, 64); // Flex's conv (batch > 4, large matrix)
    check_mode(2, 64, 64, 3, 1, 24, true); // fused, reflect pad 1 (residual block)
    check_mode(2, 16, 1, 7, 3, 96, true); // fused, reflect pad 3 (G head)
    check_mode(1, 8, 4, 3, 2, 5, true); // pad close to the side
}

/// `norm_act` (the fused op) against `InstanceNorm` + Burn's activation:
/// values and input gradients, for no activation, ReLU and LeakyReLU 0.2, on planes from 3² to
/// 96² (small ones share a rayon task).
#[test]
fn fused_norm_act_matches_instance_norm() {
    let dev = Device::flex().autodiff();
    dev.seed(5);
    for (b, c, side) in [(2, 16, 96), (2, 64, 24), (1, 128, 3), (2, 3, 17)] {
        let norm = InstanceNormConfig::new(c).with_affine(false).init(&dev);
        // An offset and a scale per channel, as conv outputs have.
        let x = Tensor::<4>::random([b, c, side, side], Distribution::Uniform(-1.0, 1.0), &dev)
            .mul_scalar(3.0)
            .add_scalar(0.7)
            .require_grad();
        assert!(takes_fused_op(&norm, &x));
        for slope in [1.0f32, 0.0, 0.2] {
            let run = |fused: bool| {
                let y = if fused {
                    norm_act(&norm, x.clone(), slope)
                } else {
                    let y = norm.forward(x.clone());
                    match slope {
                        1.0 => y,
                        0.0 => relu(y),
                        s => leaky_relu(y, f64::from(s)),
                    }
                };
                let g = (y.clone() * y.clone().cos()).sum().backward();
                (y.detach().inner(), x.grad(&g).unwrap())
            };
            let (y0, gx0) = run(false);
            let (y1, gx1) = run(true);
            let tag = format!("b{b} c{c} {side}² slope {slope}");
            let (dy, dx) = (max_rel_diff(y1, y0), max_rel_diff(gx1, gx0));
            assert!(dy < 1e-5, "{tag}: y differs by {dy:e}");
            assert!(dx < 1e-4, "{tag}: dx differs by {dx:e}");
        }
    }
    // The bare activation (D's first layer).
    let x =
        Tensor::<4>::random([2, 3, 40, 41], Distribution::Uniform(-1.0, 1.0), &dev).require_grad();
    for slope in [0.0f32, 0.2] {
        let run = |fused: bool| {
            let y = if fused {
                gan::kernels::norm_act::leaky_relu(x.clone(), slope)
            } else if slope == 0.0 {
                relu(x.clone())
            } else {
                leaky_relu(x.clone(), f64::from(slope))
            };
            let g = (y.clone() * y.clone().cos()).sum().backward();
            (y.detach().inner(), x.grad(&g).unwrap())
        };
        let ((y0, g0), (y1, g1)) = (run(false), run(true));
        assert_eq!(y0.into_data(), y1.into_data(), "slope {slope}");
        let d = max_rel_diff(g1, g0);
        assert!(d < 1e-6, "slope {slope}: dx differs by {d:e}");
    }
    // Untracked tensors (inference) take the fused op too: the same values to rounding.
    let norm = InstanceNormConfig::new(4)
        .with_affine(false)
        .init(&Device::flex());
    let x = Tensor::<4>::random([1, 4, 9, 9], Distribution::Default, &Device::flex());
    assert!(takes_fused_op(&norm, &x));
    let a = norm_act(&norm, x.clone(), 0.0);
    let b = relu(norm.forward(x));
    let d = max_rel_diff(a, b);
    assert!(d < 1e-5, "untracked: {d:e}");
}

/// The fused blur-pool (`nets::blur_down` on tracked tensors) against reflect pad + Burn's
/// depthwise strided conv: values and input gradients, even and odd sides.
#[test]
fn fused_blur_down_matches_depthwise_conv() {
    use burn::tensor::TensorData;
    use burn::tensor::module::conv2d;
    use burn::tensor::ops::ConvOptions;
    let dev = Device::flex().autodiff();
    dev.seed(9);
    for (b, c, h, w) in [(2, 16, 96, 96), (1, 3, 7, 10), (2, 4, 2, 3)] {
        let x = Tensor::<4>::random([b, c, h, w], Distribution::Uniform(-1.0, 1.0), &dev)
            .require_grad();
        let f = [1.0f32, 2.0, 1.0];
        let mut k = Vec::new();
        for _ in 0..c {
            for a in f {
                for b in f {
                    k.push(a * b / 16.0);
                }
            }
        }
        let wt = Tensor::<4>::from_data(TensorData::new(k, [c, 1, 3, 3]), &dev);
        let run = |fused: bool| {
            let y = if fused {
                gan::kernels::norm_act::blur_down(&x).expect("a tracked tensor on Flex")
            } else {
                let opts = ConvOptions::new([2, 2], [0, 0], [1, 1], c);
                conv2d(reflect_pad(x.clone(), 1), wt.clone(), None, opts)
            };
            let g = (y.clone() * y.clone().cos()).sum().backward();
            (y.detach().inner(), x.grad(&g).unwrap())
        };
        let (y0, gx0) = run(false);
        let (y1, gx1) = run(true);
        assert_eq!(y0.dims(), y1.dims(), "{h}x{w}");
        let (dy, dx) = (max_rel_diff(y1, y0), max_rel_diff(gx1, gx0));
        assert!(
            dy < 1e-5 && dx < 1e-5,
            "{b}x{c}x{h}x{w}: y {dy:e}, dx {dx:e}"
        );
    }
}

/// An inference conv (no autodiff) with a non-zero bias.
fn inference_conv(ci: usize, co: usize, k: usize, pad: usize, dev: &Device) -> Conv2d {
    let mut conv: Conv2d = Conv2dConfig::new([ci, co], [k, k])
        .with_padding(PaddingConfig2d::Explicit(pad, pad, pad, pad))
        .init(dev);
    conv.bias = conv.bias.map(|p| p.map(|t| t.add_scalar(0.3)));
    conv
}

#[test]
fn inference_conv_winograd_matches_flex_conv() {
    // Without a weight gradient, 3×3 convs run as Winograd F(4×4, 3×3): the same values to
    // float rounding, at sizes that are and are not multiples of the 4×4 block, with zero
    // padding 0 and 1, batch 1 and 2.
    let dev = Device::flex();
    dev.seed(5);
    for &(b, ci, co, pad, h, w) in &[
        (1, 32, 16, 1, 20, 20),
        (2, 8, 8, 1, 13, 7),
        (1, 16, 64, 0, 9, 10),
        (1, 64, 64, 0, 66, 66),
        (2, 24, 40, 1, 5, 6),
        (1, 8, 12, 1, 1, 1),
    ] {
        let conv = inference_conv(ci, co, 3, pad, &dev);
        let x = Tensor::<4>::random([b, ci, h, w], Distribution::Uniform(-1.0, 1.0), &dev);
        let fast = winograd::conv(&conv, &x).expect("a 3x3 inference conv takes Winograd");
        let d = max_rel_diff(fast.clone(), conv.forward(x.clone()));
        assert!(d < 2e-5, "{b}x{ci}->{co} pad {pad} at {h}x{w}: {d:e}");
        // `conv_forward` takes that path, and a second call (with the cached filter transform)
        // gives the same bits.
        let via = conv_forward(&conv, x);
        assert_eq!(max_rel_diff(via, fast), 0.0);
    }
}

#[test]
fn winograd_leaves_other_convs_alone() {
    let dev = Device::flex();
    dev.seed(6);
    let x = Tensor::<4>::random([1, 32, 12, 12], Distribution::Uniform(-1.0, 1.0), &dev);
    // Other kernels, too few channels, padding beyond 1.
    for conv in [
        inference_conv(32, 16, 7, 3, &dev),
        inference_conv(32, 4, 3, 1, &dev),
        inference_conv(32, 16, 3, 2, &dev),
    ] {
        assert!(winograd::conv(&conv, &x).is_none());
    }
    // A conv neither inference path takes (7×7, 512 filters) is Flex's conv, bit-identical.
    let conv = inference_conv(32, 16, 7, 3, &dev);
    assert!(direct_conv::conv(&conv, &x).is_none());
    let a: Vec<f32> = conv_forward(&conv, x.clone())
        .into_data()
        .try_into_vec_as()
        .unwrap();
    let b: Vec<f32> = conv
        .forward(x.clone())
        .into_data()
        .try_into_vec_as()
        .unwrap();
    assert_eq!(a, b);
    // Tracked inputs (training) keep the convs with a backward.
    let ad = Device::flex().autodiff();
    let conv = inference_conv(16, 16, 3, 1, &ad);
    let x =
        Tensor::<4>::random([1, 16, 12, 12], Distribution::Uniform(-1.0, 1.0), &ad).require_grad();
    assert!(winograd::conv(&conv, &x).is_none());
    let conv = inference_conv(16, 1, 7, 0, &ad);
    assert!(direct_conv::conv(&conv, &x).is_none());
    assert!(direct_conv::conv_reflect(&conv, &x, 3).is_none());
}

#[test]
fn inference_direct_conv_matches_flex_conv() {
    // G's stem and head shapes (one input or one output channel, 7×7), with zero padding and
    // with the reflection read in place, and a small 3×3; batch 1 and 2.
    let dev = Device::flex();
    dev.seed(7);
    for &(b, ci, co, k, pad, side, reflect) in &[
        (1, 1, 16, 7, 0, 40, false),
        (2, 16, 1, 7, 3, 23, true),
        (1, 64, 1, 7, 3, 30, true),
        (2, 1, 64, 7, 3, 17, false),
        (1, 16, 4, 3, 1, 9, false),
    ] {
        let own = if reflect { 0 } else { pad };
        let conv = inference_conv(ci, co, k, own, &dev);
        let x = Tensor::<4>::random(
            [b, ci, side, side + 3],
            Distribution::Uniform(-1.0, 1.0),
            &dev,
        );
        let (fast, plain) = if reflect {
            let fast = direct_conv::conv_reflect(&conv, &x, pad).expect("direct path");
            (fast, conv.forward(reflect_pad(x.clone(), pad)))
        } else {
            let fast = direct_conv::conv(&conv, &x).expect("direct path");
            (fast, conv.forward(x.clone()))
        };
        let d = max_rel_diff(fast.clone(), plain);
        assert!(
            d < 1e-5,
            "{b}x{ci}->{co} k{k} pad {pad} reflect {reflect}: {d:e}"
        );
        // The generator's entry points take it.
        let via = if reflect {
            conv_reflect(&conv, x, pad)
        } else {
            conv_forward(&conv, x)
        };
        assert_eq!(max_rel_diff(via, fast), 0.0);
    }
    // More than `MAX_FILTERS` filters: not this path.
    let conv = inference_conv(32, 16, 7, 3, &dev);
    let x = Tensor::<4>::random([1, 32, 12, 12], Distribution::Uniform(-1.0, 1.0), &dev);
    assert!(direct_conv::conv(&conv, &x).is_none());
}

#[test]
fn inference_upsample_matches_burn_interpolate() {
    // `blur_up` at inference (one pass per plane) against Burn's bilinear interpolate, on even,
    // odd and one-cell sides; tracked tensors keep Burn's op.
    let dev = Device::flex();
    dev.seed(8);
    for &(b, c, h, w) in &[(1, 3, 8, 8), (2, 5, 7, 11), (1, 2, 1, 1), (1, 4, 1, 6)] {
        let x = Tensor::<4>::random([b, c, h, w], Distribution::Uniform(-1.0, 1.0), &dev);
        let fast = gan::kernels::norm_act::upsample2x(&x).expect("an untracked f32 tensor on Flex");
        let mut o = InterpolateOptions::new(InterpolateMode::Bilinear);
        o.align_corners = false;
        o.output_size = Some([2 * h, 2 * w]);
        let plain = interpolate(x.clone(), o);
        let d = max_rel_diff(fast.clone(), plain);
        assert!(d < 1e-6, "{b}x{c}x{h}x{w}: {d:e}");
        assert_eq!(max_rel_diff(gan::nets::blur_up(x), fast), 0.0);
    }
    let ad = Device::flex().autodiff();
    let x = Tensor::<4>::random([1, 2, 4, 4], Distribution::Default, &ad).require_grad();
    assert!(gan::kernels::norm_act::upsample2x(&x).is_none());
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
