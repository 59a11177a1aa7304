//! Model and training presets (`configs/gan/*.json`). Every field has CUT's default unless noted.
use serde::{Deserialize, Serialize};
use std::path::Path;

use crate::GanError;

/// Network shapes: what a generator file needs to be rebuilt (stored beside it as JSON).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// Input channels of G and D (1 for occupancy maps; CUT's RGB default is 3).
    pub input_nc: usize,
    /// Output channels of G.
    pub output_nc: usize,
    /// Generator base width (CUT: 64).
    pub ngf: usize,
    /// Residual blocks in the generator (CUT: 9).
    pub n_blocks: usize,
    /// Discriminator base width (CUT: 64).
    pub ndf: usize,
    /// PatchGAN stride-2 stages (CUT: 3).
    pub n_layers_d: usize,
    /// Square training/inference side in pixels (CUT: 256). Must be a multiple of 4.
    pub size: usize,
    /// Width of the PatchSampleF MLP (CUT: 256).
    pub netf_nc: usize,
    /// Trained on native-resolution tiles (not on whole maps squeezed to `size`): `clean`
    /// then runs in tiled mode unless told otherwise.
    pub native_tiles: bool,
    /// Input skip: the generator's output is `tanh(head + input_skip·input)` instead of
    /// `tanh(head)` (0 = CUT). With 1 an untrained generator already returns its input after
    /// rounding (tanh(±1) = ±0.76), so training learns corrections rather than having to
    /// rebuild 1-cell walls through the 4× bottleneck first. Needs `input_nc == output_nc`.
    pub input_skip: f64,
    /// One more input channel of G: when each cell was first observed (the time channel,
    /// [`crate::data::time_feature`]); all zeros when a map has none. D still sees maps only.
    #[serde(skip_serializing_if = "is_false")]
    pub time_channel: bool,
}

fn is_false(b: &bool) -> bool {
    !*b
}

impl ModelConfig {
    /// Input channels of G: the map's `input_nc`, plus the time channel.
    pub fn in_channels(&self) -> usize {
        self.input_nc + self.time_channel as usize
    }
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            input_nc: 1,
            output_nc: 1,
            ngf: 64,
            n_blocks: 9,
            ndf: 64,
            n_layers_d: 3,
            size: 256,
            netf_nc: 256,
            native_tiles: false,
            input_skip: 0.0,
            time_channel: false,
        }
    }
}

/// Weight initialisation of every conv/linear weight (biases are zeroed, as in CUT).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InitType {
    /// `xavier_normal_(gain)`: CUT's default (`--init_type xavier --init_gain 0.02`).
    Xavier,
    /// N(0, gain): CycleGAN's default (`--init_type normal`).
    Normal,
}

/// How NCE anchors are chosen on the deep layers.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum QsMode {
    /// Plain CUT: random patches on every layer.
    None,
    /// QS-Attn global: the N lowest-entropy rows of the source's attention matrix.
    Global,
}

/// The target of the supervised term (`paired_target`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PairedMode {
    /// The true map near the observed cells ([`crate::data::paired_target`]).
    Truth,
    /// The erroneous map, corrected where the truth is unambiguous
    /// ([`crate::data::registered_target`]).
    Registered,
}

/// A full training preset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GanConfig {
    pub model: ModelConfig,
    /// Indices into CUT's sequential generator layout where NCE features are tapped.
    pub nce_layers: Vec<usize>,
    /// Which NCE layers (positions in `nce_layers`) use QS-Attn selection (QS-Attn: the last two).
    pub qs_layers: Vec<usize>,
    pub qs_mode: QsMode,
    /// Patches (anchors) per layer and image (CUT: 256).
    pub num_patches: usize,
    /// PatchNCE temperature τ (CUT: 0.07).
    pub nce_t: f64,
    /// Weight of the LSGAN term; 0 skips D and its step (a supervised-only run).
    pub lambda_gan: f64,
    /// Weight of PatchNCE (X and, with `nce_idt`, Y); 0 skips F and the NCE passes.
    pub lambda_nce: f64,
    /// Iterations at the start of the run that train G on the paired term alone (no D, no
    /// PatchNCE: ≈ 5× faster each), before CUT's losses join; needs `lambda_paired > 0`.
    /// 0 (the default) = CUT from the first iteration.
    pub supervised_iters: u64,
    /// Weight of a supervised L1 term towards each sample's true map (`pairedB/`), on the
    /// cells near what the robot observed ([`crate::data::paired_target`]). Not in CUT or the
    /// paper (0 there, the default): the simulator knows the truth, and an unpaired GAN does
    /// not learn to keep walls within a CPU hour.
    pub lambda_paired: f64,
    /// Cells (Chebyshev) around the observed cells where the truth is the target.
    pub paired_radius: usize,
    /// Loss weight of target wall cells relative to the others (with `paired_tolerance > 0`:
    /// the weight of the wall recall term).
    pub paired_wall_weight: f64,
    /// Wall tolerance in cells (0 = plain weighted L1). With 1, as the wall boundary F1: every
    /// target wall asks for an output wall within 1 cell (a max-pooled recall term), and cells
    /// next to a target wall cost ¼ in the L1, so a wall one cell off is not erased as wrong.
    pub paired_tolerance: usize,
    /// What the paired term asks for: the true map itself, or the erroneous map with the
    /// corrections the truth makes unambiguous despite drift ([`crate::data::registered_target`]).
    pub paired_target: PairedMode,
    /// With `paired_target: "registered"`: how far (cells, Chebyshev) an observed wall may lie
    /// from a true wall and still count as that wall (the drift tolerated); farther walls are
    /// furniture, spurious returns or ghosts.
    pub paired_margin: usize,
    /// With `paired_target: "registered"`: loss weight multiplier of the corrections of
    /// observed free cells (cut rays, walls seen through) and of added walls; removed observed
    /// walls weigh `paired_wall_weight`, filled free cells 1.
    pub paired_change_weight: f64,
    /// With `paired_target: "registered"`: how far (cells) drift may move a wall. A wall
    /// beyond `paired_margin` but within this reach of a true wall, with no registered copy
    /// of it this near, stays a wall in the target (the map cannot tell where it belongs);
    /// beside a registered copy it is a ghost and goes. 0 (the default): every wall beyond
    /// `paired_margin` goes.
    pub paired_drift_reach: usize,
    /// Train only on erroneous maps with at least this fraction of known cells (native tiles
    /// of a partly explored plan are often all unknown; 0 = keep all).
    pub min_known: f64,
    /// Identity NCE on domain Y (CUT mode: true).
    pub nce_idt: bool,
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    /// Adam ε; PyTorch's 1e-8 (Burn defaults to 1e-5).
    pub adam_eps: f64,
    pub init: InitType,
    pub init_gain: f64,
    /// Epochs at constant lr, then `n_epochs_decay` epochs of linear decay (CUT's `linear` policy).
    pub n_epochs: usize,
    pub n_epochs_decay: usize,
    /// Stop after this many iterations even if epochs remain (0 = no cap); the schedule still
    /// follows the epochs, so a capped run is a prefix of the full run.
    pub max_iters: u64,
    /// Random horizontal/vertical flips of A and B (independently).
    pub flip: bool,
    pub seed: u64,
    pub log_every: u64,
    pub sample_every: u64,
    pub checkpoint_every: u64,
    /// Held-out evaluation on testA vs paired targets every N iterations (0 = only at the end).
    pub eval_every: u64,
    /// With `model.time_channel`: the probability that a training map's time channel is
    /// zeroed, so the model also cleans maps without one (a PGM from another SLAM system).
    pub time_dropout: f64,
}

impl Default for GanConfig {
    fn default() -> Self {
        GanConfig {
            model: ModelConfig::default(),
            nce_layers: vec![0, 4, 8, 12, 16],
            qs_layers: vec![3, 4],
            qs_mode: QsMode::Global,
            num_patches: 256,
            nce_t: 0.07,
            lambda_gan: 1.0,
            lambda_nce: 1.0,
            lambda_paired: 0.0,
            supervised_iters: 0,
            paired_radius: 3,
            paired_wall_weight: 1.0,
            paired_tolerance: 0,
            paired_target: PairedMode::Truth,
            paired_margin: 6,
            paired_change_weight: 1.0,
            paired_drift_reach: 0,
            min_known: 0.0,
            nce_idt: true,
            lr: 2e-4,
            beta1: 0.5,
            beta2: 0.999,
            adam_eps: 1e-8,
            init: InitType::Xavier,
            init_gain: 0.02,
            n_epochs: 200,
            n_epochs_decay: 200,
            max_iters: 0,
            flip: true,
            seed: 0,
            log_every: 10,
            sample_every: 200,
            checkpoint_every: 200,
            eval_every: 0,
            time_dropout: 0.0,
        }
    }
}

impl GanConfig {
    /// Read a preset, naming the file and the offending key on error.
    pub fn load(path: &Path) -> Result<Self, GanError> {
        let text = std::fs::read_to_string(path).map_err(|e| GanError::io(path, e))?;
        let cfg: GanConfig = serde_json::from_str(&text).map_err(|e| GanError::Config {
            path: path.display().to_string(),
            msg: format!("line {} column {}: {e}", e.line(), e.column()),
        })?;
        cfg.validate().map_err(|msg| GanError::Config {
            path: path.display().to_string(),
            msg,
        })?;
        Ok(cfg)
    }

    /// Check the shapes fit together; the message names the key.
    pub fn validate(&self) -> Result<(), String> {
        self.model.validate()?;
        if !(0.0..=1.0).contains(&self.time_dropout) {
            return Err(format!(
                "time_dropout: {} is not a probability in [0, 1]",
                self.time_dropout
            ));
        }
        let len = crate::nets::generator_len(self.model.n_blocks);
        let mut prev = None;
        for &l in &self.nce_layers {
            if l > crate::nets::last_encoder_layer(self.model.n_blocks) {
                return Err(format!(
                    "nce_layers: layer {l} is past the encoder (generator has {len} layers, encoder ends at {})",
                    crate::nets::last_encoder_layer(self.model.n_blocks)
                ));
            }
            if prev.is_some_and(|p| p >= l) {
                return Err("nce_layers: must be strictly ascending".into());
            }
            prev = Some(l);
        }
        if self.nce_layers.is_empty() {
            return Err("nce_layers: at least one layer is needed".into());
        }
        for &q in &self.qs_layers {
            if q >= self.nce_layers.len() {
                return Err(format!(
                    "qs_layers: {q} is not a position in nce_layers (len {})",
                    self.nce_layers.len()
                ));
            }
        }
        if self.num_patches == 0 {
            return Err("num_patches: must be > 0".into());
        }
        if self.nce_t <= 0.0 {
            return Err("nce_t: must be > 0".into());
        }
        if !(self.lr > 0.0 && self.lr <= 1.0) {
            return Err("lr: must be in (0, 1]".into());
        }
        for (key, v) in [
            ("lambda_gan", self.lambda_gan),
            ("lambda_nce", self.lambda_nce),
            ("lambda_paired", self.lambda_paired),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(format!("{key}: must be a finite number >= 0"));
            }
        }
        if self.supervised_iters > 0 && self.lambda_paired == 0.0 {
            return Err("supervised_iters: needs lambda_paired > 0 (the warm-up trains the paired term alone)".into());
        }
        if self.lambda_gan + self.lambda_nce + self.lambda_paired == 0.0 {
            return Err("lambda_gan, lambda_nce, lambda_paired: at least one must be > 0".into());
        }
        if !(self.paired_wall_weight > 0.0 && self.paired_wall_weight.is_finite()) {
            return Err("paired_wall_weight: must be a finite number > 0".into());
        }
        for (key, v) in [
            ("paired_radius", self.paired_radius),
            ("paired_margin", self.paired_margin),
            ("paired_drift_reach", self.paired_drift_reach),
        ] {
            if v > self.model.size {
                return Err(format!(
                    "{key}: {v} cells is more than the tile (model.size {})",
                    self.model.size
                ));
            }
        }
        if !(self.paired_change_weight > 0.0 && self.paired_change_weight.is_finite()) {
            return Err("paired_change_weight: must be a finite number > 0".into());
        }
        if !(0.0..1.0).contains(&self.min_known) {
            return Err("min_known: must be in [0, 1)".into());
        }
        const MAX_EPOCHS: usize = 1_000_000;
        if self.n_epochs > MAX_EPOCHS || self.n_epochs_decay > MAX_EPOCHS {
            return Err(format!(
                "n_epochs, n_epochs_decay: each at most {MAX_EPOCHS} (got {} and {})",
                self.n_epochs, self.n_epochs_decay
            ));
        }
        if self.n_epochs + self.n_epochs_decay == 0 {
            return Err("n_epochs + n_epochs_decay: must be > 0".into());
        }
        Ok(())
    }

    /// CUT's linear policy: factor 1 for epochs < n_epochs, then 1 − k/(n_epochs_decay+1).
    pub fn lr_at_epoch(&self, epoch: usize) -> f64 {
        let over = (epoch + 1).saturating_sub(self.n_epochs) as f64;
        let f = 1.0 - over / (self.n_epochs_decay as f64 + 1.0);
        self.lr * f.max(0.0)
    }
}

impl ModelConfig {
    pub fn validate(&self) -> Result<(), String> {
        if self.input_nc == 0 || self.output_nc == 0 {
            return Err("model.input_nc/output_nc: must be > 0".into());
        }
        if self.ngf == 0 || self.ndf == 0 || self.netf_nc == 0 {
            return Err("model.ngf/ndf/netf_nc: must be > 0".into());
        }
        if self.size < 16 || !self.size.is_multiple_of(4) {
            return Err(format!(
                "model.size: {} must be a multiple of 4 and at least 16",
                self.size
            ));
        }
        if !self.input_skip.is_finite() {
            return Err("model.input_skip: must be a finite number".into());
        }
        if self.input_skip != 0.0 && self.input_nc != self.output_nc {
            return Err(format!(
                "model.input_skip: needs input_nc == output_nc (have {} and {})",
                self.input_nc, self.output_nc
            ));
        }
        if self.n_layers_d == 0 {
            return Err("model.n_layers_d: must be > 0".into());
        }
        self.check_bounds()
    }

    /// Upper bounds (docs/reliability.md), so no network or tensor is sized by an unchecked
    /// number: one activation of the first layer stays within 2^30 values (4 GiB of f32).
    fn check_bounds(&self) -> Result<(), String> {
        let most = |key: &str, v: usize, max: usize| {
            if v > max {
                Err(format!("model.{key}: {v} is above the limit of {max}"))
            } else {
                Ok(())
            }
        };
        most("input_nc", self.input_nc, 16)?;
        most("output_nc", self.output_nc, 16)?;
        most("ngf", self.ngf, 1024)?;
        most("ndf", self.ndf, 1024)?;
        most("netf_nc", self.netf_nc, 4096)?;
        most("n_blocks", self.n_blocks, 64)?;
        most("n_layers_d", self.n_layers_d, 8)?;
        most("size", self.size, 4096)?;
        let values = (self.ngf as u64) * (self.size as u64).pow(2);
        if values > 1 << 30 {
            return Err(format!(
                "model.size/ngf: a {0}×{0} map with {1} channels is {values} values per activation, above the limit of 2^30",
                self.size, self.ngf
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_from_a_config_are_bounded_before_use() {
        let ok = GanConfig::default();
        assert_eq!(ok.validate(), Ok(()));
        // The fuzzer's overflow: n_epochs + n_epochs_decay with u64::MAX.
        let e = GanConfig {
            n_epochs_decay: usize::MAX,
            ..ok.clone()
        }
        .validate()
        .unwrap_err();
        assert!(e.contains("n_epochs_decay") && e.contains("1000000"), "{e}");
        let e = GanConfig {
            paired_drift_reach: ok.model.size + 1,
            ..ok
        }
        .validate()
        .unwrap_err();
        assert!(e.starts_with("paired_drift_reach"), "{e}");
    }
}
