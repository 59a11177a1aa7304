//! A tiny CUT run: losses go down, resume continues bit-for-bit, save → load is exact.
use std::path::Path;

use burn::tensor::Device;
use gan::bootstrap::damage;
use gan::data::{Dataset, encode_png};
use gan::train::{load_module, save_module};
use gan::{GanConfig, Generator, InitType, ModelConfig, QsMode, Trainer};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const S: usize = 32;

/// Flex keeps one process-wide RNG, so tests that initialise networks take turns.
static RNG_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn lock() -> std::sync::MutexGuard<'static, ()> {
    RNG_LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// A room map: free inside `[x0,x1)×[y0,y1)`, 1-cell walls around, unknown outside.
fn room(x0: usize, y0: usize, x1: usize, y1: usize) -> Vec<f32> {
    let mut m = vec![0.0f32; S * S];
    for y in y0 - 1..=y1 {
        for x in x0 - 1..=x1 {
            let inside = x >= x0 && x < x1 && y >= y0 && y < y1;
            m[y * S + x] = if inside { 1.0 } else { -1.0 };
        }
    }
    m
}

fn write_dataset(root: &Path) {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let rooms = [
        (3, 3, 20, 28),
        (5, 8, 29, 22),
        (2, 2, 30, 30),
        (10, 4, 24, 27),
        (4, 12, 28, 19),
    ];
    for (i, r) in rooms.iter().enumerate() {
        let b = room(r.0, r.1, r.2, r.3);
        let a = damage(&b, S, &mut rng);
        let split = if i < 4 {
            ("trainA", "trainB")
        } else {
            ("testA", "testB")
        };
        // The held-out map's truth in its own frame (validation scores against pairedB only).
        let paired = (i >= 4).then_some(("pairedB", &b));
        for (dir, img) in [(split.0, &a), (split.1, &b)].into_iter().chain(paired) {
            let p = root.join(dir);
            std::fs::create_dir_all(&p).unwrap();
            std::fs::write(p.join(format!("m{i}.png")), encode_png(S, S, img).unwrap()).unwrap();
        }
    }
}

fn tiny() -> GanConfig {
    GanConfig {
        model: ModelConfig {
            input_nc: 1,
            output_nc: 1,
            ngf: 4,
            n_blocks: 1,
            ndf: 4,
            n_layers_d: 2,
            size: S,
            netf_nc: 16,
            native_tiles: false,
            input_skip: 0.0,
            time_channel: false,
        },
        nce_layers: vec![0, 4, 8, 12],
        qs_layers: vec![3],
        qs_mode: QsMode::Global,
        num_patches: 16,
        lr: 2e-3,
        n_epochs: 100,
        n_epochs_decay: 0,
        seed: 11,
        ..GanConfig::default()
    }
}

/// Mean of `f` over the first and over the last ten iterations.
fn first_and_last_ten(
    losses: &[gan::StepLosses],
    f: impl Fn(&gan::StepLosses) -> f32,
) -> (f32, f32) {
    let mean = |ls: &[gan::StepLosses]| ls.iter().map(&f).sum::<f32>() / ls.len() as f32;
    (mean(&losses[..10]), mean(&losses[losses.len() - 10..]))
}

fn dev() -> Device {
    Device::flex().autodiff()
}

#[test]
fn short_overfit_run_lowers_the_losses() {
    let _guard = lock();
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path());
    let data = Dataset::open(dir.path(), S).unwrap();
    assert_eq!((data.train_a.len(), data.test_pairs.len()), (4, 1));
    let mut t = Trainer::new(tiny(), data, dev()).unwrap();
    let losses: Vec<_> = (0..120).map(|_| t.step()).collect();
    let mean = |r: std::ops::Range<usize>, f: &dyn Fn(&gan::StepLosses) -> f32| {
        losses[r.clone()].iter().map(f).sum::<f32>() / r.len() as f32
    };
    let (nce0, nce1) = (
        mean(0..10, &|l| l.nce_x + l.nce_y),
        mean(110..120, &|l| l.nce_x + l.nce_y),
    );
    let (d0, d1) = (mean(0..10, &|l| l.d), mean(110..120, &|l| l.d));
    assert!(nce1 < 0.8 * nce0, "NCE {nce0} → {nce1}");
    assert!(d1 < d0, "D {d0} → {d1}");
    assert!(losses.iter().all(|l| l.g_total.is_finite()));
    assert_eq!(t.iter, 120);
}

#[test]
fn resume_continues_exactly() {
    let _guard = lock();
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path());
    let run = dir.path().join("run");
    let data = Dataset::open(dir.path(), S).unwrap();
    let mut straight = Trainer::new(tiny(), data.clone(), dev()).unwrap();
    let all: Vec<_> = (0..6).map(|_| straight.step()).collect();

    let mut first = Trainer::new(tiny(), data.clone(), dev()).unwrap();
    for _ in 0..3 {
        first.step();
    }
    first.save_checkpoint(&run).unwrap();
    drop(first);
    let mut resumed = Trainer::resume(&run, None, data, dev()).unwrap();
    assert_eq!(resumed.iter, 3);
    let rest: Vec<_> = (0..3).map(|_| resumed.step()).collect();
    assert_eq!(
        &all[3..],
        &rest[..],
        "resumed losses differ from the uninterrupted run"
    );
    assert!(run.join("generator.bpk").is_file() && run.join("generator.json").is_file());
}

#[test]
fn save_then_load_gives_identical_outputs() {
    let _guard = lock();
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny();
    let d = Device::flex();
    let g = Generator::new(&cfg.model, InitType::Normal, 0.3, &d);
    let p = dir.path().join("g.bpk");
    save_module(&g, &p).unwrap();
    // A differently initialised net, then loaded: outputs must be identical.
    d.seed(999);
    let other = Generator::new(&cfg.model, InitType::Normal, 0.3, &d);
    let x = burn::tensor::Tensor::<4>::random(
        [1, 1, S, S],
        burn::tensor::Distribution::Normal(0.0, 1.0),
        &d,
    );
    let before: Vec<f32> = other
        .forward(x.clone())
        .into_data()
        .try_into_vec_as::<f32>()
        .unwrap();
    let loaded = load_module(other, &p).unwrap();
    let want: Vec<f32> = g
        .forward(x.clone())
        .into_data()
        .try_into_vec_as::<f32>()
        .unwrap();
    let got: Vec<f32> = loaded
        .forward(x)
        .into_data()
        .try_into_vec_as::<f32>()
        .unwrap();
    assert_eq!(want, got);
    assert_ne!(before, want, "the fresh net should differ before loading");
    // A bad file is an error naming it, not a panic.
    std::fs::write(dir.path().join("bad.bpk"), b"nope").unwrap();
    let err = load_module(loaded, &dir.path().join("bad.bpk"))
        .err()
        .unwrap();
    assert!(err.to_string().contains("bad.bpk"), "{err}");
}

/// The dataset of `write_dataset` plus `pairedB/` (the clean room of every erroneous map).
fn write_paired_dataset(root: &Path) {
    write_dataset(root);
    let p = root.join("pairedB");
    std::fs::create_dir_all(&p).unwrap();
    for dir in ["trainB", "testB"] {
        for e in std::fs::read_dir(root.join(dir)).unwrap() {
            let e = e.unwrap().path();
            std::fs::copy(&e, p.join(e.file_name().unwrap())).unwrap();
        }
    }
}

#[test]
fn validation_scores_held_out_maps_against_their_paired_truth() {
    let _guard = lock();
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path());
    // testB/ holds an independent crop under the same name: it must not be taken as the truth.
    let elsewhere = room(2, 2, 12, 12);
    std::fs::write(
        dir.path().join("testB/m4.png"),
        encode_png(S, S, &elsewhere).unwrap(),
    )
    .unwrap();
    let data = Dataset::open(dir.path(), S).unwrap();
    assert_eq!(data.test_pairs.len(), 1);
    assert_eq!(data.test_pairs[0].1.data, room(4, 12, 28, 19));
    // Untrained: the input, the damaged truth, still shares most of its walls with it.
    let ev = Trainer::new(tiny(), data, dev()).unwrap().evaluate();
    assert_eq!(ev.maps, 1);
    assert!(ev.input.card.wall_f1_2 > 0.5, "{:?}", ev.input);
    assert!(ev.input.wall_iou > 0.2, "{:?}", ev.input);
    assert!(ev.input.card.false_walls < 0.5, "{:?}", ev.input);
}

#[test]
fn paired_term_is_trained_and_logged() {
    let _guard = lock();
    let dir = tempfile::tempdir().unwrap();
    write_paired_dataset(dir.path());
    let data = Dataset::open(dir.path(), S).unwrap();
    assert_eq!(data.train_pairs.iter().filter(|p| p.is_some()).count(), 4);
    let cfg = GanConfig {
        lambda_paired: 10.0,
        paired_wall_weight: 4.0,
        ..tiny()
    };
    let mut t = Trainer::new(cfg, data.clone(), dev()).unwrap();
    let before = t.evaluate();
    let losses: Vec<_> = (0..120).map(|_| t.step()).collect();
    let (p0, p1) = first_and_last_ten(&losses, |l| l.paired);
    assert!(p0 > 0.0 && p1 < 0.7 * p0, "paired L1 {p0} → {p1}");
    // The held-out room gets closer to its truth than the untrained net's output.
    let after = t.evaluate();
    assert!(
        after.output.accuracy > before.output.accuracy,
        "held-out accuracy {} → {}",
        before.output.accuracy,
        after.output.accuracy
    );

    // The wall-tolerant variant (max-pooled recall term) trains too.
    let cfg = GanConfig {
        lambda_paired: 10.0,
        paired_wall_weight: 4.0,
        paired_tolerance: 1,
        ..tiny()
    };
    let mut t = Trainer::new(cfg, data, dev()).unwrap();
    let losses: Vec<_> = (0..120).map(|_| t.step()).collect();
    let (p0, p1) = first_and_last_ten(&losses, |l| l.paired);
    assert!(
        p0 > 0.0 && p1 < 0.7 * p0,
        "tolerant paired loss {p0} → {p1}"
    );

    // Without pairs, a paired config is refused with a message naming the folder.
    let bare = tempfile::tempdir().unwrap();
    write_dataset(bare.path());
    let data = Dataset::open(bare.path(), S).unwrap();
    let cfg = GanConfig {
        lambda_paired: 1.0,
        ..tiny()
    };
    let err = Trainer::new(cfg, data, dev()).err().unwrap().to_string();
    assert!(err.contains("pairedB") && err.contains("trainA"), "{err}");
}

#[test]
fn supervised_only_run_skips_d_and_nce() {
    let _guard = lock();
    let dir = tempfile::tempdir().unwrap();
    write_paired_dataset(dir.path());
    let data = Dataset::open(dir.path(), S).unwrap();
    let cfg = GanConfig {
        lambda_gan: 0.0,
        lambda_nce: 0.0,
        lambda_paired: 10.0,
        paired_wall_weight: 4.0,
        nce_idt: false,
        ..tiny()
    };
    let mut t = Trainer::new(cfg.clone(), data, dev()).unwrap();
    let d_before = dir.path().join("d_before.bpk");
    save_module(&t.d, &d_before).unwrap();
    let losses: Vec<_> = (0..120).map(|_| t.step()).collect();
    assert!(
        losses
            .iter()
            .all(|l| l.d == 0.0 && l.g_gan == 0.0 && l.nce_x == 0.0 && l.nce_y == 0.0),
        "D and NCE terms must be skipped: {:?}",
        losses[0]
    );
    let (p0, p1) = first_and_last_ten(&losses, |l| l.paired);
    assert!(p0 > 0.0 && p1 < 0.7 * p0, "paired L1 {p0} → {p1}");
    assert!(losses.iter().all(|l| l.g_total == l.paired));
    // D is never stepped.
    let d_after = dir.path().join("d_after.bpk");
    save_module(&t.d, &d_after).unwrap();
    assert_eq!(
        std::fs::read(&d_before).unwrap(),
        std::fs::read(&d_after).unwrap()
    );

    // Every weight at 0 is refused, naming the keys.
    let none = GanConfig {
        lambda_paired: 0.0,
        ..cfg.clone()
    };
    let err = none.validate().unwrap_err();
    assert!(
        err.contains("lambda_gan") && err.contains("lambda_paired"),
        "{err}"
    );

    // A warm-up: the paired term alone for 20 iterations, then CUT's losses join.
    let warm = GanConfig {
        lambda_gan: 1.0,
        lambda_nce: 1.0,
        nce_idt: true,
        supervised_iters: 20,
        ..cfg
    };
    let data = Dataset::open(dir.path(), S).unwrap();
    let mut t = Trainer::new(warm.clone(), data, dev()).unwrap();
    let losses: Vec<_> = (0..30).map(|_| t.step()).collect();
    for l in &losses[..20] {
        assert!(
            l.d == 0.0 && l.g_gan == 0.0 && l.nce_x == 0.0 && l.nce_y == 0.0,
            "{l:?}"
        );
        assert!(l.paired > 0.0 && l.g_total == l.paired, "{l:?}");
    }
    for l in &losses[20..] {
        assert!(
            l.d > 0.0 && l.g_gan > 0.0 && l.nce_x > 0.0 && l.nce_y > 0.0,
            "{l:?}"
        );
    }
    let err = GanConfig {
        lambda_paired: 0.0,
        ..warm
    }
    .validate()
    .unwrap_err();
    assert!(err.contains("supervised_iters"), "{err}");
}

/// Issue 29: `--resume` with another network's optimizer state (or a damaged one) is refused
/// by name, and a non-finite loss is seen.
#[test]
fn resume_refuses_a_wrong_or_damaged_optimizer_file() {
    let _guard = lock();
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path());
    let run = dir.path().join("run");
    let data = Dataset::open(dir.path(), S).unwrap();
    let mut t = Trainer::new(tiny(), data.clone(), dev()).unwrap();
    t.step();
    t.save_checkpoint(&run).unwrap();
    drop(t);
    let ck = run.join("checkpoint");
    let good = std::fs::read(ck.join("optim_g.bpk")).unwrap();
    // The discriminator's optimizer state in the generator's place.
    std::fs::copy(ck.join("optim_d.bpk"), ck.join("optim_g.bpk")).unwrap();
    let e = Trainer::resume(&run, None, data.clone(), dev())
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("optim_g.bpk") && e.contains("another network"),
        "{e}"
    );
    // One flipped bit.
    let mut bad = good.clone();
    bad[good.len() / 3] ^= 4;
    std::fs::write(ck.join("optim_g.bpk"), &bad).unwrap();
    let e = Trainer::resume(&run, None, data.clone(), dev())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("optim_g.bpk") && e.contains("damaged"), "{e}");
    std::fs::write(ck.join("optim_g.bpk"), &good).unwrap();
    assert_eq!(Trainer::resume(&run, None, data, dev()).unwrap().iter, 1);
}

#[test]
fn an_extreme_learning_rate_is_refused_and_a_non_finite_loss_is_flagged() {
    let _guard = lock();
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path());
    let data = Dataset::open(dir.path(), S).unwrap();
    let cfg = GanConfig { lr: 1e30, ..tiny() };
    let err = Trainer::new(cfg, data, dev()).err().unwrap().to_string();
    assert!(err.contains("lr"), "{err}");
    let ok = gan::StepLosses::default();
    assert!(ok.all_finite());
    let nan = gan::StepLosses {
        g_total: f32::NAN,
        ..gan::StepLosses::default()
    };
    assert!(!nan.all_finite());
}

/// A time channel beside every erroneous map of `root`: first observed left to right.
fn write_time_channels(root: &Path) {
    for split in ["trainA", "testA"] {
        let dst = root.join(format!("{split}_time"));
        std::fs::create_dir_all(&dst).unwrap();
        for e in std::fs::read_dir(root.join(split)).unwrap() {
            let e = e.unwrap().path();
            let meta = ogm::GridMeta::new(S, S, 0.05, ogm::Pose2::default());
            let t = (0..S * S)
                .map(|i| (i % S) as f32 / (S - 1) as f32)
                .collect();
            let g = ogm::ProbGrid::from_vec(meta, t).unwrap();
            let p = dst.join(e.file_name().unwrap());
            std::fs::write(&p, ogm::io::encode_time_png(&p, &g).unwrap()).unwrap();
        }
    }
}

#[test]
fn time_channel_is_loaded_trained_with_dropout_and_optional_at_cleaning() {
    let _guard = lock();
    let dir = tempfile::tempdir().unwrap();
    write_paired_dataset(dir.path());
    write_time_channels(dir.path());
    let data = Dataset::open(dir.path(), S).unwrap();
    // Loaded as features: 1 for the first scan down to 0.1 for the last.
    let t = data.train_a[0].time.as_ref().expect("trainA_time/ is read");
    assert!(
        (t[0] - 1.0).abs() < 1e-3 && (t[S - 1] - 0.1).abs() < 1e-3,
        "{} {}",
        t[0],
        t[S - 1]
    );
    assert!(data.test_a[0].time.is_some());
    let mut cfg = GanConfig {
        lambda_paired: 10.0,
        time_dropout: 0.5,
        ..tiny()
    };
    cfg.model.time_channel = true;
    let mut t = Trainer::new(cfg.clone(), data, dev()).unwrap();
    let losses: Vec<_> = (0..40).map(|_| t.step()).collect();
    assert!(losses.iter().all(|l| l.all_finite()), "{:?}", losses.last());
    assert!(
        losses.iter().all(|l| l.nce_x > 0.0 && l.d > 0.0),
        "CUT's terms ran"
    );
    let run = dir.path().join("run");
    std::fs::create_dir_all(&run).unwrap();
    t.save_checkpoint(&run).unwrap();
    let c = gan::Cleaner::load(&run.join("generator.bpk"), &Device::flex()).unwrap();
    assert!(c.model().time_channel);
    // The channel changes the output; a map without one (zeros) still cleans.
    let map = room(4, 12, 28, 19);
    let time: Vec<f32> = (0..S * S)
        .map(|i| 1.0 - 0.9 * (i % S) as f32 / 31.0)
        .collect();
    let with = c.translate_batch_with_time(&[(&map, Some(&time))]);
    let without = c.translate_batch(&[&map]);
    assert_eq!((with[0].len(), without[0].len()), (S * S, S * S));
    let diff: f32 = with[0]
        .iter()
        .zip(&without[0])
        .map(|(a, b)| (a - b).abs())
        .sum();
    assert!(diff > 1e-3, "the time channel reaches the output ({diff})");
    let meta = ogm::GridMeta::new(S, S, 0.05, ogm::Pose2::default());
    let grid = ogm::TrinaryGrid::from_vec(
        meta,
        map.iter().map(|&v| ogm::Cell::from_tensor(v)).collect(),
    )
    .unwrap();
    let plain = c.clean(&grid);
    assert_eq!((plain.width(), plain.height()), (S, S));
    assert!(
        plain.counts().1 > 0,
        "free space survives cleaning without a channel"
    );
    // A time channel of another size is not used (the same result as none).
    let other = ogm::ProbGrid::new(
        ogm::GridMeta::new(S + 1, S, 0.05, ogm::Pose2::default()),
        0.5,
    );
    assert_eq!(c.clean_timed(&grid, Some(&other)).data(), plain.data());
    // A dropout that is not a probability is refused, naming the key.
    let bad = GanConfig {
        time_dropout: 1.5,
        ..cfg
    };
    let err = bad.validate().unwrap_err();
    assert!(err.contains("time_dropout"), "{err}");
}
