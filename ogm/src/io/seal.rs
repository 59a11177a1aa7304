//! A checksum trailer for weight files (`.bpk`): the payload's CRC-32 and a fingerprint of the
//! network it was written for, so a damaged file or another network's file is refused by name
//! before any byte of it is decoded.
//!
//! Layout: `payload ‖ "GSLMSEAL" ‖ payload_len u64 LE ‖ crc32(payload) u32 LE ‖ crc32(tag) u32 LE`.
//! The payload is the file as written before (burnpack), byte for byte.
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"GSLMSEAL";
/// Bytes the trailer adds to a payload.
pub const SEAL_LEN: usize = 8 + 8 + 4 + 4;

/// Why a sealed file is refused. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum SealError {
    #[error("{}: no checksum trailer (not a ganslam weight file, truncated, or written by an older version)", path.display())]
    Missing { path: PathBuf },
    #[error("{}: damaged: checksum {found:08x} of its {len} payload bytes, expected {expected:08x}", path.display())]
    Damaged {
        path: PathBuf,
        len: u64,
        found: u32,
        expected: u32,
    },
    #[error("{}: written for another network (fingerprint {found:08x}, this one is `{tag}` = {expected:08x})", path.display())]
    OtherNetwork {
        path: PathBuf,
        tag: String,
        found: u32,
        expected: u32,
    },
}

/// `payload` with its trailer for a network described by `tag` (e.g. `Generator/11378049`).
pub fn seal(payload: &[u8], tag: &str) -> Vec<u8> {
    let mut out = Vec::with_capacity(payload.len() + SEAL_LEN);
    out.extend_from_slice(payload);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(payload).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(tag.as_bytes()).to_le_bytes());
    out
}

/// The payload of a sealed file, checked against its trailer and against `tag`.
pub fn unseal<'a>(bytes: &'a [u8], tag: &str, path: &Path) -> Result<&'a [u8], SealError> {
    let missing = || SealError::Missing {
        path: path.to_path_buf(),
    };
    let split = bytes.len().checked_sub(SEAL_LEN).ok_or_else(missing)?;
    let (payload, trailer) = bytes.split_at(split);
    if &trailer[..8] != MAGIC {
        return Err(missing());
    }
    let word = |r: std::ops::Range<usize>| -> [u8; 4] {
        let mut w = [0u8; 4];
        w.copy_from_slice(&trailer[r]);
        w
    };
    let mut len = [0u8; 8];
    len.copy_from_slice(&trailer[8..16]);
    let len = u64::from_le_bytes(len);
    let expected = u32::from_le_bytes(word(16..20));
    let found = crc32fast::hash(payload);
    if len != payload.len() as u64 || found != expected {
        return Err(SealError::Damaged {
            path: path.to_path_buf(),
            len: payload.len() as u64,
            found,
            expected,
        });
    }
    let stored_tag = u32::from_le_bytes(word(20..24));
    let want_tag = crc32fast::hash(tag.as_bytes());
    if stored_tag != want_tag {
        return Err(SealError::OtherNetwork {
            path: path.to_path_buf(),
            tag: tag.to_string(),
            found: stored_tag,
            expected: want_tag,
        });
    }
    Ok(payload)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_every_single_bit_flip_is_caught() {
        let payload: Vec<u8> = (0..200u32).map(|i| (i * 37 % 251) as u8).collect();
        let sealed = seal(&payload, "Net/123");
        let p = Path::new("w.bpk");
        assert_eq!(unseal(&sealed, "Net/123", p).unwrap(), &payload[..]);
        for bit in 0..sealed.len() * 8 {
            let mut b = sealed.clone();
            b[bit / 8] ^= 1 << (bit % 8);
            assert!(
                unseal(&b, "Net/123", p).is_err(),
                "flip of bit {bit} accepted"
            );
        }
    }

    #[test]
    fn another_network_truncation_and_legacy_files_are_refused_by_name() {
        let sealed = seal(b"weights", "Generator/10");
        let p = Path::new("models/g.bpk");
        let e = unseal(&sealed, "Discriminator/10", p).unwrap_err();
        assert!(matches!(e, SealError::OtherNetwork { .. }), "{e}");
        assert!(e.to_string().contains("models/g.bpk"), "{e}");
        let e = unseal(&sealed[..sealed.len() - 1], "Generator/10", p).unwrap_err();
        assert!(matches!(e, SealError::Missing { .. }), "{e}");
        assert!(matches!(
            unseal(b"weights", "Generator/10", p),
            Err(SealError::Missing { .. })
        ));
    }
}
