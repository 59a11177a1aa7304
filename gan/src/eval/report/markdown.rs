//! `report.md` and the picture grids of an eval report.
use super::*;

/// Rows of (input, output, truth) maps, each scaled into a `tile`×`tile` cell on a mid-grey
/// background with 4-px gutters. Downscaling keeps the most telling class of each source
/// block (occupied over free over unknown), so one-cell walls stay visible.
pub fn grid_image(rows: &[[TrinaryGrid; 3]], tile: usize) -> (usize, usize, Vec<u8>) {
    let gap = 4;
    let w = 3 * tile + 4 * gap;
    let h = rows.len() * tile + (rows.len() + 1) * gap;
    let mut px = vec![128u8; w * h];
    let rank = |c: Cell| match c {
        Cell::Occupied => 2,
        Cell::Free => 1,
        Cell::Unknown => 0,
    };
    for (r, maps) in rows.iter().enumerate() {
        for (c, g) in maps.iter().enumerate() {
            let (gw, gh) = (g.width().max(1), g.height().max(1));
            let scale = tile as f64 / gw.max(gh) as f64;
            let (tw, th) = (
                ((gw as f64 * scale) as usize).clamp(1, tile),
                ((gh as f64 * scale) as usize).clamp(1, tile),
            );
            let x0 = gap + c * (tile + gap) + (tile - tw) / 2;
            let y0 = gap + r * (tile + gap) + (tile - th) / 2;
            for ty in 0..th {
                // Source rows [ra, rb) counted top-down; grid row 0 is the bottom.
                let (ra, rb) = (ty * gh / th, ((ty + 1) * gh / th).max(ty * gh / th + 1));
                for tx in 0..tw {
                    let (ca, cb) = (tx * gw / tw, ((tx + 1) * gw / tw).max(tx * gw / tw + 1));
                    let mut best = Cell::Unknown;
                    for sy in ra..rb.min(gh) {
                        for sx in ca..cb.min(gw) {
                            if let Some(&cell) = g.get(sx, gh - 1 - sy)
                                && rank(cell) > rank(best)
                            {
                                best = cell;
                            }
                        }
                    }
                    px[(y0 + ty) * w + x0 + tx] = best.to_pgm();
                }
            }
        }
    }
    (w, h, px)
}

/// Write grey pixels (top row first) as an 8-bit PNG, atomically.
pub fn save_gray_png(path: &Path, w: usize, h: usize, px: Vec<u8>) -> Result<(), EvalError> {
    write(path, &encode_png(w, h, px, path)?)
}

/// Write a grid as an 8-bit grey PNG in the map_saver palette (top row first), atomically.
pub fn save_png(path: &Path, g: &TrinaryGrid) -> Result<(), EvalError> {
    write(
        path,
        &encode_png(g.width(), g.height(), grid_to_gray(g), path)?,
    )
}

fn md_row(label: &str, g: &GroupSummary) -> String {
    let f = |v: f64| format!("{v:.3}");
    let d = |v: f64| format!("{v:+.3}");
    format!(
        "| {label} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
        g.n,
        f(g.input.occupied_iou),
        f(g.output.occupied_iou),
        d(g.delta.occupied_iou),
        f(g.input.free_iou),
        f(g.output.free_iou),
        d(g.delta.free_iou),
        f(g.input.boundary_f1),
        f(g.output.boundary_f1),
        d(g.delta.boundary_f1),
    )
}

const PIXEL_HEAD: &str = "| group | n | occ IoU in | occ IoU out | Δ | free IoU in | free IoU out | Δ | wall F1 in | wall F1 out | Δ |\n\
                          |---|---|---|---|---|---|---|---|---|---|---|\n";
const CARD_HEAD: &str = "| group | n | wall F1 @1 | wall F1 @2 | false walls | leak | free recall (hull) |\n\
                         |---|---|---|---|---|---|---|\n";

/// The scorecard's keys, in [`CARD_HEAD`]'s column order.
pub const CARD_KEYS: [&str; 5] = [
    "wall_f1_1",
    "wall_f1_2",
    "false_walls",
    "leak",
    "free_recall_hull",
];

fn card_row(label: &str, g: &GroupSummary) -> String {
    let cells: Vec<String> = CARD_KEYS
        .iter()
        .map(|k| {
            let (i, o) = (g.input.get(k), g.output.get(k));
            format!(
                "{:.3} → {:.3}",
                i.unwrap_or(f64::NAN),
                o.unwrap_or(f64::NAN)
            )
        })
        .collect();
    format!("| {label} | {} | {} |\n", g.n, cells.join(" | "))
}

/// The `all` row, then one table per grouping (error type, severity, policy) with more than
/// one group; a group holding every sample is named in a line instead (`notes`).
fn grouped_tables(
    r: &EvalReport,
    head: &str,
    row: &dyn Fn(&str, &GroupSummary) -> String,
    notes: bool,
) -> String {
    let mut s = format!("{head}{}", row("all", &r.overall));
    for (title, groups) in [
        ("error type", &r.by_error_type),
        ("severity", &r.by_severity),
        ("policy", &r.by_policy),
    ] {
        // A group holding every sample would only repeat the `all` row: it is named instead.
        let (every, some): (Vec<_>, Vec<_>) = groups.iter().partition(|(_, g)| g.n == r.overall.n);
        if !some.is_empty() {
            s += &format!("\n### By {title}\n\n{head}");
            for (k, g) in &some {
                s += &row(k, g);
            }
        }
        if notes && !every.is_empty() {
            let names: Vec<&str> = every.iter().map(|(k, _)| k.as_str()).collect();
            let (plural, rows) = if names.len() > 1 {
                ("s", "their rows")
            } else {
                ("", "its row")
            };
            s += &format!(
                "\nEvery sample has the {title}{plural} {} ({rows} would repeat the `all` row).\n",
                names.join(", ")
            );
        }
    }
    s
}

/// The report's tables as Markdown.
pub fn markdown(r: &EvalReport) -> String {
    let mut s = format!(
        "# ganslam eval: {}\n\nData `{}`, split `{}`: {} samples scored of {} available (seed {}). \
         Pixel metrics against `pairedB/` over {}; wall boundary F1 within {} cell(s).\n\n",
        r.model,
        r.data,
        r.split,
        r.n,
        r.n_available,
        r.seed,
        r.scored_cells,
        r.boundary_tolerance_cells
    );
    if let Some(d) = &r.distribution {
        s += &format!(
            "## Distribution distance to clean maps\n\n`{}` against {} {} maps ({}).\n\n\
             | | input (uncleaned) | output |\n|---|---|---|\n| {} | {:.3} | {:.3} |\n\n",
            d.metric, d.n_reference, d.reference, d.inception, d.metric, d.input, d.output
        );
        if d.metric != "fid" {
            s += "Not FID: the Inception weights are a fixed-seed random network (pass `--inception \
                  pt_inception-2015-12-05-6726825d.pth` for FID). Compare these numbers only with \
                  each other.\n\n";
        }
    }
    s += "## Floor-plan scorecard (mean over samples, input → output)\n\n\
          Wall F1 within 1 and 2 cells (recall over true walls near what the input observed), \
          false walls (occupied cells > 2 cells from a true wall), leak (free cells > 2 cells \
          from the true free space), free recall inside the hull of the input's known cells.\n\n";
    s += &grouped_tables(r, CARD_HEAD, &card_row, true);
    s += "\n## Paired metrics (mean over samples)\n\n";
    s += &grouped_tables(r, PIXEL_HEAD, &md_row, false);
    for (file, names) in &r.grids {
        s += &format!(
            "\n## {file}\n\nColumns: input, output, ground truth. Rows: {}.\n\n![{file}]({file})\n",
            names.join(", ")
        );
    }
    s
}
