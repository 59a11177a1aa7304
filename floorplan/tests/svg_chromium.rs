//! The SVG as a person sees it: Debian's headless chromium renders `plan.svg` and the
//! screenshot's black (wall) pixels must lie on the map's walls, and cover them. Skipped with a
//! message when chromium is not installed (`apt-get install -y chromium`).
mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::*;
use floorplan::{VectorOptions, export, vectorize};
use ogm::Cell;

fn chromium() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    ["chromium", "chromium-browser"].iter().find_map(|name| {
        std::env::split_paths(&path)
            .map(|d| d.join(name))
            .find(|p| p.is_file())
    })
}

/// Screenshot `page` at `w × h` px; `None` (with a message) if chromium fails or hangs.
fn screenshot(chrome: &Path, page: &Path, png: &Path, w: u32, h: u32) -> Option<()> {
    let profile = tempfile::tempdir().ok()?;
    let mut child = Command::new(chrome)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--no-first-run",
            "--hide-scrollbars",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg(format!("--screenshot={}", png.display()))
        .arg(format!("--window-size={w},{h}"))
        .arg(format!("file://{}", page.display()))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .ok()?;
    let t0 = Instant::now();
    loop {
        if let Ok(Some(_)) = child.try_wait() {
            break;
        }
        if t0.elapsed() > Duration::from_secs(90) {
            let _ = child.kill();
            eprintln!("chromium did not finish in 90 s");
            return None;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    png.is_file().then_some(())
}

#[test]
fn chromium_screenshot_walls_fall_on_the_map_walls() {
    let Some(chrome) = chromium() else {
        eprintln!("SKIP: chromium not found; install it with `apt-get install -y chromium`");
        return;
    };
    let grid = raster(&polygon(&room_with_door(), &[]), 180, 100, origin());
    let plan = vectorize(&grid, "test raster", &VectorOptions::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("plan.svg"), export::svg::to_string(&plan)).unwrap();
    // 1 px = 1 cm: the 9 × 5 m map at 900 × 500 px.
    let [x0, y0, x1, y1] = export::svg::extent(&plan);
    let (w, h) = (
        ((x1 - x0) * 100.0).round() as u32,
        ((y1 - y0) * 100.0).round() as u32,
    );
    let page = dir.path().join("page.html");
    std::fs::write(
        &page,
        format!(r#"<html><body style="margin:0"><img src="plan.svg" width="{w}" height="{h}"></body></html>"#),
    )
    .unwrap();
    let png = dir.path().join("shot.png");
    screenshot(&chrome, &page, &png, w, h).expect("chromium screenshot");
    let img = image::open(&png).unwrap().to_luma8();
    assert_eq!((img.width(), img.height()), (w, h));
    let meta = *grid.meta();
    // Distance from a point to the nearest occupied cell (a square), in metres.
    let occupied: Vec<(usize, usize)> = grid
        .iter_cells()
        .filter(|(_, c)| **c == Cell::Occupied)
        .map(|(ij, _)| ij)
        .collect();
    let to_cells = |x: f64, y: f64| meta.world_to_grid(x, y);
    let dist_to_occupied = |x: f64, y: f64| {
        let (gx, gy) = to_cells(x, y);
        occupied
            .iter()
            .map(|&(i, j)| {
                let dx = (i as f64 - gx).max(gx - (i as f64 + 1.0)).max(0.0);
                let dy = (j as f64 - gy).max(gy - (j as f64 + 1.0)).max(0.0);
                dx.hypot(dy) * meta.resolution
            })
            .fold(f64::MAX, f64::min)
    };
    let mut dark = Vec::new();
    for (px, py, p) in img.enumerate_pixels() {
        if p.0[0] < 64 {
            let x = x0 + (px as f64 + 0.5) / w as f64 * (x1 - x0);
            let y = y1 - (py as f64 + 0.5) / h as f64 * (y1 - y0);
            dark.push((x, y));
        }
    }
    assert!(dark.len() > 1000, "only {} dark pixels", dark.len());
    // The 5 cm stroke is centred on the wall face, between a free and an occupied cell: half of
    // it lies over the free cell, plus a pixel of antialiasing.
    let off = dark
        .iter()
        .filter(|&&(x, y)| dist_to_occupied(x, y) > 0.035)
        .count();
    assert!(
        off * 100 <= dark.len(),
        "{off} of {} dark pixels away from walls",
        dark.len()
    );
    // Every wall-face cell (occupied with a free 4-neighbour) has dark pixels over it.
    let (gw, gh) = (grid.width(), grid.height());
    let mut faces = 0;
    let mut covered = 0;
    for &(i, j) in &occupied {
        let free_next = [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)]
            .iter()
            .any(|&(dx, dy)| grid.get_i(i as i64 + dx, j as i64 + dy) == Some(&Cell::Free));
        if !free_next || i == 0 || j == 0 || i + 1 == gw || j + 1 == gh {
            continue;
        }
        faces += 1;
        let (cx, cy) = meta.cell_center(i, j);
        let px = ((cx - x0) / (x1 - x0) * w as f64) as i64;
        let py = ((y1 - cy) / (y1 - y0) * h as f64) as i64;
        let hit = (-5..=5).any(|dy| {
            (-5..=5).any(|dx| {
                let (qx, qy) = (px + dx, py + dy);
                qx >= 0
                    && qy >= 0
                    && (qx as u32) < w
                    && (qy as u32) < h
                    && img.get_pixel(qx as u32, qy as u32).0[0] < 64
            })
        });
        covered += usize::from(hit);
    }
    assert!(
        covered * 100 >= faces * 95,
        "{covered} of {faces} wall cells drawn"
    );
}
