//! `ganslam eval-real`: a real SLAM map scored against a clean plan of the same building.
//!
//! The plan is registered onto the map by a similarity transform ([`ogm::align`]), drawn on the
//! map's grid, and becomes the truth the scorecard ([`super::report::score`]) compares the raw
//! map, and the cleaned map when a generator is given, against.
use std::path::Path;

use ogm::align::{AlignOptions, Alignment, align, warp_plan};
use ogm::io::{Overlay, write_png_preview};
use ogm::{Cell, TrinaryGrid};
use serde::Serialize;

use super::EvalError;
use super::report::{CARD_KEYS, Scores, save_png, score};
use crate::clean::{CleanOptions, Cleaner};

#[derive(Clone, Debug, Serialize)]
pub struct RealReport {
    pub map: String,
    pub plan: String,
    /// The plan's registration: `map_from_plan` in cells, its residual and wall fit.
    pub alignment: Alignment,
    /// Scores of the raw map against the registered plan.
    pub raw: Scores,
    /// Scores of the cleaned map, when a generator was given.
    pub cleaned: Option<Scores>,
    pub model: Option<String>,
}

/// What `eval-real` cleans with.
pub struct RealCleaner<'a> {
    pub cleaner: &'a Cleaner,
    pub options: CleanOptions,
    pub name: String,
}

/// Register `plan` onto `map`, score the raw (and cleaned) map, and write `report.json`,
/// `report.md`, `truth.png` (the registered plan on the map's grid), `overlay.png` (plan walls
/// in red over the map) and `cleaned.png` into `out`.
pub fn run_eval_real(
    map: (&Path, &TrinaryGrid),
    plan: (&Path, &TrinaryGrid),
    cleaner: Option<&RealCleaner>,
    align_opts: &AlignOptions,
    out: &Path,
) -> Result<RealReport, EvalError> {
    let alignment = align(map.1, plan.1, align_opts).map_err(|e| {
        EvalError::file(plan.0, format!("registering onto {}: {e}", map.0.display()))
    })?;
    let truth = warp_plan(plan.1, map.1.meta(), &alignment.map_from_plan);
    let raw = score(map.1, map.1, &truth, 1.0).map_err(|e| EvalError::file(map.0, e))?;
    let cleaned_map = cleaner.map(|c| c.cleaner.clean_with(map.1, &c.options));
    let cleaned = match &cleaned_map {
        Some(c) => Some(score(c, map.1, &truth, 1.0).map_err(|e| EvalError::file(map.0, e))?),
        None => None,
    };
    save_png(&out.join("truth.png"), &truth)?;
    write_overlay(&out.join("overlay.png"), map.1, &truth)?;
    if let Some(c) = &cleaned_map {
        save_png(&out.join("cleaned.png"), c)?;
        write_overlay(&out.join("overlay_cleaned.png"), c, &truth)?;
    }
    let report = RealReport {
        map: map.0.display().to_string(),
        plan: plan.0.display().to_string(),
        alignment,
        raw,
        cleaned,
        model: cleaner.map(|c| c.name.clone()),
    };
    let json = serde_json::to_vec_pretty(&report)
        .map_err(|e| EvalError::Dataset(format!("serialising the report: {e}")))?;
    let write = |name: &str, bytes: &[u8]| {
        let p = out.join(name);
        ogm::io::write_atomic(&p, bytes).map_err(|e| EvalError::file(&p, e))
    };
    write("report.json", &json)?;
    write("report.md", markdown(&report).as_bytes())?;
    Ok(report)
}

/// The map with the registered plan's walls drawn over it in red.
fn write_overlay(path: &Path, map: &TrinaryGrid, truth: &TrinaryGrid) -> Result<(), EvalError> {
    let meta = truth.meta();
    let walls: Vec<(f64, f64)> = truth
        .iter_cells()
        .filter(|(_, c)| **c == Cell::Occupied)
        .map(|((x, y), _)| meta.cell_center(x, y))
        .collect();
    write_png_preview(
        path,
        map,
        &[Overlay::Points {
            points: walls,
            color: [220, 30, 30],
            radius: 0,
        }],
    )
    .map_err(|e| EvalError::file(path, e))
}

fn markdown(r: &RealReport) -> String {
    let t = &r.alignment.map_from_plan;
    let mut s = format!(
        "# ganslam eval-real\n\nMap `{}`, plan `{}`.\n\n\
         Registration (map cells from plan cells): scale {:.4}, rotation {:.2}°, mirror {}, \
         translation ({:.1}, {:.1}); residual {:.2} cells, wall fit (F1 @2) {:.3}.\n\n\
         | score | raw map |{}\n|---|---|{}\n",
        r.map,
        r.plan,
        t.scale,
        t.rotation.to_degrees(),
        t.mirror,
        t.tx,
        t.ty,
        r.alignment.residual_cells,
        r.alignment.fit,
        if r.cleaned.is_some() {
            " cleaned |"
        } else {
            ""
        },
        if r.cleaned.is_some() { "---|" } else { "" },
    );
    for k in CARD_KEYS
        .iter()
        .chain(&["wall_precision_2", "wall_recall_2"])
    {
        let raw = r.raw.get(k).unwrap_or(f64::NAN);
        s += &format!("| {k} | {raw:.3} |");
        if let Some(c) = &r.cleaned {
            s += &format!(" {:.3} |", c.get(k).unwrap_or(f64::NAN));
        }
        s += "\n";
    }
    s += "\n![overlay](overlay.png)\n";
    s
}
