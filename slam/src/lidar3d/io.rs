//! Point-cloud readers: KITTI `.bin`, PLY (ascii / binary little and big endian), PCD (ascii,
//! binary, binary_compressed) and folder sequences with timestamps.
//!
//! Readers return every point as stored (NaNs included: the filters drop non-finite points).
//! Only `x`, `y`, `z` are read; other properties or fields are skipped.

use std::path::{Path, PathBuf};

use super::{Point, lzf};

#[derive(Debug, thiserror::Error)]
pub enum CloudError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {msg}")]
    Format { path: PathBuf, msg: String },
}

fn fmt_err(path: &Path, msg: impl Into<String>) -> CloudError {
    CloudError::Format {
        path: path.to_path_buf(),
        msg: msg.into(),
    }
}

/// Reads a cloud, choosing the format from the extension (`bin`, `ply`, `pcd`).
pub fn read_cloud(path: &Path) -> Result<Vec<Point>, CloudError> {
    let bytes = std::fs::read(path).map_err(|source| CloudError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    match extension(path).as_deref() {
        Some("bin") => parse_kitti_bin(&bytes, path),
        Some("ply") => parse_ply(&bytes, path),
        Some("pcd") => parse_pcd(&bytes, path),
        _ => Err(fmt_err(
            path,
            "unknown point-cloud extension (expected .bin (KITTI), .ply or .pcd)",
        )),
    }
}

fn extension(path: &Path) -> Option<String> {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
}

/// Is this a file [`read_cloud`] can read?
pub fn is_cloud_file(path: &Path) -> bool {
    matches!(extension(path).as_deref(), Some("bin" | "ply" | "pcd"))
}

/// KITTI velodyne: little-endian `f32` records `x y z reflectance`.
pub fn parse_kitti_bin(bytes: &[u8], path: &Path) -> Result<Vec<Point>, CloudError> {
    if !bytes.len().is_multiple_of(16) {
        return Err(fmt_err(
            path,
            format!(
                "KITTI .bin size {} is not a multiple of 16 bytes (float32 x, y, z, reflectance); file truncated?",
                bytes.len()
            ),
        ));
    }
    Ok(bytes
        .chunks_exact(16)
        .map(|c| {
            let f = |o: usize| f32::from_le_bytes([c[o], c[o + 1], c[o + 2], c[o + 3]]);
            [f(0), f(4), f(8)]
        })
        .collect())
}

/// Writes a KITTI `.bin` (reflectance 0).
pub fn kitti_bin_bytes(points: &[Point]) -> Vec<u8> {
    let mut out = Vec::with_capacity(points.len() * 16);
    for p in points {
        for v in [p[0], p[1], p[2], 0.0] {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// Scalar types shared by PLY and PCD.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

impl Scalar {
    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::I64 | Scalar::U64 | Scalar::F64 => 8,
        }
    }

    fn ply(name: &str) -> Option<Scalar> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn pcd(ty: &str, size: usize) -> Option<Scalar> {
        Some(match (ty, size) {
            ("I", 1) => Scalar::I8,
            ("U", 1) => Scalar::U8,
            ("I", 2) => Scalar::I16,
            ("U", 2) => Scalar::U16,
            ("I", 4) => Scalar::I32,
            ("U", 4) => Scalar::U32,
            ("I", 8) => Scalar::I64,
            ("U", 8) => Scalar::U64,
            ("F", 4) => Scalar::F32,
            ("F", 8) => Scalar::F64,
            _ => return None,
        })
    }

    /// Decodes one value; `b` holds at least `size()` bytes.
    fn decode(self, b: &[u8], big_endian: bool) -> f64 {
        macro_rules! get {
            ($t:ty, $n:expr) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                if big_endian {
                    <$t>::from_be_bytes(a) as f64
                } else {
                    <$t>::from_le_bytes(a) as f64
                }
            }};
        }
        match self {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => get!(i16, 2),
            Scalar::U16 => get!(u16, 2),
            Scalar::I32 => get!(i32, 4),
            Scalar::U32 => get!(u32, 4),
            Scalar::I64 => get!(i64, 8),
            Scalar::U64 => get!(u64, 8),
            Scalar::F32 => get!(f32, 4),
            Scalar::F64 => get!(f64, 8),
        }
    }
}

/// Splits off a text header ending with the line that starts with `end` (inclusive);
/// returns (header lines, byte offset of the body).
fn split_header<'a>(
    bytes: &'a [u8],
    path: &Path,
    is_end: impl Fn(&str) -> bool,
    what: &str,
) -> Result<(Vec<&'a str>, usize), CloudError> {
    let mut lines = Vec::new();
    let mut pos = 0usize;
    while pos < bytes.len() {
        let nl = bytes[pos..].iter().position(|&b| b == b'\n');
        let end = nl.map_or(bytes.len(), |n| pos + n);
        let line = std::str::from_utf8(&bytes[pos..end])
            .map_err(|_| {
                fmt_err(
                    path,
                    format!("{what} header line {} is not text", lines.len() + 1),
                )
            })?
            .trim_end_matches('\r');
        pos = nl.map_or(bytes.len(), |n| pos + n + 1);
        let done = is_end(line);
        lines.push(line);
        if done {
            return Ok((lines, pos));
        }
        if lines.len() > 10_000 {
            break;
        }
    }
    Err(fmt_err(
        path,
        format!("{what} header has no end line (file truncated?)"),
    ))
}

#[derive(Debug)]
enum PlyProp {
    Scalar(String, Scalar),
    List(Scalar, Scalar),
}

#[derive(Debug)]
struct PlyElement {
    name: String,
    count: usize,
    props: Vec<PlyProp>,
}

/// PLY with a `vertex` element holding float or double `x`, `y`, `z`.
pub fn parse_ply(bytes: &[u8], path: &Path) -> Result<Vec<Point>, CloudError> {
    if !bytes.starts_with(b"ply") {
        return Err(fmt_err(
            path,
            "not a PLY file (missing 'ply' magic on line 1)",
        ));
    }
    let (lines, body) = split_header(bytes, path, |l| l.trim() == "end_header", "PLY")?;
    let mut format = None;
    let mut elements: Vec<PlyElement> = Vec::new();
    for (i, line) in lines.iter().enumerate().skip(1) {
        let lineno = i + 1;
        let tok: Vec<&str> = line.split_whitespace().collect();
        match tok.first().copied() {
            Some("format") => {
                format = Some(match tok.get(1).copied() {
                    Some("ascii") => 0u8,
                    Some("binary_little_endian") => 1,
                    Some("binary_big_endian") => 2,
                    other => {
                        return Err(fmt_err(
                            path,
                            format!(
                                "PLY header line {lineno}: unknown format {other:?} (expected ascii, binary_little_endian or binary_big_endian)"
                            ),
                        ));
                    }
                })
            }
            Some("element") => {
                let (Some(name), Some(count)) =
                    (tok.get(1), tok.get(2).and_then(|c| c.parse().ok()))
                else {
                    return Err(fmt_err(
                        path,
                        format!("PLY header line {lineno}: expected 'element <name> <count>'"),
                    ));
                };
                elements.push(PlyElement {
                    name: name.to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            Some("property") => {
                let Some(el) = elements.last_mut() else {
                    return Err(fmt_err(
                        path,
                        format!("PLY header line {lineno}: property before any element"),
                    ));
                };
                let bad = || {
                    fmt_err(
                        path,
                        format!("PLY header line {lineno}: cannot parse property '{line}'"),
                    )
                };
                if tok.get(1) == Some(&"list") {
                    let c = tok.get(2).and_then(|t| Scalar::ply(t)).ok_or_else(bad)?;
                    let v = tok.get(3).and_then(|t| Scalar::ply(t)).ok_or_else(bad)?;
                    el.props.push(PlyProp::List(c, v));
                } else {
                    let ty = tok.get(1).and_then(|t| Scalar::ply(t)).ok_or_else(bad)?;
                    let name = tok.get(2).ok_or_else(bad)?;
                    el.props.push(PlyProp::Scalar(name.to_string(), ty));
                }
            }
            _ => {} // comment, obj_info, end_header
        }
    }
    let format = format.ok_or_else(|| fmt_err(path, "PLY header has no 'format' line"))?;
    let vi = elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or_else(|| fmt_err(path, "PLY has no 'vertex' element"))?;
    let find = |axis: &str| {
        elements[vi]
            .props
            .iter()
            .position(|p| matches!(p, PlyProp::Scalar(n, _) if n == axis))
            .ok_or_else(|| fmt_err(path, format!("PLY vertex element has no '{axis}' property")))
    };
    let axes = [find("x")?, find("y")?, find("z")?];
    check_ply_counts(&elements, bytes.len() - body, format == 0, path)?;
    let mut points = Vec::with_capacity(elements[vi].count);
    if format == 0 {
        let text = std::str::from_utf8(&bytes[body..])
            .map_err(|_| fmt_err(path, "PLY ascii body is not text"))?;
        let mut rows = text.lines().filter(|l| !l.trim().is_empty());
        let header_lines = lines.len();
        let mut row_no = 0usize;
        for (ei, el) in elements.iter().enumerate() {
            for n in 0..el.count {
                row_no += 1;
                let Some(row) = rows.next() else {
                    return Err(fmt_err(
                        path,
                        format!(
                            "PLY truncated: element '{}' declares {} rows, found {n}",
                            el.name, el.count
                        ),
                    ));
                };
                let toks: Vec<&str> = row.split_whitespace().collect();
                let line_no = header_lines + row_no;
                // Walk the properties so short (truncated) rows are caught in every element.
                let mut vals = [0f64; 3];
                let mut ti = 0usize;
                for (pi, prop) in el.props.iter().enumerate() {
                    let take = |ti: usize| -> Result<f64, CloudError> {
                        let t = toks.get(ti).ok_or_else(|| {
                            fmt_err(path, format!("PLY line {line_no}: element '{}' row has too few values (file truncated?)", el.name))
                        })?;
                        t.parse::<f64>().map_err(|_| {
                            fmt_err(path, format!("PLY line {line_no}: '{t}' is not a number"))
                        })
                    };
                    match prop {
                        PlyProp::Scalar(..) => {
                            let v = take(ti)?;
                            if ei == vi
                                && let Some(k) = axes.iter().position(|&a| a == pi)
                            {
                                vals[k] = v;
                            }
                            ti += 1;
                        }
                        PlyProp::List(..) => {
                            let cnt = take(ti)?;
                            if !(0.0..=1e7).contains(&cnt) {
                                return Err(fmt_err(
                                    path,
                                    format!("PLY line {line_no}: list length {cnt} is invalid"),
                                ));
                            }
                            ti += 1 + cnt as usize;
                            if ti > toks.len() {
                                take(ti - 1)?;
                            }
                        }
                    }
                }
                if ei == vi {
                    points.push([vals[0] as f32, vals[1] as f32, vals[2] as f32]);
                }
            }
        }
        return Ok(points);
    }
    let big = format == 2;
    let data = &bytes[body..];
    let mut pos = 0usize;
    let truncated = |el: &PlyElement, n: usize| {
        fmt_err(
            path,
            format!(
                "PLY binary body truncated in element '{}' at row {n} of {} ({} body bytes)",
                el.name,
                el.count,
                data.len()
            ),
        )
    };
    for (ei, el) in elements.iter().enumerate() {
        let fixed: Option<Vec<(usize, Scalar)>> = {
            let mut off = 0;
            let mut v = Vec::new();
            let mut ok = true;
            for p in &el.props {
                match p {
                    PlyProp::Scalar(_, s) => {
                        v.push((off, *s));
                        off += s.size();
                    }
                    PlyProp::List(..) => ok = false,
                }
            }
            ok.then_some(v)
        };
        for n in 0..el.count {
            if let (Some(offs), true) = (&fixed, ei == vi) {
                let stride: usize = el
                    .props
                    .iter()
                    .map(|p| match p {
                        PlyProp::Scalar(_, s) => s.size(),
                        PlyProp::List(..) => 0,
                    })
                    .sum();
                let row = data
                    .get(pos..pos + stride)
                    .ok_or_else(|| truncated(el, n))?;
                let get = |k: usize| {
                    let (o, s) = offs[axes[k]];
                    s.decode(&row[o..], big) as f32
                };
                points.push([get(0), get(1), get(2)]);
                pos += stride;
                continue;
            }
            let mut vals = [0f64; 3];
            for (pi, p) in el.props.iter().enumerate() {
                match p {
                    PlyProp::Scalar(_, s) => {
                        let b = data
                            .get(pos..pos + s.size())
                            .ok_or_else(|| truncated(el, n))?;
                        if ei == vi
                            && let Some(k) = axes.iter().position(|&a| a == pi)
                        {
                            vals[k] = s.decode(b, big);
                        }
                        pos += s.size();
                    }
                    PlyProp::List(c, v) => {
                        let b = data
                            .get(pos..pos + c.size())
                            .ok_or_else(|| truncated(el, n))?;
                        let cnt = c.decode(b, big);
                        if !(0.0..=1e7).contains(&cnt) {
                            return Err(fmt_err(
                                path,
                                format!(
                                    "PLY list length {cnt} in element '{}' is invalid",
                                    el.name
                                ),
                            ));
                        }
                        pos += c.size() + cnt as usize * v.size();
                        if pos > data.len() {
                            return Err(truncated(el, n));
                        }
                    }
                }
            }
            if ei == vi {
                points.push([vals[0] as f32, vals[1] as f32, vals[2] as f32]);
            }
        }
    }
    Ok(points)
}

/// Writes a binary little-endian PLY with float `x y z` (used by tests and tools).
pub fn ply_bytes(points: &[Point], format: &str) -> Vec<u8> {
    let mut out = format!(
        "ply\nformat {format} 1.0\ncomment ganslam\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty uchar intensity\nend_header\n",
        points.len()
    )
    .into_bytes();
    for p in points {
        match format {
            "ascii" => out.extend(format!("{} {} {} 7\n", p[0], p[1], p[2]).bytes()),
            "binary_big_endian" => {
                for v in p {
                    out.extend_from_slice(&v.to_be_bytes());
                }
                out.push(7);
            }
            _ => {
                for v in p {
                    out.extend_from_slice(&v.to_le_bytes());
                }
                out.push(7);
            }
        }
    }
    out
}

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

/// Every PLY element's rows must fit in the body: a row takes at least its fixed scalar bytes
/// (binary; a list at least its count) or two characters per property (ascii). So no header
/// count sizes an allocation beyond the bytes present.
fn check_ply_counts(
    elements: &[PlyElement],
    body_len: usize,
    ascii: bool,
    path: &Path,
) -> Result<(), CloudError> {
    let mut need = 0usize;
    for el in elements {
        let row: usize = el
            .props
            .iter()
            .map(|p| match (ascii, p) {
                (true, _) => 2,
                (false, PlyProp::Scalar(_, s)) => s.size(),
                (false, PlyProp::List(c, _)) => c.size(),
            })
            .sum::<usize>()
            .max(1);
        need = el
            .count
            .checked_mul(row)
            .and_then(|b| need.checked_add(b))
            .filter(|&b| b <= body_len)
            .ok_or_else(|| {
                fmt_err(
                    path,
                    format!(
                        "PLY header: element '{}' declares {} rows of at least {row} bytes, but the body has only {body_len} bytes",
                        el.name, el.count
                    ),
                )
            })?;
    }
    Ok(())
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

/// One frame of a folder sequence.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub path: PathBuf,
    /// Seconds.
    pub stamp: f64,
}

/// Lists the clouds of a folder (`.bin`, `.ply`, `.pcd`), sorted by file name, with timestamps:
///
/// * from `times.txt` in the folder (KITTI style: one time in seconds per line, one line per
///   frame) when it exists;
/// * else from the file stems when they are all numbers with a decimal point or larger than
///   1e9 (seconds; stems over 1e15 are taken as nanoseconds, as ROS stamps);
/// * else frame index × `default_period` seconds (KITTI's `000123.bin` names are indices).
pub fn list_sequence(dir: &Path, default_period: f64) -> Result<Vec<Frame>, CloudError> {
    let io = |source| CloudError::Io {
        path: dir.to_path_buf(),
        source,
    };
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && is_cloud_file(p))
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(fmt_err(
            dir,
            "no point clouds (.bin, .ply, .pcd) in this folder",
        ));
    }
    let times_path = dir.join("times.txt");
    let stamps: Vec<f64> = if times_path.is_file() {
        let text = std::fs::read_to_string(&times_path).map_err(|source| CloudError::Io {
            path: times_path.clone(),
            source,
        })?;
        let t: Vec<f64> = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
            .map(|(i, l)| {
                l.trim().parse::<f64>().map_err(|_| {
                    fmt_err(
                        &times_path,
                        format!(
                            "line {}: expected a time in seconds, got '{}'",
                            i + 1,
                            l.trim()
                        ),
                    )
                })
            })
            .collect::<Result<_, _>>()?;
        if t.len() != paths.len() {
            return Err(fmt_err(
                &times_path,
                format!(
                    "has {} times for {} clouds in the folder",
                    t.len(),
                    paths.len()
                ),
            ));
        }
        t
    } else {
        let stems: Vec<Option<(f64, bool)>> = paths
            .iter()
            .map(|p| {
                let s = p.file_stem()?.to_str()?;
                s.parse::<f64>().ok().map(|v| (v, s.contains('.')))
            })
            .collect();
        let all_times = stems
            .iter()
            .all(|s| matches!(s, Some((v, dot)) if *dot || *v > 1e9));
        if all_times {
            stems
                .iter()
                .map(|s| {
                    let v = s.map_or(0.0, |s| s.0);
                    if v > 1e15 { v * 1e-9 } else { v }
                })
                .collect()
        } else {
            (0..paths.len())
                .map(|i| i as f64 * default_period)
                .collect()
        }
    };
    for w in stamps.windows(2) {
        if w[1] < w[0] {
            return Err(fmt_err(
                dir,
                format!("timestamps go backwards ({} then {})", w[0], w[1]),
            ));
        }
    }
    Ok(paths
        .into_iter()
        .zip(stamps)
        .map(|(path, stamp)| Frame { path, stamp })
        .collect())
}
