//! The Burn port of pytorch-fid's Inception against pytorch-fid itself
//! (fixture from `scripts/inception_fixture.py`: hash weights, grey map PNGs, 2048-d features).
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::path::PathBuf;

use gan::eval::inception::resize_bilinear;
use gan::eval::{FEATURE_DIM, FidInception, GrayImage, HashWeights, PthWeights, WeightSource};
use serde_json::Value;

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/inception")
}

fn fixture() -> Value {
    let text = std::fs::read_to_string(dir().join("features.json")).expect("fixture present");
    serde_json::from_str(&text).expect("fixture parses")
}

fn load_gray(name: &str) -> (usize, usize, Vec<u8>) {
    let img = image::open(dir().join(name)).expect("png").to_luma8();
    (img.width() as usize, img.height() as usize, img.into_raw())
}

/// Max |rust − torch| / max(1, |torch|) over all images and features.
fn compare_with_fixture(net: &FidInception) -> f64 {
    let fx = fixture();
    let names: Vec<String> = fx["images"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    let imgs: Vec<(usize, usize, Vec<u8>)> = names.iter().map(|n| load_gray(n)).collect();
    let views: Vec<GrayImage> = imgs
        .iter()
        .map(|(w, h, p)| GrayImage {
            width: *w,
            height: *h,
            pixels: p,
        })
        .collect();
    let got = net.features_gray(&views).unwrap();
    assert_eq!(got.len(), names.len());
    let mut worst = 0.0f64;
    for (g, want) in got.iter().zip(fx["features"].as_array().unwrap()) {
        let want = want.as_array().unwrap();
        assert_eq!(g.len(), FEATURE_DIM);
        assert_eq!(want.len(), FEATURE_DIM);
        for (a, b) in g.iter().zip(want) {
            let b = b.as_f64().unwrap();
            worst = worst.max((*a as f64 - b).abs() / b.abs().max(1.0));
        }
    }
    worst
}

#[test]
fn features_match_pytorch_fid_to_1e4() {
    let net = FidInception::load(&HashWeights::new(0), &gan::default_device()).unwrap();
    let worst = compare_with_fixture(&net);
    eprintln!("max relative deviation from pytorch-fid: {worst:.3e}");
    assert!(worst < 1e-4, "features deviate from pytorch-fid by {worst}");
    // A different seed gives different features, so the comparison can fail.
    let other = FidInception::load(&HashWeights::new(1), &gan::default_device()).unwrap();
    assert!(compare_with_fixture(&other) > 1e-2);
}

/// Records what the network asks for.
struct Recording {
    inner: HashWeights,
    asked: RefCell<BTreeMap<String, Vec<usize>>>,
}

impl WeightSource for Recording {
    fn tensor(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>, gan::eval::EvalError> {
        self.asked
            .borrow_mut()
            .insert(name.to_string(), shape.to_vec());
        self.inner.tensor(name, shape)
    }
    fn describe(&self) -> String {
        "recording".into()
    }
}

#[test]
fn reads_exactly_pytorch_fids_state_dict_keys() {
    let rec = Recording {
        inner: HashWeights::new(0),
        asked: RefCell::new(BTreeMap::new()),
    };
    FidInception::load(&rec, &gan::default_device()).unwrap();
    let fx = fixture();
    let mut expected = BTreeMap::new();
    for (k, v) in fx["keys"].as_object().unwrap() {
        // The classifier and BN step counters do not feed pool3.
        if k.starts_with("fc.") || k.ends_with("num_batches_tracked") {
            continue;
        }
        let shape: Vec<usize> = v
            .as_array()
            .unwrap()
            .iter()
            .map(|d| d.as_u64().unwrap() as usize)
            .collect();
        expected.insert(k.clone(), shape);
    }
    assert_eq!(expected.len(), 94 * 5, "94 BasicConv2d blocks");
    assert_eq!(*rec.asked.borrow(), expected);
}

#[test]
fn pth_reader_gives_the_hash_weights_bit_for_bit() {
    let hw = HashWeights::new(0);
    for file in ["conv1a_zip.pth", "conv1a_legacy.pth"] {
        let pth = PthWeights::open(&dir().join(file)).unwrap();
        let mut keys: Vec<&str> = pth.keys().collect();
        keys.sort();
        assert_eq!(keys.len(), 6, "{file}: {keys:?}"); // conv.weight + 4 bn + num_batches_tracked
        for (name, shape) in [
            ("Conv2d_1a_3x3.conv.weight", vec![32, 3, 3, 3]),
            ("Conv2d_1a_3x3.bn.weight", vec![32]),
            ("Conv2d_1a_3x3.bn.bias", vec![32]),
            ("Conv2d_1a_3x3.bn.running_mean", vec![32]),
            ("Conv2d_1a_3x3.bn.running_var", vec![32]),
        ] {
            let got = pth.tensor(name, &shape).unwrap();
            let want = hw.values(name, &shape);
            assert_eq!(
                got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                want.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                "{file}: {name}"
            );
        }
        // Wrong shape and missing keys are errors naming the file and key.
        let e = pth.tensor("Conv2d_1a_3x3.bn.bias", &[64]).unwrap_err();
        assert!(
            e.to_string().contains(file) && e.to_string().contains("[64]"),
            "{e}"
        );
        let e = FidInception::load(&pth, &gan::default_device()).unwrap_err();
        assert!(e.to_string().contains("Conv2d_2a_3x3.conv.weight"), "{e}");
    }
    let e = PthWeights::open(&dir().join("map0.png"))
        .err()
        .expect("not a pth");
    assert!(e.to_string().contains("map0.png"), "{e}");
}

/// With `GANSLAM_INCEPTION_PTH` pointing at the full random state dict the fixture script
/// writes (`--pth`), the whole checkpoint path is checked end to end.
#[test]
fn full_checkpoint_matches_when_available() {
    let Ok(p) = std::env::var("GANSLAM_INCEPTION_PTH") else {
        eprintln!(
            "skipped: set GANSLAM_INCEPTION_PTH to the .pth from scripts/inception_fixture.py --pth"
        );
        return;
    };
    let pth = PthWeights::open(std::path::Path::new(&p)).unwrap();
    let net = FidInception::load(&pth, &gan::default_device()).unwrap();
    let worst = compare_with_fixture(&net);
    assert!(worst < 1e-4, "{worst}");
}

#[test]
fn bilinear_resize_is_half_pixel() {
    // 2 → 4: sources −0.25 (clamped to 0), 0.25, 0.75, 1.25 (clamped index).
    let out = resize_bilinear(&[0.0, 4.0], 2, 1, 4, 1);
    assert_eq!(out, vec![0.0, 1.0, 3.0, 4.0]);
    let img: Vec<f32> = (0..12).map(|v| v as f32).collect();
    assert_eq!(resize_bilinear(&img, 4, 3, 4, 3), img);
    // 4 → 2 averages pairs.
    assert_eq!(
        resize_bilinear(&[0.0, 2.0, 4.0, 6.0], 4, 1, 2, 1),
        vec![1.0, 5.0]
    );
}
