//! Open doors (`errors.glass.doors`): doorways the plan draws as wall, left open during the
//! survey. Every beam through one passes, whatever its angle, and maps the space beyond:
//! the fans outside the walls of real maps.

use rand::Rng;

use crate::segments::Segment;

/// An opening on wall segment `segment`, from `from_m` to `to_m` along it (from its `a` end).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DoorOpening {
    pub segment: usize,
    pub from_m: f64,
    pub to_m: f64,
}

/// Draw `n` openings of `width` on wall segments long enough to hold one with 0.1 m each side
/// (glass segments excluded).
pub fn draw_doors(
    segments: &[Segment],
    glass: &[bool],
    n: usize,
    width: f64,
    rng: &mut impl Rng,
) -> Vec<DoorOpening> {
    let candidates: Vec<usize> = (0..segments.len())
        .filter(|&i| segments[i].wall && !glass[i] && segments[i].length() >= width + 0.2)
        .collect();
    if candidates.is_empty() {
        return Vec::new();
    }
    (0..n)
        .map(|_| {
            let segment = candidates[rng.random_range(0..candidates.len())];
            let from_m = rng.random_range(0.1..=segments[segment].length() - width - 0.1);
            DoorOpening {
                segment,
                from_m,
                to_m: from_m + width,
            }
        })
        .collect()
}

/// Does the point `p` on segment `index` lie in an opening?
pub fn in_opening(doors: &[DoorOpening], index: usize, s: &Segment, p: [f64; 2]) -> bool {
    doors.iter().any(|o| {
        o.segment == index && {
            let (dx, dy) = (s.b[0] - s.a[0], s.b[1] - s.a[1]);
            let u = ((p[0] - s.a[0]) * dx + (p[1] - s.a[1]) * dy) / dx.hypot(dy);
            (o.from_m..=o.to_m).contains(&u)
        }
    })
}
