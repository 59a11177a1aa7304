//! Regions of row-major `w × h` masks: 4-neighbours and 4-connected components (the floor-plan
//! vectoriser's rooms and walls, the cleaner's leak cut).

/// 4-connected components of `mask`: a label per cell (0 outside the mask, 1.. inside), each
/// component's size, and whether it touches the grid's border.
pub fn components(mask: &[bool], w: usize, h: usize) -> (Vec<u32>, Vec<usize>, Vec<bool>) {
    let mut labels = vec![0u32; mask.len()];
    let (mut sizes, mut border) = (vec![0usize], vec![false]);
    let mut stack = Vec::new();
    for start in 0..mask.len() {
        if !mask[start] || labels[start] != 0 {
            continue;
        }
        let id = sizes.len() as u32;
        let (mut n, mut touches) = (0usize, false);
        labels[start] = id;
        stack.push(start);
        while let Some(i) = stack.pop() {
            n += 1;
            let (x, y) = (i % w, i / w);
            touches |= x == 0 || y == 0 || x + 1 == w || y + 1 == h;
            for j in neighbours4(x, y, w, h).into_iter().flatten() {
                if mask[j] && labels[j] == 0 {
                    labels[j] = id;
                    stack.push(j);
                }
            }
        }
        sizes.push(n);
        border.push(touches);
    }
    (labels, sizes, border)
}

/// Indices of the 4-neighbours of `(x, y)` that lie inside a `w × h` grid.
pub fn neighbours4(x: usize, y: usize, w: usize, h: usize) -> [Option<usize>; 4] {
    let i = y * w + x;
    [
        (x + 1 < w).then_some(i + 1),
        (y + 1 < h).then_some(i + w),
        (x > 0).then(|| i - 1),
        (y > 0).then(|| i - w),
    ]
}
