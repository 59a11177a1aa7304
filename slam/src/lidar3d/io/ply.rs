//! PLY clouds: a `vertex` element with `x`, `y`, `z` (ascii, binary little and big endian).
use std::path::Path;

use super::header::{Scalar, split_header};
use super::{CloudError, fmt_err};
use crate::lidar3d::Point;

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
