//! Flex tensor helpers the kernels share.
use burn::backend::DispatchDevice;
use burn::backend::flex::FlexTensor;
use burn::tensor::{DType, Shape, Tensor, TensorData};
use rayon::prelude::*;

/// Whether `x` is an f32 tensor on Flex (with or without autodiff): what the fused ops run on.
pub(crate) fn on_flex_f32<const D: usize>(x: &Tensor<D>) -> bool {
    let on_flex = matches!(
        x.device().as_dispatch().clone().inner(),
        DispatchDevice::Flex(_)
    );
    on_flex && x.dtype() == DType::F32
}

/// A zero-filled buffer of `n` values, filled on rayon when large: `vec![0.0; n]` zeroes on the
/// calling thread (glibc's calloc clears reused heap memory), and those clears were a tenth of
/// what a training iteration still ran on one thread.
pub(crate) fn zeroed(n: usize) -> Vec<f32> {
    if n < 1 << 16 {
        return vec![0.0; n];
    }
    let mut v = Vec::with_capacity(n);
    v.par_extend(rayon::iter::repeat_n(0.0f32, n));
    v
}

/// A Flex tensor owning `v` (no copy).
pub(crate) fn tensor(v: Vec<f32>, shape: impl Into<Shape>) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(v, shape))
}

/// `t`'s values as one contiguous f32 slice, copying only when it is a strided view.
pub(crate) fn contiguous(t: &FlexTensor) -> FlexTensor {
    if t.as_slice::<f32>().is_some() {
        t.clone()
    } else {
        t.to_contiguous()
    }
}

/// `t`'s values; the fused ops run only on f32 tensors, and [`contiguous`] made them one slice.
pub(crate) fn values(t: &FlexTensor) -> &[f32] {
    t.as_slice::<f32>()
        .expect("fused ops: a contiguous f32 tensor (checked by the caller)")
}

/// The index `j` (at most `len − 1` outside `0..len`) reflected into `0..len` without repeating
/// the edge, as `nets::reflect` pads: `-1 → 1`, `len → len − 2`.
pub(crate) fn reflect_index(j: isize, len: usize) -> usize {
    let last = len as isize - 1;
    (if j < 0 {
        -j
    } else if j > last {
        2 * last - j
    } else {
        j
    }) as usize
}
