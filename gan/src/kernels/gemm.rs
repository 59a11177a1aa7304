//! Matrix products straight into new or caller-owned buffers with the `gemm` crate (the one
//! Flex uses), for the convs of [`super::fused_conv`] and [`super::winograd`].
use super::flex::zeroed;

/// A row-major `[m, n]` product of `a` (`[m, k]`) and `b` (`[k, n]`), each read with its own
/// row and column strides (so a transpose costs nothing), written straight into a new buffer:
/// Flex's matmul zero-fills its output and then copies it into an aligned allocation, which
/// cost as much as a tenth of a training iteration.
pub(super) fn matmul(
    (m, n, k): (usize, usize, usize),
    a: &[f32],
    a_strides: (usize, usize),
    b: &[f32],
    b_strides: (usize, usize),
) -> Vec<f32> {
    if m == 0 || n == 0 || k == 0 {
        return zeroed(m * n);
    }
    let mut out: Vec<f32> = Vec::with_capacity(m * n);
    // Flex's threshold for a parallel gemm.
    let parallelism = if m * n * k >= 256 * 1024 {
        gemm::Parallelism::Rayon(0)
    } else {
        gemm::Parallelism::None
    };
    // SAFETY: `out` has capacity for `m·n` values, written at `i·n + j` for `i < m`, `j < n`,
    // and overlaps neither input. With `k > 0` gemm writes every output value and reads none,
    // so after it all `m·n` values are initialised.
    unsafe {
        gemm_raw(
            (m, n, k),
            out.as_mut_ptr(),
            n,
            (a, a_strides),
            (b, b_strides),
            parallelism,
        );
        out.set_len(m * n);
    }
    out
}

/// `dst = a · b` with gemm (`dst` overwritten, not read): `dst` row-major with row stride
/// `dst_rs`, `a` (`[m, k]`) and `b` (`[k, n]`) each with their (row, column) strides. Panics
/// if `k` is 0 or the strides reach outside `a` or `b`.
///
/// # Safety
/// `dst` must be valid for writes at `i·dst_rs + j` for every `i < m`, `j < n`, and must not
/// overlap `a` or `b`.
pub(crate) unsafe fn gemm_raw(
    (m, n, k): (usize, usize, usize),
    dst: *mut f32,
    dst_rs: usize,
    (a, (a_rs, a_cs)): (&[f32], (usize, usize)),
    (b, (b_rs, b_cs)): (&[f32], (usize, usize)),
    parallelism: gemm::Parallelism,
) {
    if m == 0 || n == 0 {
        return;
    }
    let last = |rs: usize, cs: usize, rows: usize, cols: usize| (rows - 1) * rs + (cols - 1) * cs;
    // The reads gemm makes stay inside the slices.
    assert!(k > 0 && last(a_rs, a_cs, m, k) < a.len() && last(b_rs, b_cs, k, n) < b.len());
    // SAFETY: `a` is read at `i·a_rs + l·a_cs` and `b` at `l·b_rs + j·b_cs` for `i < m`,
    // `l < k`, `j < n`, in bounds by the assert; `dst` is the caller's promise.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst,
            1,
            dst_rs as isize,
            false,
            a.as_ptr(),
            a_cs as isize,
            a_rs as isize,
            b.as_ptr(),
            b_cs as isize,
            b_rs as isize,
            0.0,
            1.0,
            false,
            false,
            false,
            parallelism,
        );
    }
}
