//! Map edits around the generator: floating-cell removal before it; after it, the leak cut
//! (free space the laser saw through glass or open doors, outside the building) and the
//! shadow fill (unknown pockets behind furniture). Grid operations only, no network.
use std::collections::VecDeque;

use ogm::regions::{components, neighbours4};
use ogm::{Cell, TrinaryGrid};

use crate::data::dilate_mask;

/// The largest unknown pocket filled by default (m²): the joined shadows of a few desks; an unexplored room is not filled whatever its size, as its rim is walls.
pub const DEFAULT_FILL_HOLES_M2: f64 = 12.0;

/// Unknown 8-connected components that do not touch the map's border, have at most
/// `max_cells` cells, and whose 4-neighbour rim is at least a quarter free, become free. An
/// unknown pocket inside known space is what the laser could not see behind an obstacle
/// (border-touching unknown is the unexplored rest of the world; a pocket rimmed only by
/// walls is the inside of a pillar or a closed room and stays).
pub fn fill_enclosed_unknown(grid: &TrinaryGrid, max_cells: usize) -> TrinaryGrid {
    let (w, h) = (grid.width(), grid.height());
    let mut out = grid.clone();
    let mut seen = vec![false; w * h];
    let cell = |i: usize| grid.data()[i];
    let mut stack = Vec::new();
    let mut comp = Vec::new();
    for start in 0..w * h {
        if seen[start] || cell(start) != Cell::Unknown {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        comp.clear();
        let (mut border, mut rim_free, mut rim) = (false, 0usize, 0usize);
        while let Some(i) = stack.pop() {
            comp.push(i);
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            for dy in -1..=1i64 {
                for dx in -1..=1i64 {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        border = true;
                        continue;
                    }
                    let j = ny as usize * w + nx as usize;
                    match cell(j) {
                        Cell::Unknown if !seen[j] => {
                            seen[j] = true;
                            stack.push(j);
                        }
                        Cell::Unknown => {}
                        c if dx == 0 || dy == 0 => {
                            rim += 1;
                            rim_free += (c == Cell::Free) as usize;
                        }
                        _ => {}
                    }
                }
            }
        }
        if !border && comp.len() <= max_cells && 4 * rim_free >= rim {
            for &i in &comp {
                out.data_mut()[i] = Cell::Free;
            }
        }
    }
    out
}

/// Floating-cell removal: known cells with `<= max_equal` 4-neighbours of their own class
/// become unknown (computed from the input, in one pass; out-of-map neighbours do not count).
pub fn remove_floating(grid: &TrinaryGrid, max_equal: usize) -> TrinaryGrid {
    let mut out = grid.clone();
    let (w, h) = (grid.width() as i64, grid.height() as i64);
    for iy in 0..h {
        for ix in 0..w {
            let Some(&c) = grid.get_i(ix, iy) else {
                continue;
            };
            if c == Cell::Unknown {
                continue;
            }
            let same = [(1, 0), (-1, 0), (0, 1), (0, -1)]
                .iter()
                .filter(|(dx, dy)| grid.get_i(ix + dx, iy + dy) == Some(&c))
                .count();
            if same <= max_equal {
                out.set(ix as usize, iy as usize, Cell::Unknown);
            }
        }
    }
    out
}

/// How [`cut_leaks`] tells a leak from a room.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LeakCut {
    /// Walls grow by this much (m) before the free space splits into regions, so that a wall
    /// the laser partly saw through, or a gap narrower than twice this, still separates its
    /// two sides. At least one cell.
    pub seal_m: f64,
    /// A region whose rim is walls for less than this share (the rest unknown) is a leak.
    pub min_wall_share: f64,
}

/// The leak cut `clean` runs by default: tuned on the scorecard's accidental and no-pose sets
/// (docs/benchmarks/cleaning.md, "The leak cut").
pub const DEFAULT_LEAK_CUT: LeakCut = LeakCut {
    seal_m: 0.15,
    min_wall_share: 0.6,
};

/// Free regions the walls cut off from the rest of the map and that are rimmed mostly by
/// unknown space become unknown. Rays through glass or an open door fan out beyond the wall and
/// end in nothing: such a fan is bordered by the wall it passed and otherwise by the unknown
/// edges of the beams. A room seen through a door is bordered by its own walls. The largest
/// region (where the robot drove) always stays, and so do regions that touch nothing unknown.
/// Free cells beside the walls go with the region they are nearest to through free space.
pub fn cut_leaks(grid: &TrinaryGrid, p: &LeakCut) -> TrinaryGrid {
    let (w, h) = (grid.width(), grid.height());
    let cells = grid.data();
    let seal = ((p.seal_m / grid.resolution()).round() as usize).clamp(1, w.max(h).max(1));
    let occupied: Vec<bool> = cells.iter().map(|&c| c == Cell::Occupied).collect();
    let barrier = dilate_mask(&occupied, w, h, seal);
    let open: Vec<bool> = (0..w * h)
        .map(|i| cells[i] == Cell::Free && !barrier[i])
        .collect();
    let (labels, sizes, _) = components(&open, w, h);
    // The largest region, the first of equals (label 0 is outside every region).
    let largest = (1..sizes.len()).rev().max_by_key(|&k| sizes[k]);
    let (walls, unknown) = rim_counts(&labels, sizes.len(), cells, &barrier, w, h);
    let cut: Vec<bool> = (0..sizes.len())
        .map(|k| k > 0 && Some(k) != largest && wall_share(walls[k], unknown[k]) < p.min_wall_share)
        .collect();
    if !cut.contains(&true) {
        return grid.clone();
    }
    let owner = grow_into(&labels, &|i| cells[i] == Cell::Free, w, h);
    let mut out = grid.clone();
    for (c, &o) in out.data_mut().iter_mut().zip(&owner) {
        if cut[o as usize] {
            *c = Cell::Unknown;
        }
    }
    out
}

/// Per region label, the cells on its 4-neighbour rim (each counted once) inside the grown
/// walls, and those outside them that are unknown. A rim cell is in no region (4-adjacent
/// region cells are one region), so one pass over the unlabelled cells finds every rim.
fn rim_counts(
    labels: &[u32],
    regions: usize,
    cells: &[Cell],
    barrier: &[bool],
    w: usize,
    h: usize,
) -> (Vec<usize>, Vec<usize>) {
    let (mut walls, mut unknown) = (vec![0usize; regions], vec![0usize; regions]);
    for j in (0..labels.len()).filter(|&j| labels[j] == 0) {
        let mut seen = [0u32; 4];
        for (n, i) in neighbours4(j % w, j / w, w, h)
            .into_iter()
            .flatten()
            .enumerate()
        {
            let k = labels[i];
            if k == 0 || seen[..n].contains(&k) {
                continue;
            }
            seen[n] = k;
            if barrier[j] {
                walls[k as usize] += 1;
            } else if cells[j] == Cell::Unknown {
                unknown[k as usize] += 1;
            }
        }
    }
    (walls, unknown)
}

/// The share of walls in a rim of `walls` wall and `unknown` unknown cells; 1 when it has
/// neither.
fn wall_share(walls: usize, unknown: usize) -> f64 {
    if walls + unknown == 0 {
        1.0
    } else {
        walls as f64 / (walls + unknown) as f64
    }
}

/// Each region of `labels` grown breadth-first through the cells that pass `passable`: every
/// cell the growth reaches takes the label of the region that reached it first (0: none).
fn grow_into(labels: &[u32], passable: &dyn Fn(usize) -> bool, w: usize, h: usize) -> Vec<u32> {
    let mut owner = labels.to_vec();
    let mut queue: VecDeque<usize> = (0..owner.len()).filter(|&i| owner[i] > 0).collect();
    while let Some(i) = queue.pop_front() {
        for j in neighbours4(i % w, i / w, w, h).into_iter().flatten() {
            if owner[j] == 0 && passable(j) {
                owner[j] = owner[i];
                queue.push_back(j);
            }
        }
    }
    owner
}

#[cfg(test)]
mod tests {
    use super::{LeakCut, cut_leaks, fill_enclosed_unknown};
    use ogm::{Cell, GridMeta, Pose2, TrinaryGrid};

    /// A 12 × 8 room: walls on its rim, free inside, unknown left of x = 1 (the outside).
    fn room(rows: &[&str]) -> TrinaryGrid {
        let h = rows.len();
        let w = rows[0].len();
        let cells = rows
            .iter()
            .rev()
            .flat_map(|r| {
                r.chars().map(|c| match c {
                    '#' => Cell::Occupied,
                    '.' => Cell::Free,
                    _ => Cell::Unknown,
                })
            })
            .collect();
        let meta = GridMeta::new(w, h, 0.05, Pose2::new(0.0, 0.0, 0.0));
        TrinaryGrid::from_vec(meta, cells).unwrap()
    }

    #[test]
    fn shadows_fill_but_the_outside_and_walled_pockets_stay() {
        let g = room(&[
            "????????????",
            "?##########?",
            "?#..##....#?",
            "?#..#?#.?.#?",
            "?#..##..?.#?",
            "?#........#?",
            "?##########?",
            "????????????",
        ]);
        let f = fill_enclosed_unknown(&g, 10);
        let at = |x: usize, y_from_top: usize| *f.get(x, 7 - y_from_top).unwrap();
        // A shadow with a free rim (x = 8, rows 3–4) becomes floor.
        assert_eq!(at(8, 3), Cell::Free);
        assert_eq!(at(8, 4), Cell::Free);
        // The pocket inside the pillar (x = 5, row 3: walls all round) stays unknown.
        assert_eq!(at(5, 3), Cell::Unknown);
        // The border-touching outside stays unknown.
        assert_eq!(at(0, 0), Cell::Unknown);
        // A pocket larger than the limit stays.
        let f = fill_enclosed_unknown(&g, 1);
        assert_eq!(*f.get(8, 7 - 3).unwrap(), Cell::Unknown);
        // Known cells never change.
        let f = fill_enclosed_unknown(&g, 10);
        for (a, b) in g.data().iter().zip(f.data()) {
            if *a != Cell::Unknown {
                assert_eq!(a, b);
            }
        }
    }

    /// A 24 × 24 map, 5 cm cells: a walled 12 × 12 interior (x, y 2..=13, walls at 1 and 14);
    /// beyond its right wall a fan of free cells (x 15..=21, y 6..=9) the laser saw through it;
    /// beyond its top wall a small walled room (x 4..=9, y 15..=19, walls at x 3 and 10, y 20)
    /// seen through glass. The rest is unknown.
    fn building_with_a_leak() -> TrinaryGrid {
        let (w, h) = (24, 24);
        let mut cells = vec![Cell::Unknown; w * h];
        let mut set = |x0: usize, x1: usize, y0: usize, y1: usize, c: Cell| {
            for y in y0..=y1 {
                for x in x0..=x1 {
                    cells[y * w + x] = c;
                }
            }
        };
        set(1, 14, 1, 14, Cell::Occupied);
        set(2, 13, 2, 13, Cell::Free);
        set(15, 21, 6, 9, Cell::Free);
        set(3, 10, 15, 20, Cell::Occupied);
        set(4, 9, 15, 19, Cell::Free);
        let meta = GridMeta::new(w, h, 0.05, Pose2::new(0.0, 0.0, 0.0));
        TrinaryGrid::from_vec(meta, cells).unwrap()
    }

    #[test]
    fn a_fan_beyond_a_wall_is_cut_and_rooms_stay() {
        let g = building_with_a_leak();
        let p = LeakCut {
            seal_m: 0.05,
            min_wall_share: 0.6,
        };
        let out = cut_leaks(&g, &p);
        let at = |x: usize, y: usize| *out.get(x, y).unwrap();
        assert_eq!(at(18, 7), Cell::Unknown, "the fan goes");
        assert_eq!(
            at(15, 7),
            Cell::Unknown,
            "with the free cells beside the wall"
        );
        assert_eq!(at(14, 7), Cell::Occupied, "the wall stays");
        assert_eq!(
            at(13, 7),
            Cell::Free,
            "the free cells inside beside it stay"
        );
        assert_eq!(at(7, 7), Cell::Free, "the interior stays");
        assert_eq!(at(6, 17), Cell::Free, "a room rimmed by walls stays");
        let changed = g.data().iter().zip(out.data()).filter(|(a, b)| a != b);
        assert_eq!(changed.count(), 7 * 4, "nothing but the fan changes");
        // A share of 0 cuts nothing.
        let keep_all = LeakCut {
            min_wall_share: 0.0,
            ..p
        };
        assert_eq!(cut_leaks(&g, &keep_all).data(), g.data());
    }

    #[test]
    fn the_largest_region_stays_whatever_its_rim() {
        // An open field of free cells with nothing around: it is where the robot was.
        let meta = GridMeta::new(10, 10, 0.05, Pose2::new(0.0, 0.0, 0.0));
        let mut cells = vec![Cell::Unknown; 100];
        for y in 3..7 {
            for x in 3..7 {
                cells[y * 10 + x] = Cell::Free;
            }
        }
        let g = TrinaryGrid::from_vec(meta, cells).unwrap();
        let p = LeakCut {
            seal_m: 0.05,
            min_wall_share: 0.9,
        };
        assert_eq!(cut_leaks(&g, &p).data(), g.data());
    }
}
