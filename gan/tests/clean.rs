//! The cleaning pipeline: metadata kept, trinary output, floating-cell removal, tiles.
use burn::tensor::Device;
use gan::clean::{CleanOptions, Mode, grid_to_image, image_to_grid, remove_floating};
use gan::train::save_generator;
use gan::{Cleaner, Generator, InitType, ModelConfig};
use ogm::{Cell, Grid, GridMeta, Pose2, TrinaryGrid};

fn tiny_model() -> ModelConfig {
    ModelConfig {
        ngf: 4,
        n_blocks: 1,
        ndf: 4,
        size: 32,
        ..ModelConfig::default()
    }
}

fn test_map(w: usize, h: usize) -> TrinaryGrid {
    let meta = GridMeta::new(w, h, 0.05, Pose2::new(-3.5, 2.25, 0.0));
    let mut g = Grid::new(meta, Cell::Unknown);
    for y in 2..h - 2 {
        for x in 2..w - 2 {
            let wall = x == 2 || y == 2 || x == w - 3 || y == h - 3;
            g.set(x, y, if wall { Cell::Occupied } else { Cell::Free });
        }
    }
    g
}

fn cleaner(dir: &std::path::Path) -> Cleaner {
    let d = Device::flex();
    d.seed(5);
    // A large init so the random net's output is not all ≈ 0.
    let g = Generator::new(&tiny_model(), InitType::Normal, 0.5, &d);
    let p = dir.join("generator.bpk");
    save_generator(&g, &tiny_model(), &p).unwrap();
    Cleaner::load(&p, &d).unwrap()
}

#[test]
fn clean_keeps_metadata_and_outputs_trinary() {
    let dir = tempfile::tempdir().unwrap();
    let c = cleaner(dir.path());
    let map = test_map(70, 45);
    for mode in [Mode::Resize, Mode::Tiled] {
        let opts = CleanOptions {
            mode,
            ..CleanOptions::default()
        };
        let out = c.clean_with(&map, &opts);
        assert_eq!(out.meta(), map.meta(), "{mode:?}");
        let (u, f, o) = out.counts();
        assert_eq!(u + f + o, 70 * 45);
        // Every class is one of the three (Cell is an enum), and the net's output is not
        // constant: the map must not collapse to a single class.
        assert!(
            [u, f, o].iter().filter(|&&n| n > 0).count() >= 2,
            "{mode:?}: {u} {f} {o}"
        );
    }
}

#[test]
fn tiled_equals_single_tile_when_the_map_fits() {
    let dir = tempfile::tempdir().unwrap();
    let c = cleaner(dir.path());
    let map = test_map(32, 32);
    let a = c.clean_with(
        &map,
        &CleanOptions {
            mode: Mode::Tiled,
            ..CleanOptions::default()
        },
    );
    let b = c.clean_with(&map, &CleanOptions::default());
    assert_eq!(a.data(), b.data());
}

#[test]
fn floating_cells_become_unknown() {
    let meta = GridMeta::new(5, 5, 0.1, Pose2::default());
    let mut g = Grid::new(meta, Cell::Free);
    g.set(2, 2, Cell::Occupied); // isolated speck: 0 equal neighbours
    let out = remove_floating(&g, 2);
    assert_eq!(out.get(2, 2), Some(&Cell::Unknown));
    // Interior free cells have 4 equal neighbours (except those next to the speck: 3): kept.
    assert_eq!(out.get(1, 1), Some(&Cell::Free));
    assert_eq!(out.get(2, 1), Some(&Cell::Free));
    // Corners have only 2 in-map neighbours: removed by the paper's ≤ 2 rule, kept by ≤ 1.
    assert_eq!(out.get(0, 0), Some(&Cell::Unknown));
    assert_eq!(remove_floating(&g, 1).get(0, 0), Some(&Cell::Free));
    // A 1-cell-thick wall survives ≤ 1 but not ≤ 2 (why the default is 1).
    let mut w = Grid::new(meta, Cell::Free);
    for x in 0..5 {
        w.set(x, 2, Cell::Occupied);
    }
    assert_eq!(remove_floating(&w, 1).get(2, 2), Some(&Cell::Occupied));
    assert_eq!(remove_floating(&w, 2).get(2, 2), Some(&Cell::Unknown));
}

#[test]
fn grid_image_round_trip_flips_rows() {
    let map = test_map(9, 7);
    let mut m = map.clone();
    m.set(0, 0, Cell::Occupied); // bottom-left in the grid = last row, first column of the image
    let img = grid_to_image(&m);
    assert_eq!(img[6 * 9], -1.0);
    assert_eq!(image_to_grid(&img, &m).data(), m.data());
}

#[test]
fn missing_model_json_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("nothing.bpk");
    let err = Cleaner::load(&p, &Device::flex())
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("nothing.bpk"), "{err}");
    // Weights without their shapes file: the error names the JSON it needs.
    std::fs::write(&p, b"x").unwrap();
    let err = Cleaner::load(&p, &Device::flex())
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("nothing.json"), "{err}");
}

#[test]
fn output_far_from_observed_cells_stays_unknown() {
    let dir = tempfile::tempdir().unwrap();
    let c = cleaner(dir.path());
    // A 100×80 map with one observed 8×8 room in a corner, unknown elsewhere.
    let meta = GridMeta::new(100, 80, 0.05, Pose2::new(0.0, 0.0, 0.0));
    let mut map = Grid::new(meta, Cell::Unknown);
    for y in 2..10 {
        for x in 2..10 {
            let wall = x == 2 || y == 2 || x == 9 || y == 9;
            map.set(x, y, if wall { Cell::Occupied } else { Cell::Free });
        }
    }
    for mode in [Mode::Resize, Mode::Tiled] {
        let reach = 3;
        let out = c.clean_with(
            &map,
            &CleanOptions {
                mode,
                reach: Some(reach),
                ..CleanOptions::default()
            },
        );
        for y in 0..80usize {
            for x in 0..100usize {
                let d = (x.abs_diff(5))
                    .saturating_sub(3)
                    .max(y.abs_diff(5).saturating_sub(3));
                if d > reach + 1 {
                    assert_eq!(out.get(x, y), Some(&Cell::Unknown), "{mode:?} ({x}, {y})");
                }
            }
        }
        // Without the reach the random net paints somewhere far from the room.
        let free = c.clean_with(
            &map,
            &CleanOptions {
                mode,
                reach: None,
                ..CleanOptions::default()
            },
        );
        let far_known = (0..80usize)
            .flat_map(|y| (0..100usize).map(move |x| (x, y)))
            .filter(|&(x, y)| x > 20 || y > 20)
            .filter(|&(x, y)| free.get(x, y) != Some(&Cell::Unknown))
            .count();
        assert!(
            mode == Mode::Tiled || far_known > 0,
            "{mode:?}: {far_known}"
        );
    }
}

#[test]
fn a_batch_translates_each_image_as_alone() {
    // Tiled mode runs its tiles in batches: each image of a batch gets the output it gets on
    // its own (to float rounding), and in its own place.
    let dir = tempfile::tempdir().unwrap();
    let c = cleaner(dir.path());
    let images: Vec<Vec<f32>> = [(32, 32), (32, 20), (24, 32)]
        .iter()
        .map(|&(w, h)| {
            let mut img = grid_to_image(&test_map(w, h));
            img.resize(32 * 32, 0.0);
            img
        })
        .collect();
    let refs: Vec<&[f32]> = images.iter().map(Vec::as_slice).collect();
    let batch = c.translate_batch(&refs);
    assert_eq!(batch.len(), 3);
    for (img, out) in images.iter().zip(&batch) {
        let alone = c.translate(img);
        assert_eq!(alone.len(), 32 * 32);
        let d = alone
            .iter()
            .zip(out)
            .fold(0f32, |m, (a, b)| m.max((a - b).abs()));
        assert!(d < 1e-5, "batched output differs by {d:e}");
    }
    // The three inputs differ, so a mix-up of batch positions would show.
    assert!(batch[0] != batch[1] && batch[1] != batch[2]);
    assert!(c.translate_batch(&[]).is_empty());
}
