//! CUT training (CUT mode with QS-Attn anchors on the deep layers), checkpoints and exact resume.
//!
//! Per iteration (batch 1, as CUT): `fake = G([A; B])` (the B half is the identity output),
//! D step `½(MSE(D(fake_B.detach()), 0) + MSE(D(B), 1))`, then G+F step
//! `λ_GAN·MSE(D(fake_B), 1) + λ_NCE·½(NCE(A, fake_B) + NCE(B, idt_B))`. The source features are
//! the taps of the very forward pass that made `fake` (CUT re-encodes the source; the values
//! and gradients are the same), and the two NCE calls run as one batch of 2 (negatives stay
//! per image, so the batched mean is exactly ½(X + Y)). With `lambda_paired > 0` the G step
//! adds `λ_paired·mean(w·|fake_B − target|)` towards the sample's true map
//! ([`crate::data::paired_target`]), which CUT does not have.
//!
//! Data order, flips and patch ids are pure functions of `(seed, iteration)`, so a resumed run
//! draws the same samples as an uninterrupted one; with the same weights and Adam state it
//! continues bit-for-bit (Flex is deterministic on a fixed thread count).
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::store::ModuleRecord;
use burn::tensor::module::max_pool2d;
use burn::tensor::ops::MaxPoolOptions;
use burn::tensor::{Bytes, Device, Int, Tensor, TensorData};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::config::{GanConfig, ModelConfig, PairedMode, QsMode};
use crate::data::{
    Dataset, MapImage, MapScore, PairedTarget, Registered, encode_png, flip, known_fraction,
    paired_target, registered_target, score,
};
use crate::nce::{Anchors, PatchSampleF, patch_nce_loss, qs_attention, sample_patch_ids};
use crate::nets::{Discriminator, Generator};
use crate::{GanError, write_atomic};

mod checkpoint;
pub use checkpoint::{
    append_jsonl, load_module, module_tag, optimizer_tag, run_paths, save_generator, save_module,
    truncate_log,
};

/// The draw of one iteration: a map with its time channel (`None` when it has none or it was
/// dropped), an unpaired clean map, the map's supervised target, and the iteration's RNG.
struct Sample {
    a: Vec<f32>,
    a_time: Option<Vec<f32>>,
    b: Vec<f32>,
    target: Option<PairedTarget>,
    rng: ChaCha8Rng,
}

/// Losses of one iteration (the values logged to `losses.jsonl`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepLosses {
    pub iter: u64,
    pub epoch: usize,
    pub lr: f64,
    pub d: f32,
    pub g_gan: f32,
    pub nce_x: f32,
    pub nce_y: f32,
    /// The supervised term (0 unless `lambda_paired > 0`; absent in older logs).
    #[serde(default)]
    pub paired: f32,
    pub g_total: f32,
}

impl StepLosses {
    /// Whether every loss of the iteration is a finite number (a NaN or infinity means the
    /// weights it updated are no longer usable).
    pub fn all_finite(&self) -> bool {
        [
            self.d,
            self.g_gan,
            self.nce_x,
            self.nce_y,
            self.paired,
            self.g_total,
        ]
        .iter()
        .all(|v| v.is_finite())
    }
}

/// Held-out scores: the damaged inputs and the generator's outputs against the clean targets.
#[derive(Clone, Debug, Default, Serialize)]
pub struct EvalReport {
    pub iter: u64,
    pub maps: usize,
    pub input: MapScore,
    pub output: MapScore,
}

#[derive(Serialize, Deserialize)]
struct State {
    iter: u64,
}

pub struct Trainer {
    pub cfg: GanConfig,
    pub dev: Device,
    pub g: Generator,
    pub d: Discriminator,
    pub f: PatchSampleF,
    opt_g: ModuleOptimizer,
    opt_d: ModuleOptimizer,
    opt_f: ModuleOptimizer,
    /// Iterations completed.
    pub iter: u64,
    data: Dataset,
    /// The `train_a` images trained on (all, or those passing `min_known` and, with a paired
    /// term, having a true map).
    a_index: Vec<usize>,
}

impl Trainer {
    /// Fresh networks with CUT's init, seeded from `cfg.seed`.
    pub fn new(cfg: GanConfig, data: Dataset, dev: Device) -> Result<Self, GanError> {
        cfg.validate().map_err(|msg| GanError::Config {
            path: "<config>".into(),
            msg,
        })?;
        if data.size != cfg.model.size {
            return Err(GanError::Shape(format!(
                "dataset loaded at {} px, model.size is {}",
                data.size, cfg.model.size
            )));
        }
        let paired = cfg.lambda_paired > 0.0;
        let a_index: Vec<usize> = (0..data.train_a.len())
            .filter(|&i| {
                (cfg.min_known == 0.0 || known_fraction(&data.train_a[i].data) >= cfg.min_known)
                    && (!paired || data.train_pairs.get(i).is_some_and(|p| p.is_some()))
            })
            .collect();
        if a_index.is_empty() {
            return Err(GanError::Dataset(format!(
                "{}: no trainA image to train on ({} images; min_known {}{})",
                data.root.join("trainA").display(),
                data.train_a.len(),
                cfg.min_known,
                if paired {
                    ", lambda_paired > 0 needs pairedB/ images named as the trainA ones"
                } else {
                    ""
                }
            )));
        }
        dev.seed(cfg.seed);
        let m = &cfg.model;
        let g = Generator::new(m, cfg.init, cfg.init_gain, &dev);
        let d = Discriminator::new(m, cfg.init, cfg.init_gain, &dev);
        let chans = Generator::tap_channels(m, &cfg.nce_layers);
        let f = PatchSampleF::new(&chans, m.netf_nc, cfg.init, cfg.init_gain, &dev);
        let adam = AdamConfig::new()
            .with_beta_1(cfg.beta1 as f32)
            .with_beta_2(cfg.beta2 as f32)
            .with_epsilon(cfg.adam_eps as f32);
        Ok(Trainer {
            opt_g: adam.init(),
            opt_d: adam.init(),
            opt_f: adam.init(),
            cfg,
            dev,
            g,
            d,
            f,
            iter: 0,
            data,
            a_index,
        })
    }

    pub fn iters_per_epoch(&self) -> u64 {
        self.a_index.len().max(self.data.train_b.len()) as u64
    }

    /// Iterations the whole run takes (epochs, capped by `max_iters`).
    pub fn total_iters(&self) -> u64 {
        let full = ((self.cfg.n_epochs + self.cfg.n_epochs_decay) as u64)
            .saturating_mul(self.iters_per_epoch());
        if self.cfg.max_iters > 0 {
            full.min(self.cfg.max_iters)
        } else {
            full
        }
    }

    fn iter_rng(&self, iter: u64) -> ChaCha8Rng {
        let mut r = ChaCha8Rng::seed_from_u64(self.cfg.seed);
        r.set_stream(iter.wrapping_add(1));
        r
    }

    /// The (A, B) pair of iteration `iter`: A in a seeded per-epoch order, B uniform, flips;
    /// with a paired term also A's supervised target and weights, flipped as A.
    fn sample(&self, iter: u64) -> Sample {
        let ipe = self.iters_per_epoch();
        let epoch = iter / ipe;
        let mut order: Vec<u64> = (0..ipe).collect();
        let mut er = ChaCha8Rng::seed_from_u64(self.cfg.seed ^ 0x5eed_0a0a_0a0a_0a0a);
        er.set_stream(epoch);
        order.shuffle(&mut er);
        let a_i = self.a_index[(order[(iter % ipe) as usize] as usize) % self.a_index.len()];
        let mut r = self.iter_rng(iter);
        let b_i = r.random_range(0..self.data.train_b.len());
        let s = self.data.size;
        let mut a = self.data.train_a[a_i].data.clone();
        let mut a_time = self.data.train_a[a_i].time.clone();
        let mut b = self.data.train_b[b_i].data.clone();
        let mut t = match self.data.train_pairs.get(a_i) {
            Some(Some(truth)) if self.cfg.lambda_paired > 0.0 => {
                let (r, w, tol) = (
                    self.cfg.paired_radius,
                    self.cfg.paired_wall_weight as f32,
                    self.cfg.paired_tolerance,
                );
                Some(match self.cfg.paired_target {
                    PairedMode::Truth => paired_target(&a, &truth.data, s, r, w, tol),
                    PairedMode::Registered => registered_target(
                        &a,
                        &truth.data,
                        s,
                        &Registered {
                            radius: r,
                            margin: self.cfg.paired_margin,
                            wall_weight: w,
                            tolerance: tol,
                            change_weight: self.cfg.paired_change_weight as f32,
                            drift_reach: self.cfg.paired_drift_reach,
                        },
                    ),
                })
            }
            _ => None,
        };
        if self.cfg.flip {
            let (ah, av, bh, bv) = (r.random(), r.random(), r.random(), r.random());
            a = flip(&a, s, ah, av);
            a_time = a_time.map(|t| flip(&t, s, ah, av));
            b = flip(&b, s, bh, bv);
            t = t.map(|p| PairedTarget {
                target: flip(&p.target, s, ah, av),
                weight: flip(&p.weight, s, ah, av),
                walls: flip(&p.walls, s, ah, av),
            });
        }
        // Drawn only for a time-channel model, so other runs keep their random streams.
        if self.cfg.model.time_channel && r.random::<f64>() < self.cfg.time_dropout {
            a_time = None;
        }
        Sample {
            a,
            a_time,
            b,
            target: t,
            rng: r,
        }
    }

    /// The generator's input for a map (and its time channel), `[1, in_channels, s, s]`.
    fn image(&self, v: Vec<f32>, time: Option<&[f32]>) -> Tensor<4> {
        let s = self.data.size;
        let m = &self.cfg.model;
        let v = crate::data::input_planes(&v, m.input_nc, time, m.time_channel);
        Tensor::from_data(TensorData::new(v, [1, m.in_channels(), s, s]), &self.dev)
    }

    /// A one-channel `[1, 1, s, s]` tensor.
    fn image1(&self, v: Vec<f32>) -> Tensor<4> {
        let s = self.data.size;
        Tensor::from_data(TensorData::new(v, [1, 1, s, s]), &self.dev)
    }

    /// Anchors for every NCE layer from the source features (random patches or QS-Attn).
    fn anchors(&self, feats_k: &[Tensor<4>], rng: &mut ChaCha8Rng) -> Vec<Anchors> {
        feats_k
            .iter()
            .enumerate()
            .map(|(l, f)| {
                let [_, _, h, w] = f.dims();
                if self.cfg.qs_mode == QsMode::Global && self.cfg.qs_layers.contains(&l) {
                    Anchors::Attention(qs_attention(f.clone(), self.cfg.num_patches))
                } else {
                    let ids = sample_patch_ids(h * w, self.cfg.num_patches, rng);
                    let n = ids.len();
                    Anchors::Patches(Tensor::<1, Int>::from_data(
                        TensorData::new(ids, [n]),
                        &self.dev,
                    ))
                }
            })
            .collect()
    }

    /// Mean PatchNCE over layers per image of the batch: `[X, Y]` (or `[X]`).
    fn nce(&self, src_feats: &[Tensor<4>], tgt: Tensor<4>, rng: &mut ChaCha8Rng) -> Vec<Tensor<1>> {
        let batch = tgt.dims()[0];
        let feats_q = self.g.encode(tgt, &self.cfg.nce_layers);
        let anchors = self.anchors(src_feats, rng);
        let n_layers = self.cfg.nce_layers.len() as f64;
        let mut per_img: Vec<Option<Tensor<1>>> = vec![None; batch];
        for (l, ((fq, fk), an)) in feats_q.into_iter().zip(src_feats).zip(&anchors).enumerate() {
            let k = self.f.forward(l, fk.clone(), an);
            let q = self.f.forward(l, fq, an);
            let p = q.dims()[0] / batch;
            for (b, slot) in per_img.iter_mut().enumerate() {
                let lb = patch_nce_loss(
                    q.clone().narrow(0, b * p, p),
                    k.clone().narrow(0, b * p, p),
                    1,
                    self.cfg.nce_t,
                )
                .div_scalar(n_layers);
                *slot = Some(match slot.take() {
                    Some(s) => s + lb,
                    None => lb,
                });
            }
        }
        per_img
            .into_iter()
            .map(|t| t.unwrap_or_else(|| Tensor::zeros([1], &self.dev)))
            .collect()
    }

    /// One CUT iteration; returns its losses.
    pub fn step(&mut self) -> StepLosses {
        let iter = self.iter;
        let epoch = (iter / self.iters_per_epoch()) as usize;
        let lr = self.cfg.lr_at_epoch(epoch);
        let Sample {
            a,
            a_time,
            b,
            target: paired,
            mut rng,
        } = self.sample(iter);
        let real_a = self.image(a, a_time.as_deref());
        let real_b = self.image(b, None);
        // A supervised warm-up (`supervised_iters`) trains G on the paired term alone first.
        let warm_up = iter < self.cfg.supervised_iters;
        let adversarial = self.cfg.lambda_gan > 0.0 && !warm_up;
        let contrastive = self.cfg.lambda_nce > 0.0 && !warm_up;
        let idt = self.cfg.nce_idt && contrastive;
        let real = if idt {
            Tensor::cat(vec![real_a.clone(), real_b.clone()], 0)
        } else {
            real_a.clone()
        };
        // One G pass gives the translation and the source NCE features.
        let taps: &[usize] = if contrastive {
            &self.cfg.nce_layers
        } else {
            &[]
        };
        let (fake, feats_k) = self.g.forward_with_taps(real.clone(), taps);
        let fake_b = fake.clone().narrow(0, 0, 1);
        let loss_paired = paired.map(|p| {
            let y = fake_b.clone().narrow(1, 0, 1);
            let t = self.image1(p.target);
            let w = self.image1(p.weight);
            let mut l = (y.clone() - t).abs().mul(w).mean();
            let tol = self.cfg.paired_tolerance;
            if tol > 0 {
                // Recall with tolerance: every target wall wants an output wall (membership
                // max(−y, 0)) somewhere in its (2·tol+1)² neighbourhood.
                let k = 2 * tol + 1;
                let occ = y.neg().clamp_min(0.0);
                let near = max_pool2d(
                    occ,
                    MaxPoolOptions::new([k, k])
                        .with_stride([1, 1])
                        .with_padding([tol, tol]),
                );
                let walls = self.image1(p.walls);
                let missed = near.neg().add_scalar(1.0).mul(walls).mean();
                l = l + missed.mul_scalar(self.cfg.paired_wall_weight);
            }
            l.mul_scalar(self.cfg.lambda_paired)
        });

        // D step: fake and real in one batch of 2 (instance norm and convs act per image, so
        // the scores are those of two separate passes, at one pass's op overhead). Skipped, with
        // the adversarial term, at `lambda_gan` 0 and in the warm-up: D could not reach G.
        let loss_d = adversarial.then(|| {
            let real_map = real_b.narrow(1, 0, self.cfg.model.input_nc);
            let pred = self
                .d
                .forward(Tensor::cat(vec![fake_b.clone().detach(), real_map], 0));
            let pred_fake = pred.clone().narrow(0, 0, 1);
            let pred_real = pred.narrow(0, 1, 1);
            let loss_d = (pred_fake.powf_scalar(2.0).mean()
                + pred_real.sub_scalar(1.0).powf_scalar(2.0).mean())
            .mul_scalar(0.5);
            let gd = GradientsParams::from_grads(loss_d.backward(), &self.d);
            self.d = self.opt_d.step(lr, self.d.clone(), gd);
            loss_d
        });

        // G + F step, D frozen (its gradients are neither computed nor applied).
        let loss_gan = adversarial.then(|| {
            self.d
                .clone()
                .no_grad()
                .forward(fake_b)
                .sub_scalar(1.0)
                .powf_scalar(2.0)
                .mean()
                .mul_scalar(self.cfg.lambda_gan)
        });
        // PatchNCE likewise only when it is weighted.
        let nces = if contrastive {
            // The translation is encoded with its source's time channel: it is the same map,
            // observed at the same times.
            let fake = if self.cfg.model.time_channel {
                let nc = self.cfg.model.input_nc;
                Tensor::cat(vec![fake, real.narrow(1, nc, 1)], 1)
            } else {
                fake
            };
            self.nce(&feats_k, fake, &mut rng)
        } else {
            Vec::new()
        };
        let nce_x = nces.first().cloned();
        let nce_y = nces.get(1).cloned();
        let nce_total = nce_x.clone().map(|x| {
            match &nce_y {
                Some(y) => (x + y.clone()).mul_scalar(0.5),
                None => x,
            }
            .mul_scalar(self.cfg.lambda_nce)
        });
        let Some(total) = [loss_gan.clone(), nce_total, loss_paired.clone()]
            .into_iter()
            .flatten()
            .reduce(|a, b| a + b)
        else {
            // Not reached: validation asks for a weight > 0, and with a paired term every
            // trained sample has its target (`a_index`). Nothing to learn, so nothing steps.
            self.iter += 1;
            return StepLosses {
                iter: self.iter,
                epoch,
                lr,
                ..StepLosses::default()
            };
        };
        let mut grads = total.backward();
        let gg = GradientsParams::from_module(&mut grads, &self.g);
        let gf = GradientsParams::from_module(&mut grads, &self.f);
        self.g = self.opt_g.step(lr, self.g.clone(), gg);
        self.f = self.opt_f.step(lr, self.f.clone(), gf);
        self.iter += 1;
        let s = |t: Tensor<1>| t.into_scalar();
        StepLosses {
            iter: self.iter,
            epoch,
            lr,
            d: loss_d.map(s).unwrap_or(0.0),
            g_gan: loss_gan.map(s).unwrap_or(0.0),
            nce_x: nce_x.map(s).unwrap_or(0.0),
            nce_y: nce_y.map(s).unwrap_or(0.0),
            paired: loss_paired.map(s).unwrap_or(0.0),
            g_total: s(total),
        }
    }

    /// The generator's output for one image (values top row first) and its time channel,
    /// without autodiff.
    pub fn translate(&self, data: &[f32], time: Option<&[f32]>) -> Vec<f32> {
        let g = self.g.valid();
        let x = self.image(data.to_vec(), time);
        let x = Tensor::<4>::from_data(x.into_data(), &self.dev.clone().inner());
        let y = g.forward(x).narrow(1, 0, 1);
        y.into_data().try_into_vec_as::<f32>().unwrap_or_default()
    }

    /// Score the generator on the held-out pairs (testA vs testB/pairedB of the same name).
    pub fn evaluate(&self) -> EvalReport {
        let mut rep = EvalReport {
            iter: self.iter,
            ..Default::default()
        };
        let n = self.data.test_pairs.len();
        if n == 0 {
            return rep;
        }
        let acc = |dst: &mut MapScore, s: MapScore| {
            dst.accuracy += s.accuracy / n as f64;
            dst.wall_iou += s.wall_iou / n as f64;
            dst.free_iou += s.free_iou / n as f64;
            dst.card.add_scaled(&s.card, 1.0 / n as f64);
        };
        for (i, tgt) in &self.data.test_pairs {
            let a = &self.data.test_a[*i].data;
            let out = self.translate(a, self.data.test_a[*i].time.as_deref());
            acc(&mut rep.input, score(a, a, &tgt.data));
            acc(&mut rep.output, score(&out, a, &tgt.data));
        }
        rep.maps = n;
        rep
    }

    /// A PNG grid, one row per held-out map (up to 4): input | output | target.
    pub fn sample_grid(&self) -> Result<Vec<u8>, GanError> {
        let s = self.data.size;
        let with_truth = |m: &MapImage, t: Option<Vec<f32>>| (m.data.clone(), m.time.clone(), t);
        type Row = (Vec<f32>, Option<Vec<f32>>, Option<Vec<f32>>);
        let rows: Vec<Row> = if self.data.test_pairs.is_empty() {
            if self.data.test_a.is_empty() {
                // Training maps the run actually uses, with their true maps where known.
                self.a_index
                    .iter()
                    .take(4)
                    .map(|&i| {
                        let t = self.data.train_pairs.get(i).cloned().flatten();
                        with_truth(&self.data.train_a[i], t.map(|t| t.data))
                    })
                    .collect()
            } else {
                self.data
                    .test_a
                    .iter()
                    .take(4)
                    .map(|m| with_truth(m, None))
                    .collect()
            }
        } else {
            self.data
                .test_pairs
                .iter()
                .take(4)
                .map(|(i, t)| with_truth(&self.data.test_a[*i], Some(t.data.clone())))
                .collect()
        };
        let gap = 4;
        let w = 3 * s + 2 * gap;
        let h = rows.len() * s + rows.len().saturating_sub(1) * gap;
        let mut img = vec![-1.0f32; w * h];
        for (r, (a, time, t)) in rows.iter().enumerate() {
            let out = self.translate(a, time.as_deref());
            let tiles = [Some(a.clone()), Some(out), t.clone()];
            for (c, tile) in tiles.iter().enumerate() {
                let Some(tile) = tile else { continue };
                for y in 0..s {
                    let dst = (r * (s + gap) + y) * w + c * (s + gap);
                    img[dst..dst + s].copy_from_slice(&tile[y * s..(y + 1) * s]);
                }
            }
        }
        encode_png(w, h, &img)
    }
}
