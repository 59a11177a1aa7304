//! Network layouts: CUT's parameter counts, NCE tap shapes, blur up/down kernels.
use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};
use gan::nets::{Discriminator, Generator, blur_down, blur_up};
use gan::{InitType, ModelConfig, PatchSampleF};

fn dev() -> Device {
    Device::flex()
}

fn rgb() -> ModelConfig {
    ModelConfig {
        input_nc: 3,
        output_nc: 3,
        ..ModelConfig::default()
    }
}

#[test]
fn generator_matches_cut_parameter_count() {
    let g = Generator::new(&rgb(), InitType::Xavier, 0.02, &dev());
    assert_eq!(g.num_params(), 11_378_179);
    assert_eq!(g.n_layers(), 32);
}

#[test]
fn discriminator_matches_cut_parameter_count() {
    let d = Discriminator::new(&rgb(), InitType::Xavier, 0.02, &dev());
    assert_eq!(d.num_params(), 2_764_737);
}

#[test]
fn patch_mlp_matches_cut_parameter_count() {
    let chans = Generator::tap_channels(&rgb(), &[0, 4, 8, 12, 16]);
    assert_eq!(chans, vec![3, 128, 256, 256, 256]);
    let f = PatchSampleF::new(&chans, 256, InitType::Xavier, 0.02, &dev());
    assert_eq!(f.num_params(), 560_384);
}

#[test]
fn single_channel_and_small_presets_match_pytorch_counts() {
    // Counts printed by the PyTorch runs in torch_cpu_bench.md.
    let d = dev();
    let one = ModelConfig::default();
    assert_eq!(
        Generator::new(&one, InitType::Xavier, 0.02, &d).num_params(),
        11_365_633
    );
    assert_eq!(
        Discriminator::new(&one, InitType::Xavier, 0.02, &d).num_params(),
        2_762_689
    );
    let m = |ngf, nb, ndf| ModelConfig {
        ngf,
        n_blocks: nb,
        ndf,
        ..ModelConfig::default()
    };
    assert_eq!(
        Generator::new(&m(32, 6, 64), InitType::Xavier, 0.02, &d).num_params(),
        1_958_785
    );
    assert_eq!(
        Generator::new(&m(16, 6, 64), InitType::Xavier, 0.02, &d).num_params(),
        490_945
    );
    assert_eq!(
        Discriminator::new(&m(16, 6, 32), InitType::Xavier, 0.02, &d).num_params(),
        693_217
    );
    assert_eq!(
        Discriminator::new(&m(16, 6, 16), InitType::Xavier, 0.02, &d).num_params(),
        174_577
    );
    let f = |ngf| {
        let c = m(ngf, 9, 64);
        PatchSampleF::new(
            &Generator::tap_channels(&c, &[0, 4, 8, 12, 16]),
            256,
            InitType::Xavier,
            0.02,
            &d,
        )
        .num_params()
    };
    assert_eq!(f(64), 559_872);
    assert_eq!(f(32), 445_184);
    assert_eq!(f(16), 387_840);
}

#[test]
fn nce_taps_have_cut_shapes_at_256() {
    // A narrow net (ngf 4) at CUT's 256² input: the spatial layout of cut_qsattn.md §1.3.
    let cfg = ModelConfig {
        input_nc: 3,
        output_nc: 3,
        ngf: 4,
        n_blocks: 9,
        ndf: 4,
        ..ModelConfig::default()
    };
    let d = dev();
    let g = Generator::new(&cfg, InitType::Xavier, 0.02, &d);
    let x = Tensor::<4>::zeros([1, 3, 256, 256], &d);
    let feats = g.encode(x.clone(), &[0, 4, 8, 12, 16]);
    let dims: Vec<[usize; 4]> = feats.iter().map(|f| f.dims()).collect();
    assert_eq!(
        dims,
        vec![
            [1, 3, 262, 262],
            [1, 8, 256, 256],
            [1, 16, 128, 128],
            [1, 16, 64, 64],
            [1, 16, 64, 64]
        ]
    );
    assert_eq!(g.forward(x.clone()).dims(), [1, 3, 256, 256]);
    let disc = Discriminator::new(&cfg, InitType::Xavier, 0.02, &d);
    assert_eq!(disc.forward(x).dims(), [1, 1, 30, 30]);
}

fn row(v: &[f32]) -> Tensor<4> {
    Tensor::from_data(TensorData::new(v.to_vec(), [1, 1, 1, v.len()]), &dev())
}

fn vals(t: Tensor<4>) -> Vec<f32> {
    t.into_data().try_into_vec_as::<f32>().unwrap()
}

#[test]
fn blur_up_is_cut_upsample() {
    // cut_qsattn.md Appendix B: CUT's Upsample on x gives exactly these 16 values. A 1×8 row is
    // padded to 2 rows so the vertical pass is the identity on a constant column.
    let x = [3.0, -1.0, 4.0, 1.5, -5.0, 9.0, 2.0, 6.0];
    let t = Tensor::<4>::from_data(TensorData::new([x, x].concat(), [1, 1, 2, 8]), &dev());
    let u = vals(blur_up(t));
    let want = [
        3.0, 2.0, 0.0, 0.25, 2.75, 3.375, 2.125, -0.125, -3.375, -1.5, 5.5, 7.25, 3.75, 3.0, 5.0,
        6.0,
    ];
    assert_eq!(u.len(), 4 * 16);
    for (a, b) in u[..16].iter().zip(want) {
        assert!((a - b).abs() < 1e-5, "{a} vs {b}");
    }
}

#[test]
fn blur_down_is_cut_downsample() {
    let x = [3.0, -1.0, 4.0, 1.5, -5.0, 9.0, 2.0, 6.0];
    let t = Tensor::<4>::from_data(TensorData::new([x, x, x].concat(), [1, 1, 3, 8]), &dev());
    let dn = vals(blur_down(t));
    assert_eq!(dn.len(), 2 * 4);
    for (a, b) in dn[..4].iter().zip([1.0, 2.125, 0.125, 4.75]) {
        assert!((a - b).abs() < 1e-5, "{a} vs {b}");
    }
    let _ = row(&x);
}

#[test]
fn input_skip_makes_a_fresh_generator_return_its_input() {
    let cfg = ModelConfig {
        ngf: 4,
        n_blocks: 1,
        size: 32,
        input_skip: 1.0,
        ..ModelConfig::default()
    };
    let d = dev();
    d.seed(3);
    let g = Generator::new(&cfg, InitType::Xavier, 0.02, &d);
    // A trinary map: walls −1, free +1, unknown 0 in stripes.
    let x: Vec<f32> = (0..32 * 32)
        .map(|i| [(-1.0f32), 1.0, 0.0][(i / 7) % 3])
        .collect();
    let t = burn::tensor::Tensor::<4>::from_data(
        burn::tensor::TensorData::new(x.clone(), [1, 1, 32, 32]),
        &d,
    );
    let y: Vec<f32> = g.forward(t).into_data().try_into_vec_as::<f32>().unwrap();
    let round = |v: f32| ogm::Cell::from_tensor(v);
    assert!(x.iter().zip(&y).all(|(a, b)| round(*a) == round(*b)));
    // Without the skip the same weights give CUT's output, which is not the input.
    let plain = Generator::new(
        &ModelConfig {
            input_skip: 0.0,
            ..cfg
        },
        InitType::Xavier,
        0.02,
        &d,
    );
    let y0: Vec<f32> = plain
        .forward(burn::tensor::Tensor::<4>::from_data(
            burn::tensor::TensorData::new(x.clone(), [1, 1, 32, 32]),
            &d,
        ))
        .into_data()
        .try_into_vec_as::<f32>()
        .unwrap();
    assert!(x.iter().zip(&y0).any(|(a, b)| round(*a) != round(*b)));
}
