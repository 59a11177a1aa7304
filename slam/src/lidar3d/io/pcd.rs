//! PCD v0.7 clouds (ascii, binary, binary_compressed).
use std::path::Path;

use super::header::{Scalar, split_header};
use super::{CloudError, fmt_err};
use crate::lidar3d::{Point, lzf};

struct PcdField {
    name: String,
    ty: Scalar,
    count: usize,
}

/// PCD v0.7 (`DATA ascii | binary | binary_compressed`).
pub fn parse_pcd(bytes: &[u8], path: &Path) -> Result<Vec<Point>, CloudError> {
    let (lines, body) = split_header(bytes, path, |l| l.starts_with("DATA"), "PCD")?;
    let mut names: Vec<String> = Vec::new();
    let mut sizes: Vec<usize> = Vec::new();
    let mut types: Vec<String> = Vec::new();
    let mut counts: Vec<usize> = Vec::new();
    let mut width = None;
    let mut height = 1usize;
    let mut npoints = None;
    let mut data_kind = "";
    for (i, line) in lines.iter().enumerate() {
        let lineno = i + 1;
        let tok: Vec<&str> = line.split_whitespace().collect();
        let Some(&key) = tok.first() else { continue };
        if key.starts_with('#') {
            continue;
        }
        let rest = &tok[1..];
        let nums = || -> Result<Vec<usize>, CloudError> {
            rest.iter()
                .map(|t| t.parse::<usize>())
                .collect::<Result<_, _>>()
                .map_err(|_| {
                    fmt_err(
                        path,
                        format!(
                            "PCD header line {lineno} ({key}): expected integers, got '{line}'"
                        ),
                    )
                })
        };
        match key {
            "FIELDS" => names = rest.iter().map(|s| s.to_string()).collect(),
            "SIZE" => sizes = nums()?,
            "TYPE" => types = rest.iter().map(|s| s.to_string()).collect(),
            "COUNT" => counts = nums()?,
            "WIDTH" => width = nums()?.first().copied(),
            "HEIGHT" => height = nums()?.first().copied().unwrap_or(1),
            "POINTS" => npoints = nums()?.first().copied(),
            "DATA" => data_kind = rest.first().copied().unwrap_or(""),
            _ => {}
        }
    }
    if counts.is_empty() {
        counts = vec![1; names.len()];
    }
    if names.is_empty()
        || sizes.len() != names.len()
        || types.len() != names.len()
        || counts.len() != names.len()
    {
        return Err(fmt_err(
            path,
            format!(
                "PCD header: FIELDS ({}), SIZE ({}), TYPE ({}) and COUNT ({}) must have the same non-zero length",
                names.len(),
                sizes.len(),
                types.len(),
                counts.len()
            ),
        ));
    }
    let mut fields = Vec::new();
    for i in 0..names.len() {
        if counts[i] == 0 {
            return Err(fmt_err(
                path,
                format!("PCD field '{}': COUNT 0, expected at least 1", names[i]),
            ));
        }
        let ty = Scalar::pcd(&types[i], sizes[i]).ok_or_else(|| {
            fmt_err(
                path,
                format!(
                    "PCD field '{}': unsupported TYPE {} SIZE {}",
                    names[i], types[i], sizes[i]
                ),
            )
        })?;
        fields.push(PcdField {
            name: names[i].clone(),
            ty,
            count: counts[i],
        });
    }
    let n = match (npoints, width) {
        (Some(p), _) => p,
        (None, Some(w)) => w.checked_mul(height).ok_or_else(|| {
            fmt_err(
                path,
                format!("PCD header: WIDTH {w} × HEIGHT {height} overflows"),
            )
        })?,
        _ => return Err(fmt_err(path, "PCD header has neither POINTS nor WIDTH")),
    };
    let axis = |a: &str| {
        fields
            .iter()
            .position(|f| f.name == a)
            .ok_or_else(|| fmt_err(path, format!("PCD has no '{a}' field")))
    };
    let axes = [axis("x")?, axis("y")?, axis("z")?];
    // Byte offset of each field inside one point record.
    let mut offsets = Vec::new();
    let mut stride = 0usize;
    let mut values = 0usize;
    for f in &fields {
        offsets.push(stride);
        stride = f
            .count
            .checked_mul(f.ty.size())
            .and_then(|b| stride.checked_add(b))
            .filter(|&b| b <= 1 << 20)
            .ok_or_else(|| {
                fmt_err(
                    path,
                    format!(
                        "PCD header: field '{}' COUNT {} makes a point record larger than 1 MiB",
                        f.name, f.count
                    ),
                )
            })?;
        values += f.count;
    }
    let data = &bytes[body..];
    check_pcd_points(n, stride, values, data_kind, data.len(), path)?;
    match data_kind {
        "ascii" => {
            let text = std::str::from_utf8(data)
                .map_err(|_| fmt_err(path, "PCD ascii body is not text"))?;
            // Column index of each field's first value.
            let mut col = Vec::new();
            let mut c = 0;
            for f in &fields {
                col.push(c);
                c += f.count;
            }
            let mut points = Vec::with_capacity(n);
            let mut rows = text.lines().filter(|l| !l.trim().is_empty());
            for k in 0..n {
                let Some(row) = rows.next() else {
                    return Err(fmt_err(
                        path,
                        format!("PCD ascii body truncated: POINTS {n}, found {k} rows"),
                    ));
                };
                let tok: Vec<&str> = row.split_whitespace().collect();
                let mut p = [0f32; 3];
                for (j, &a) in axes.iter().enumerate() {
                    let t = tok.get(col[a]).ok_or_else(|| {
                        fmt_err(
                            path,
                            format!(
                                "PCD line {}: expected {c} values, got {} (file truncated?)",
                                lines.len() + k + 1,
                                tok.len()
                            ),
                        )
                    })?;
                    // "nan" parses as f32 NaN: kept, dropped later by the filters.
                    p[j] = t.parse::<f32>().map_err(|_| {
                        fmt_err(
                            path,
                            format!("PCD line {}: '{t}' is not a number", lines.len() + k + 1),
                        )
                    })?;
                }
                points.push(p);
            }
            Ok(points)
        }
        "binary" => {
            let need = n * stride;
            if data.len() < need {
                return Err(fmt_err(
                    path,
                    format!(
                        "PCD binary body has {} bytes, {n} points × {stride} bytes need {need} (file truncated?)",
                        data.len()
                    ),
                ));
            }
            Ok(data[..need]
                .chunks_exact(stride.max(1))
                .map(|rec| {
                    let g = |j: usize| {
                        fields[axes[j]].ty.decode(&rec[offsets[axes[j]]..], false) as f32
                    };
                    [g(0), g(1), g(2)]
                })
                .collect())
        }
        "binary_compressed" => {
            if data.len() < 8 {
                return Err(fmt_err(
                    path,
                    "PCD binary_compressed body shorter than its 8-byte size header",
                ));
            }
            let csize = u32::from_le_bytes([data[0], data[1], data[2], data[3]]) as usize;
            let usize_ = u32::from_le_bytes([data[4], data[5], data[6], data[7]]) as usize;
            let comp = data.get(8..8 + csize).ok_or_else(|| {
                fmt_err(path, format!("PCD binary_compressed: header says {csize} compressed bytes, only {} present (file truncated?)", data.len() - 8))
            })?;
            if usize_ != n * stride {
                return Err(fmt_err(
                    path,
                    format!(
                        "PCD binary_compressed: uncompressed size {usize_} != {n} points × {stride} bytes"
                    ),
                ));
            }
            let raw = lzf::decompress(comp, usize_)
                .map_err(|e| fmt_err(path, format!("PCD binary_compressed: {e}")))?;
            // Column-major: all values of field 0, then field 1, ...
            let mut col_start = Vec::new();
            let mut s = 0;
            for f in &fields {
                col_start.push(s);
                s += f.ty.size() * f.count * n;
            }
            Ok((0..n)
                .map(|k| {
                    let g = |j: usize| {
                        let f = &fields[axes[j]];
                        let o = col_start[axes[j]] + k * f.ty.size() * f.count;
                        f.ty.decode(&raw[o..], false) as f32
                    };
                    [g(0), g(1), g(2)]
                })
                .collect())
        }
        other => Err(fmt_err(
            path,
            format!("PCD DATA '{other}' unsupported (expected ascii, binary or binary_compressed)"),
        )),
    }
}

/// PCD `n` points of `stride` bytes must fit in the body (ascii: two characters per value;
/// binary_compressed: LZF expands at most ~100×), before anything is allocated.
fn check_pcd_points(
    n: usize,
    stride: usize,
    values: usize,
    kind: &str,
    body_len: usize,
    path: &Path,
) -> Result<(), CloudError> {
    let (row, room) = match kind {
        "ascii" => (2 * values.max(1), body_len),
        "binary_compressed" => (stride.max(1), body_len.saturating_mul(100)),
        _ => (stride.max(1), body_len),
    };
    match n.checked_mul(row) {
        Some(b) if b <= room => Ok(()),
        _ => Err(fmt_err(
            path,
            format!(
                "PCD header: POINTS {n} of at least {row} bytes each do not fit in the {body_len}-byte {kind} body"
            ),
        )),
    }
}

/// Writes a PCD with float `x y z` and a `u8 intensity` field (`kind`: ascii, binary or
/// binary_compressed), for tests and tools.
pub fn pcd_bytes(points: &[Point], kind: &str) -> Vec<u8> {
    let n = points.len();
    let mut out = format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 1\nTYPE F F F U\nCOUNT 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {kind}\n"
    )
    .into_bytes();
    match kind {
        "ascii" => {
            for p in points {
                out.extend(format!("{} {} {} 3\n", p[0], p[1], p[2]).bytes());
            }
        }
        "binary" => {
            for p in points {
                for v in p {
                    out.extend_from_slice(&v.to_le_bytes());
                }
                out.push(3);
            }
        }
        _ => {
            let mut raw = Vec::with_capacity(n * 13);
            for j in 0..3 {
                for p in points {
                    raw.extend_from_slice(&p[j].to_le_bytes());
                }
            }
            raw.extend(std::iter::repeat_n(3u8, n));
            let comp = lzf::compress(&raw);
            out.extend_from_slice(&(comp.len() as u32).to_le_bytes());
            out.extend_from_slice(&(raw.len() as u32).to_le_bytes());
            out.extend_from_slice(&comp);
        }
    }
    out
}
