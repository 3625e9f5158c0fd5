//! Structure-of-arrays buffers grouped in lane packs: element `k` of world
//! `w` is lane `w % LANES` of `buf[(w / LANES) * stride + k]`.

use crate::real::Real;

/// Writes world `world`'s `values` into a buffer of `stride` packs per world group.
pub fn put<T: Real>(buf: &mut [T], stride: usize, world: usize, values: &[T::Scalar]) {
    let (pack, lane) = (world / T::LANES, world % T::LANES);
    for (k, &x) in values.iter().enumerate() {
        buf[pack * stride + k].set_lane(lane, x);
    }
}

/// Reads `len` values of world `world`.
pub fn get<T: Real>(buf: &[T], stride: usize, len: usize, world: usize) -> Vec<T::Scalar> {
    let (pack, lane) = (world / T::LANES, world % T::LANES);
    (0..len)
        .map(|k| buf[pack * stride + k].lane(lane))
        .collect()
}
