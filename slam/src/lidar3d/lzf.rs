//! LZF decompression (liblzf format, as used by PCL's `binary_compressed` PCD files).
//!
//! A stream is a sequence of runs. A control byte `c < 32` starts a literal run of `c + 1`
//! bytes. Otherwise it is a back reference: length `(c >> 5) + 2` (with `7` meaning "add the
//! next byte"), offset `((c & 31) << 8) + next byte + 1` bytes back in the output.

/// Decompresses `input` into exactly `expected_len` bytes; errors say what was malformed.
pub fn decompress(input: &[u8], expected_len: usize) -> Result<Vec<u8>, String> {
    let mut out: Vec<u8> = Vec::with_capacity(expected_len);
    let mut ip = 0usize;
    while ip < input.len() {
        let ctrl = input[ip] as usize;
        ip += 1;
        if ctrl < 32 {
            let len = ctrl + 1;
            let end = ip + len;
            let Some(lit) = input.get(ip..end) else {
                return Err(format!(
                    "LZF literal run of {len} bytes at input offset {} runs past the end ({} bytes)",
                    ip - 1,
                    input.len()
                ));
            };
            out.extend_from_slice(lit);
            ip = end;
        } else {
            let mut len = ctrl >> 5;
            if len == 7 {
                let Some(&extra) = input.get(ip) else {
                    return Err("LZF back reference truncated (missing length byte)".into());
                };
                len += extra as usize;
                ip += 1;
            }
            len += 2;
            let Some(&low) = input.get(ip) else {
                return Err("LZF back reference truncated (missing offset byte)".into());
            };
            ip += 1;
            let back = ((ctrl & 0x1f) << 8) + low as usize + 1;
            if back > out.len() {
                return Err(format!(
                    "LZF back reference {back} bytes before output offset {}",
                    out.len()
                ));
            }
            // Byte by byte: the source may overlap the bytes being written (run-length case).
            let start = out.len() - back;
            for k in 0..len {
                let b = out[start + k];
                out.push(b);
            }
        }
        if out.len() > expected_len {
            return Err(format!(
                "LZF output exceeds the declared {expected_len} bytes"
            ));
        }
    }
    if out.len() != expected_len {
        return Err(format!(
            "LZF output has {} bytes, header declared {expected_len}",
            out.len()
        ));
    }
    Ok(out)
}

/// Minimal LZF compressor (greedy, 3-byte hash), used to write `binary_compressed` PCD test
/// fixtures; the output is valid liblzf input.
pub fn compress(input: &[u8]) -> Vec<u8> {
    const HLOG: usize = 14;
    let mut table = vec![usize::MAX; 1 << HLOG];
    let mut out = Vec::with_capacity(input.len() + input.len() / 16 + 8);
    let mut lit: Vec<u8> = Vec::new();
    let flush = |lit: &mut Vec<u8>, out: &mut Vec<u8>| {
        for chunk in lit.chunks(32) {
            out.push((chunk.len() - 1) as u8);
            out.extend_from_slice(chunk);
        }
        lit.clear();
    };
    let mut ip = 0usize;
    while ip < input.len() {
        if ip + 2 < input.len() {
            let h = ((input[ip] as usize) << 16
                | (input[ip + 1] as usize) << 8
                | input[ip + 2] as usize)
                .wrapping_mul(2654435761)
                >> 8
                & ((1 << HLOG) - 1);
            let cand = table[h];
            table[h] = ip;
            if cand != usize::MAX && ip - cand <= 8192 && input[cand..cand + 3] == input[ip..ip + 3]
            {
                let mut len = 3;
                let max_len = (input.len() - ip).min(264);
                while len < max_len && input[cand + len] == input[ip + len] {
                    len += 1;
                }
                flush(&mut lit, &mut out);
                let off = ip - cand - 1;
                let l = len - 2;
                if l < 7 {
                    out.push(((l << 5) | (off >> 8)) as u8);
                } else {
                    out.push(((7 << 5) | (off >> 8)) as u8);
                    out.push((l - 7) as u8);
                }
                out.push((off & 0xff) as u8);
                ip += len;
                continue;
            }
        }
        lit.push(input[ip]);
        ip += 1;
    }
    flush(&mut lit, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_with_overlapping_references() {
        let mut data = b"abcabcabcabcabcabc_xyz".to_vec();
        data.extend(std::iter::repeat_n(7u8, 600));
        data.extend((0..1000u32).map(|i| (i * 31 % 251) as u8));
        let c = compress(&data);
        assert!(c.len() < data.len());
        assert_eq!(decompress(&c, data.len()).unwrap(), data);
    }

    #[test]
    fn known_stream() {
        // literal "ab", then back reference len 4 offset 2 -> "ababab"
        let stream = [1u8, b'a', b'b', (2 << 5), 1];
        assert_eq!(decompress(&stream, 6).unwrap(), b"ababab");
        assert!(decompress(&stream, 7).is_err());
        assert!(decompress(&stream[..4], 6).is_err());
        assert!(decompress(&[0x20, 5], 2).is_err());
    }
}
