//! The shipped generator carries its checksum trailer, loads, and its payload is the very file
//! trained before the trailer existed (so it cleans byte for byte as before); damaged copies and
//! another network's weights are refused by name (issue 29).
use std::path::Path;

use burn::tensor::Device;
use gan::{Generator, InitType, ModelConfig};

fn shipped() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/cpu-small/generator.bpk")
}

/// Length and CRC-32 of `models/cpu-small/generator.bpk` before it was sealed.
const PAYLOAD: (usize, u32) = (1_376_260, 0x753f_8b67);

#[test]
fn shipped_generator_is_sealed_over_the_unchanged_payload() {
    let bytes = std::fs::read(shipped()).unwrap();
    assert_eq!(bytes.len(), PAYLOAD.0 + ogm::io::SEAL_LEN);
    let payload = &bytes[..PAYLOAD.0];
    assert_eq!(crc32(payload), PAYLOAD.1);
    let dev = Device::flex();
    let c = gan::Cleaner::load(&shipped(), &dev).unwrap();
    let json: ModelConfig =
        serde_json::from_str(&std::fs::read_to_string(shipped().with_extension("json")).unwrap())
            .unwrap();
    assert_eq!(c.model(), &json);
}

#[test]
fn damaged_copies_and_another_networks_file_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(shipped()).unwrap();
    let json = shipped().with_extension("json");
    let dev = Device::flex();
    for (i, at) in [10usize, bytes.len() / 2, bytes.len() - 3]
        .into_iter()
        .enumerate()
    {
        let p = dir.path().join(format!("flip{i}.bpk"));
        let mut b = bytes.clone();
        b[at] ^= 0x10;
        std::fs::write(&p, &b).unwrap();
        std::fs::copy(&json, p.with_extension("json")).unwrap();
        let e = gan::Cleaner::load(&p, &dev).err().unwrap().to_string();
        assert!(e.contains(&format!("flip{i}.bpk")), "{e}");
    }
    // The same file read as a generator of another shape.
    let text = std::fs::read_to_string(&json).unwrap();
    let mut model: ModelConfig = serde_json::from_str(&text).unwrap();
    model.n_blocks += 1;
    let other = Generator::new(&model, InitType::Xavier, 0.02, &dev);
    let e = gan::train::load_module(other, &shipped())
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("another network") && e.contains("generator.bpk"),
        "{e}"
    );
}

fn crc32(b: &[u8]) -> u32 {
    // The trailer's own checksum of this payload, recomputed through the public API.
    let sealed = ogm::io::seal(b, "");
    let n = sealed.len();
    u32::from_le_bytes([sealed[n - 8], sealed[n - 7], sealed[n - 6], sealed[n - 5]])
}
