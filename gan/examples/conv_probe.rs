//! Per-shape timing of Flex's conv2d against `gan::kernels::conv2d_gemm`, the 17-filter widening,
//! `gan::kernels::conv2d_rows` and `conv_forward`'s choice, forward + backward, at
//! the shapes of the `cpu-small` nets. `cargo run --release -p gan --example conv_probe`
use burn::tensor::{Device, Distribution, Tensor};
use gan::kernels::{conv2d_gemm, conv2d_rows};

mod common;
use common::process_cpu_s;

fn main() {
    let dev = Device::flex().autodiff();
    dev.seed(3);
    // (batch, ci, co, k, pad, side of the conv input before padding)
    let shapes = [
        (2, 1, 16, 7, 0, 102),
        (2, 16, 32, 3, 1, 96),
        (2, 32, 64, 3, 1, 48),
        (2, 64, 64, 3, 0, 26),
        (2, 64, 32, 3, 1, 48),
        (2, 32, 16, 3, 1, 96),
        (2, 16, 1, 7, 0, 102),
        (1, 1, 16, 4, 1, 96),
        (1, 16, 32, 4, 1, 48),
        (1, 32, 64, 4, 1, 24),
        (1, 64, 128, 4, 1, 12),
        (1, 128, 1, 4, 1, 11),
    ];
    let reps = 8;
    for (b, ci, co, k, pad, side) in shapes {
        let conv = burn::nn::conv::Conv2dConfig::new([ci, co], [k, k])
            .with_padding(burn::nn::PaddingConfig2d::Explicit(pad, pad, pad, pad))
            .init(&dev);
        let x = Tensor::<4>::random([b, ci, side, side], Distribution::Uniform(-1.0, 1.0), &dev)
            .require_grad();
        let xd = x.clone().detach();
        let run = |mode: u8, bwd: bool| {
            let c0 = process_cpu_s();
            for _ in 0..reps {
                let xi = if bwd { x.clone() } else { xd.clone() };
                let y = match mode {
                    1 => conv2d_gemm(
                        xi,
                        conv.weight.val(),
                        conv.bias.as_ref().map(|b| b.val()),
                        pad,
                    ),
                    2 => {
                        let w = conv.weight.val();
                        let extra = 17usize.saturating_sub(co);
                        let w = if extra > 0 {
                            Tensor::cat(vec![w, Tensor::zeros([extra, ci, k, k], &dev)], 0)
                        } else {
                            w
                        };
                        burn::tensor::module::conv2d(
                            xi,
                            w,
                            None,
                            burn::tensor::ops::ConvOptions::new([1, 1], [pad, pad], [1, 1], 1),
                        )
                        .narrow(1, 0, co)
                    }
                    3 => gan::kernels::conv_forward(&conv, xi),
                    4 => conv2d_rows(
                        xi,
                        conv.weight.val(),
                        conv.bias.as_ref().map(|b| b.val()),
                        pad,
                    ),
                    5 => {
                        let bias = conv.bias.as_ref().map(|b| b.val());
                        gan::kernels::fused_conv::conv_rows(
                            &xi,
                            &conv.weight.val(),
                            bias.as_ref(),
                            pad,
                            false,
                        )
                        .expect("a tracked weight on Flex")
                    }
                    _ => conv.forward(xi),
                };
                if bwd {
                    let g = y.sum().backward();
                    let _ = x.grad(&g).map(|t| t.into_data());
                    let _ = conv.weight.val().grad(&g).map(|t| t.into_data());
                } else {
                    let _ = y.into_data();
                }
            }
            (process_cpu_s() - c0) / reps as f64 * 1e3
        };
        let _ = (run(0, true), run(1, true), run(2, true));
        let (ff, fb, gf, gb) = (run(0, false), run(0, true), run(1, false), run(1, true));
        let (pf, pb) = (run(2, false), run(2, true));
        let (af, ab) = (run(3, false), run(3, true));
        let (rf, rb) = (run(4, false), run(4, true));
        let (uf, ub) = (run(5, false), run(5, true));
        println!(
            "b{b} {ci:>3}->{co:<3} k{k} p{pad} {side:>3}²: flex fwd {ff:6.2} fwd+bwd {fb:6.2} | gemm fwd {gf:6.2} fwd+bwd {gb:6.2} | co17 fwd {pf:6.2} fwd+bwd {pb:6.2} | rows fwd {rf:6.2} fwd+bwd {rb:6.2} | fused rows fwd {uf:6.2} fwd+bwd {ub:6.2} | auto fwd {af:6.2} fwd+bwd {ab:6.2} ms cpu (wreq {})",
            conv.weight.val().is_require_grad()
        );
    }
}
