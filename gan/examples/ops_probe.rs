//! Per-op CPU time (forward + backward) of the non-conv layers of the `cpu-small` nets on Flex,
//! to see where a training iteration goes. `cargo run --release -p gan --example ops_probe`
use burn::nn::InstanceNormConfig;
use burn::tensor::activation::relu;
use burn::tensor::ops::PadMode;
use burn::tensor::{Device, Distribution, Tensor};
use gan::nets::{blur_down, blur_up, reflect};

mod common;
use common::process_cpu_s;

fn time(name: &str, shape: [usize; 4], f: &dyn Fn(Tensor<4>) -> Tensor<4>, dev: &Device) {
    let x = Tensor::<4>::random(shape, Distribution::Uniform(-1.0, 1.0), dev).require_grad();
    let reps = 8;
    let mut res = [0.0; 2];
    for (i, bwd) in [false, true].into_iter().enumerate() {
        let _ = f(x.clone()).sum().backward();
        let c0 = process_cpu_s();
        for _ in 0..reps {
            let y = f(if bwd { x.clone() } else { x.clone().detach() });
            if bwd {
                let g = y.sum().backward();
                let _ = x.grad(&g).map(|t| t.into_data());
            } else {
                let _ = y.into_data();
            }
        }
        res[i] = (process_cpu_s() - c0) / reps as f64 * 1e3;
    }
    println!(
        "{name:<14} {shape:?}: fwd {:6.2} fwd+bwd {:6.2} ms cpu",
        res[0], res[1]
    );
}

fn main() {
    let dev = Device::flex().autodiff();
    dev.seed(3);
    for s in [[2, 16, 96, 96], [2, 32, 48, 48], [2, 64, 24, 24]] {
        let n = InstanceNormConfig::new(s[1]).with_affine(false).init(&dev);
        time("instance_norm", s, &|x| n.forward(x), &dev);
        time("relu", s, &|x| relu(x), &dev);
        time("in+relu", s, &|x| relu(n.forward(x)), &dev);
        time(
            "fused in+relu",
            s,
            &|x| gan::kernels::norm_act::norm_act(&n, x, 0.0),
            &dev,
        );
        time(
            "reflect1",
            s,
            &|x| x.pad([(1, 1), (1, 1)], PadMode::Reflect),
            &dev,
        );
    }
    let sel_reflect = |x: Tensor<4>, p: usize| {
        let [_, _, h, w] = x.dims();
        let idx = |n: usize| {
            let v: Vec<i64> = (0..n + 2 * p)
                .map(|i| {
                    let j = i as i64 - p as i64;
                    let m = n as i64 - 1;
                    if j < 0 {
                        -j
                    } else if j > m {
                        2 * m - j
                    } else {
                        j
                    }
                })
                .collect();
            Tensor::<1, burn::tensor::Int>::from_data(
                burn::tensor::TensorData::new(v, [n + 2 * p]),
                &x.device(),
            )
        };
        let (ih, iw) = (idx(h), idx(w));
        x.select(3, iw).select(2, ih)
    };
    for s in [[2, 16, 96, 96], [2, 32, 96, 96], [2, 64, 24, 24]] {
        time(
            "reflect1",
            s,
            &|x| x.pad([(1, 1), (1, 1)], PadMode::Reflect),
            &dev,
        );
        time("sel_reflect1", s, &|x| sel_reflect(x, 1), &dev);
        time("cat_reflect1", s, &|x| reflect(x, 1), &dev);
    }
    time("cat_reflect3", [2, 16, 96, 96], &|x| reflect(x, 3), &dev);
    time(
        "sel_reflect3",
        [2, 16, 96, 96],
        &|x| sel_reflect(x, 3),
        &dev,
    );
    time(
        "reflect3",
        [2, 1, 96, 96],
        &|x| x.pad([(3, 3), (3, 3)], PadMode::Reflect),
        &dev,
    );
    time(
        "reflect3",
        [2, 16, 96, 96],
        &|x| x.pad([(3, 3), (3, 3)], PadMode::Reflect),
        &dev,
    );
    time("blur_down", [2, 32, 96, 96], &|x| blur_down(x), &dev);
    time("blur_down", [2, 64, 48, 48], &|x| blur_down(x), &dev);
    time("blur_down", [1, 16, 95, 95], &|x| blur_down(x), &dev);
    let pool_blur = |x: Tensor<4>| {
        let x = x.pad([(1, 1), (1, 1)], PadMode::Reflect);
        let x = burn::tensor::module::avg_pool2d(x, burn::tensor::ops::AvgPoolOptions::new([2, 2]));
        burn::tensor::module::avg_pool2d(
            x,
            burn::tensor::ops::AvgPoolOptions::new([2, 2]).with_stride([2, 2]),
        )
    };
    time("pool_blur", [2, 32, 96, 96], &pool_blur, &dev);
    time("pool_blur", [2, 64, 48, 48], &pool_blur, &dev);
    time("pool_blur", [1, 16, 95, 95], &pool_blur, &dev);
    let flat_blur = |x: Tensor<4>| {
        let [b, c, h, w] = x.dims();
        let y = blur_down(x.reshape([b * c, 1, h, w]));
        let [_, _, ho, wo] = y.dims();
        y.reshape([b, c, ho, wo])
    };
    time("flat_blur", [2, 32, 96, 96], &flat_blur, &dev);
    time("flat_blur", [2, 64, 48, 48], &flat_blur, &dev);
    time("blur_up", [2, 64, 24, 24], &|x| blur_up(x), &dev);
    time("blur_up", [2, 32, 48, 48], &|x| blur_up(x), &dev);
    time("tanh", [2, 1, 96, 96], &|x| x.tanh(), &dev);
}
