//! The policy/value network: a small CNN over the observation crop with two heads.
use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{Linear, LinearConfig, PaddingConfig2d};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};
use serde::{Deserialize, Serialize};

use super::obs::CHANNELS;

/// Widths of the network (stored with every trained policy).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetConfig {
    /// Channels of the three stride-2 convolutions.
    pub conv: [usize; 3],
    /// Width of the shared fully connected layer.
    pub hidden: usize,
}

impl Default for NetConfig {
    fn default() -> Self {
        NetConfig {
            conv: [16, 32, 32],
            hidden: 128,
        }
    }
}

/// Actions: forward, left, right (HouseExpo's `Discrete(3)` order).
pub const N_ACTIONS: usize = 3;

/// conv 4×4/2 → conv 4×4/2 → conv 3×3/2 → fc → (logits over 3 actions, value).
#[derive(Module, Debug)]
pub struct PolicyNet {
    c1: Conv2d,
    c2: Conv2d,
    c3: Conv2d,
    fc: Linear,
    pi: Linear,
    v: Linear,
}

fn conv(cin: usize, cout: usize, k: usize, pad: usize, dev: &Device) -> Conv2d {
    Conv2dConfig::new([cin, cout], [k, k])
        .with_stride([2, 2])
        .with_padding(PaddingConfig2d::Explicit(pad, pad, pad, pad))
        .init(dev)
}

impl PolicyNet {
    /// Burn's default (Kaiming-uniform) init, drawn from the device's seeded generator.
    pub fn new(cfg: &NetConfig, size: usize, dev: &Device) -> PolicyNet {
        let [a, b, c] = cfg.conv;
        let s = size / 8;
        PolicyNet {
            c1: conv(CHANNELS, a, 4, 1, dev),
            c2: conv(a, b, 4, 1, dev),
            c3: conv(b, c, 3, 1, dev),
            fc: LinearConfig::new(c * s * s, cfg.hidden).init(dev),
            pi: LinearConfig::new(cfg.hidden, N_ACTIONS).init(dev),
            v: LinearConfig::new(cfg.hidden, 1).init(dev),
        }
    }

    /// `obs [B, CHANNELS, S, S]` → (logits `[B, 3]`, values `[B]`).
    pub fn forward(&self, obs: Tensor<4>) -> (Tensor<2>, Tensor<1>) {
        let h = relu(self.c1.forward(obs));
        let h = relu(self.c2.forward(h));
        let h = relu(self.c3.forward(h));
        let h = relu(self.fc.forward(h.flatten(1, 3)));
        let v = self.v.forward(h.clone()).flatten(0, 1);
        (self.pi.forward(h), v)
    }

    /// Action probabilities and values for a host batch (`obs.len() = b · obs_len`).
    pub fn infer(
        &self,
        obs: Vec<f32>,
        b: usize,
        size: usize,
        dev: &Device,
    ) -> (Vec<f32>, Vec<f32>) {
        let x = Tensor::<4>::from_data(TensorData::new(obs, [b, CHANNELS, size, size]), dev);
        let (logits, v) = self.forward(x);
        let p = burn::tensor::activation::softmax(logits, 1);
        (
            p.into_data().try_into_vec_as::<f32>().unwrap_or_default(),
            v.into_data().try_into_vec_as::<f32>().unwrap_or_default(),
        )
    }
}
