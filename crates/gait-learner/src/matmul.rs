//! f32 matrix products whose every result is one fixed sum, on any CPU.
//!
//! `dst[i][j] = [dst[i][j] +] Σ_k lhs[i][k] · rhs[k][j]` is computed as one
//! chain of fused multiply-adds in ascending `k`, from `dst[i][j]` (or 0):
//! `acc ← fma(lhs[i][k], rhs[k][j], acc)`. However the product is split
//! (tiles of rows and columns, blocks of `k` whose partial chains are kept
//! in `dst` and resumed exactly, rows shared between threads) and however
//! wide the vector unit (AVX2's 8 lanes, AVX-512's 16), each element sees
//! the same operations in the same order, so a training run gives the same
//! numbers bit for bit on every machine and at every thread count of a
//! product.
//!
//! Written by hand because a general GEMM (the `gemm` crate, which gait
//! used before) chooses its micro-tiles and its blocks of `k` from the
//! CPU's vector width and cache sizes and adds each block's partial sum
//! into the output: the same run then differed in the ninth digit between
//! an AVX-512 machine and an AVX2 one, and diverged from there.
//!
//! The kernel: tiles of `MR` rows × `NR` columns, their accumulators in
//! registers for a block of `KC` values of `k`, the right factor read in
//! panels of `NR` columns (in place where its rows are contiguous, else
//! packed once per product into a buffer each thread keeps).

use std::cell::RefCell;
use std::ops::Range;

/// Rows of a tile (6 × 16 accumulators: 12 AVX2 registers).
const MR: usize = 6;
/// Columns of a tile: one AVX-512 register, two AVX2 ones.
const NR: usize = 16;
/// Values of `k` per block: a block's rows of both factors stay in L2.
const KC: usize = 256;
/// Rows of the left factor per pass over the panels.
const MC: usize = 16 * MR;
/// The fewest rows a thread takes of a product shared between threads
/// (as the learner's row blocks: below it, one thread does it all and
/// rayon is not asked, which would allocate from outside its pool).
const MIN_TASK_ROWS: usize = 256;
/// The fewest multiply-adds (m · n · k) of a product shared by columns: a
/// task costs a few microseconds to hand out, this ~20 µs of work.
const MIN_TASK_WORK: usize = 1 << 20;

/// A matrix view: element (r, c) at `data[r * rs + c * cs]`.
#[derive(Clone, Copy)]
pub struct View<'a> {
    pub data: &'a [f32],
    pub rs: usize,
    pub cs: usize,
}

/// What a product does to each piece of an output row once it is final:
/// `(first column, the row's values from there)`, while they are in
/// registers or cache (a layer's bias and activation), instead of a second
/// pass over the whole output.
pub type Epilogue<'a> = &'a (dyn Fn(usize, &mut [f32]) + Sync);

/// A buffer that tasks write disjoint parts of at the same time (rows of a
/// product, columns of its rows, a layer's row blocks).
#[derive(Clone, Copy)]
pub(crate) struct Shared(*mut f32, usize);
unsafe impl Send for Shared {}
unsafe impl Sync for Shared {}
impl Shared {
    pub(crate) fn new(x: &mut [f32]) -> Self {
        Self(x.as_mut_ptr(), x.len())
    }
    /// SAFETY: callers take disjoint ranges at any one time.
    #[allow(clippy::mut_from_ref)]
    #[inline(always)]
    pub(crate) unsafe fn range(&self, start: usize, len: usize) -> &mut [f32] {
        assert!(start + len <= self.1);
        std::slice::from_raw_parts_mut(self.0.add(start), len)
    }
}

thread_local! {
    /// The right factor's packed panels (grows to the largest product a
    /// thread has made, then is reused: no allocation per product).
    static PANELS: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// `dst (m×n, row stride dst_rs) = [dst +] lhs (m×k) · rhs (k×n)`, each
/// element one fused multiply-add chain in ascending `k` (the module's
/// note), then `epilogue` on each final piece of a row; shared between up
/// to `threads` threads by rows, or by columns where there are too few rows
/// (a weight gradient: rows are a layer's outputs, k the mini-batch).
#[allow(clippy::too_many_arguments)]
pub fn matmul(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [f32],
    dst_rs: usize,
    accumulate: bool,
    lhs: View<'_>,
    rhs: View<'_>,
    epilogue: Option<Epilogue<'_>>,
    threads: usize,
) {
    if m == 0 || n == 0 {
        return;
    }
    assert!(dst.len() >= (m - 1) * dst_rs + n, "dst too short");
    assert!(
        k == 0 || lhs.data.len() > (m - 1) * lhs.rs + (k - 1) * lhs.cs,
        "lhs too short"
    );
    assert!(
        k == 0 || rhs.data.len() > (k - 1) * rhs.rs + (n - 1) * rhs.cs,
        "rhs too short"
    );
    if k == 0 {
        for row in dst.chunks_mut(dst_rs).take(m) {
            if !accumulate {
                row[..n].fill(0.0);
            }
            if let Some(f) = epilogue {
                f(0, &mut row[..n]);
            }
        }
        return;
    }
    // The right factor in panels of NR columns, k rows each: in place when
    // a panel's rows are contiguous, else packed (zero-padded to NR).
    let direct = rhs.cs == 1;
    let panels = n.div_ceil(NR);
    let packed_len = if direct {
        // Only a last, partial panel is packed.
        if n.is_multiple_of(NR) {
            0
        } else {
            k * NR
        }
    } else {
        panels * k * NR
    };
    PANELS.with(|cell| {
        let mut packed = cell.borrow_mut();
        if packed.len() < packed_len {
            packed.resize(packed_len, 0.0);
        }
        pack_rhs(&mut packed[..packed_len], rhs, k, n, direct);
        let b = Panels {
            rhs,
            packed: &packed[..packed_len],
            k,
            n,
            direct,
        };
        let part = Part {
            out: Shared::new(dst),
            dst_rs,
            accumulate,
            lhs,
            b: &b,
            epilogue,
        };
        // Rows to each thread where there are enough, else panels of
        // columns: either way each element's chain is whole on one thread.
        let row_tasks = threads.min(m / MIN_TASK_ROWS).max(1);
        let panel_tasks = if m * n * k >= MIN_TASK_WORK {
            threads.min(panels).max(1)
        } else {
            1
        };
        use rayon::prelude::*;
        if row_tasks > 1 {
            let per = m.div_ceil(row_tasks);
            (0..row_tasks)
                .into_par_iter()
                .for_each(|t| part.multiply(t * per..m.min((t + 1) * per), 0..panels));
        } else if panel_tasks > 1 {
            let per = panels.div_ceil(panel_tasks);
            (0..panel_tasks)
                .into_par_iter()
                .for_each(|t| part.multiply(0..m, t * per..panels.min((t + 1) * per)));
        } else {
            part.multiply(0..m, 0..panels);
        }
    });
}

/// The right factor as panels of `NR` columns.
struct Panels<'a> {
    rhs: View<'a>,
    /// The packed panels (all of them, or the last partial one when direct).
    packed: &'a [f32],
    k: usize,
    n: usize,
    direct: bool,
}

impl Panels<'_> {
    /// Panel `p` as its first row and the stride between its rows: `NR`
    /// values of columns `p·NR..` in each.
    #[inline(always)]
    fn panel(&self, p: usize) -> (&[f32], usize) {
        let j0 = p * NR;
        if self.direct && j0 + NR <= self.n {
            (&self.rhs.data[j0..], self.rhs.rs)
        } else {
            let q = if self.direct { 0 } else { p };
            (&self.packed[q * self.k * NR..(q + 1) * self.k * NR], NR)
        }
    }
}

/// Copies the right factor's panels that are not read in place.
fn pack_rhs(out: &mut [f32], rhs: View<'_>, k: usize, n: usize, direct: bool) {
    let first = if direct { n / NR } else { 0 };
    for (q, p) in (first..n.div_ceil(NR)).enumerate() {
        let j0 = p * NR;
        let width = NR.min(n - j0);
        for kk in 0..k {
            let row = &mut out[(q * k + kk) * NR..][..NR];
            for c in 0..width {
                row[c] = rhs.data[kk * rhs.rs + (j0 + c) * rhs.cs];
            }
            row[width..].fill(0.0);
        }
    }
}

/// One product, as every task sees it.
struct Part<'a, 'b> {
    out: Shared,
    dst_rs: usize,
    /// Whether the chains start from `dst`'s values (else from 0).
    accumulate: bool,
    lhs: View<'a>,
    b: &'a Panels<'b>,
    epilogue: Option<Epilogue<'a>>,
}

impl Part<'_, '_> {
    /// The product's `rows` over the column panels `panels`: tasks given
    /// disjoint rows or disjoint panels write disjoint elements.
    fn multiply(&self, rows: Range<usize>, panels: Range<usize>) {
        if rows.is_empty() || panels.is_empty() {
            return;
        }
        let b = self.b;
        // The task's columns.
        let cols = panels.start * NR..b.n.min(panels.end * NR);
        for k0 in (0..b.k).step_by(KC) {
            let ks = k0..(k0 + KC).min(b.k);
            // MC rows at a time, so that their block of the left factor stays
            // in L2 while every panel passes over it.
            for c0 in rows.clone().step_by(MC) {
                let c1 = (c0 + MC).min(rows.end);
                for p in panels.clone() {
                    let j0 = p * NR;
                    let mut t = Tile {
                        part: self,
                        r: c0,
                        j0,
                        width: NR.min(b.n - j0),
                        p,
                        ks: ks.clone(),
                    };
                    while t.r < c1 {
                        t.r += match c1 - t.r {
                            1 => t.run::<1>(),
                            2 => t.run::<2>(),
                            3 => t.run::<3>(),
                            4 => t.run::<4>(),
                            5 => t.run::<5>(),
                            _ => t.run::<MR>(),
                        };
                    }
                }
                // Once the chains are whole (the last block of k), the
                // epilogue on the block's rows while they are in L2, over
                // every column of the task at once: on a tile's 16 columns
                // an activation's polynomial ran at its latency, not its
                // throughput (3 cycles an element for ELU, 40 % of a
                // forward pass).
                if let (Some(f), true) = (self.epilogue, ks.end == b.k) {
                    for r in c0..c1 {
                        // SAFETY: the task's rows and columns are its own.
                        let row =
                            unsafe { self.out.range(r * self.dst_rs + cols.start, cols.len()) };
                        f(cols.start, row);
                    }
                }
            }
        }
    }
}

/// One tile's rows and columns over one block of `k`.
struct Tile<'a, 'b, 'c> {
    part: &'c Part<'a, 'b>,
    /// The tile's first row (of `dst` and of `lhs`) and column.
    r: usize,
    j0: usize,
    width: usize,
    p: usize,
    ks: Range<usize>,
}

impl Tile<'_, '_, '_> {
    /// Row `i` of the tile's columns in `dst`.
    ///
    /// SAFETY: a tile's rows and columns are its task's alone
    /// ([`Part::multiply`]), and the caller holds one row at a time.
    #[inline(always)]
    #[allow(clippy::mut_from_ref)]
    unsafe fn dst_row(&self, i: usize) -> &mut [f32] {
        let at = (self.r + i) * self.part.dst_rs + self.j0;
        self.part.out.range(at, self.width)
    }

    /// Resumes `R` rows' chains from `dst` (or starts them), runs them through the block and
    /// stores them back; returns `R`.
    #[inline(always)]
    fn run<const R: usize>(&self) -> usize {
        let mut acc = [[0.0f32; NR]; R];
        let full = self.width == NR;
        // Chains start from 0 in the first block of a product that does
        // not accumulate; else from `dst`.
        let resume = self.part.accumulate || self.ks.start > 0;
        for (i, a) in acc.iter_mut().enumerate().filter(|_| resume) {
            // SAFETY: one row at a time (`dst_row`).
            let row = unsafe { self.dst_row(i) };
            // A whole tile row in one fixed-size move (a copy of `width`
            // values would be a library call per row).
            if full {
                let row: &[f32; NR] = (&*row).try_into().unwrap();
                *a = *row;
            } else {
                a[..self.width].copy_from_slice(row);
            }
        }
        let (l, rs, cs) = (self.part.lhs.data, self.part.lhs.rs, self.part.lhs.cs);
        let (panel, stride) = self.part.b.panel(self.p);
        let (k0, k1) = (self.ks.start, self.ks.end);
        // Every index below is in bounds: the panel holds rows k0..k1 of NR
        // values at `stride`, and lhs rows r..r + R at columns k0..k1
        // (checked once here, not per multiply-add).
        assert!(k1 > k0 && panel.len() >= (k1 - 1) * stride + NR);
        assert!(l.len() > (self.r + R - 1) * rs + (k1 - 1) * cs);
        let (bp, lp) = (panel.as_ptr(), l.as_ptr());
        for kk in k0..k1 {
            // SAFETY: the asserts above.
            let b: [f32; NR] = unsafe { std::ptr::read_unaligned(bp.add(kk * stride).cast()) };
            for (i, a) in acc.iter_mut().enumerate() {
                let x = unsafe { *lp.add((self.r + i) * rs + kk * cs) };
                for c in 0..NR {
                    a[c] = x.mul_add(b[c], a[c]);
                }
            }
        }
        for (i, a) in acc.iter().enumerate() {
            // SAFETY: one row at a time (`dst_row`).
            let row = unsafe { self.dst_row(i) };
            if full {
                let row: &mut [f32; NR] = row.try_into().unwrap();
                *row = *a;
            } else {
                row.copy_from_slice(&a[..self.width]);
            }
        }
        R
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(len: usize, seed: u64) -> Vec<f32> {
        let mut s = seed;
        (0..len)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s >> 40) as f32 / (1u64 << 23) as f32 - 1.0
            })
            .collect()
    }

    /// The definition, element by element.
    #[allow(clippy::too_many_arguments)]
    fn chain(
        m: usize,
        n: usize,
        k: usize,
        dst: &mut [f32],
        dst_rs: usize,
        accumulate: bool,
        l: View<'_>,
        r: View<'_>,
    ) {
        for i in 0..m {
            for j in 0..n {
                let mut acc = if accumulate { dst[i * dst_rs + j] } else { 0.0 };
                for kk in 0..k {
                    acc = l.data[i * l.rs + kk * l.cs].mul_add(r.data[kk * r.rs + j * r.cs], acc);
                }
                dst[i * dst_rs + j] = acc;
            }
        }
    }

    /// Every layout the learner multiplies in (row-major, and either factor
    /// transposed), at sizes with partial tiles, panels and blocks of k,
    /// at 1 and 3 threads: bit for bit the one chain per element, and
    /// within f32's rounding of the f64 product.
    #[test]
    fn every_element_is_one_fma_chain_whatever_the_split() {
        for &(m, n, k) in &[
            (1, 1, 1),
            (7, 12, 90),
            (13, 17, 5),
            (64, 128, 90),
            (130, 33, 600),
            (600, 20, 40),
            (12, 90, 1000),
            // Few rows, much work: shared between threads by columns.
            (20, 70, 1200),
            (5, 3, 0),
        ] {
            for (l_t, r_t) in [(false, false), (true, false), (false, true)] {
                let l = values(m * k.max(1), 1 + m as u64);
                let r = values(k.max(1) * n, 2 + n as u64);
                let lv = if l_t {
                    View {
                        data: &l,
                        rs: 1,
                        cs: m,
                    }
                } else {
                    View {
                        data: &l,
                        rs: k,
                        cs: 1,
                    }
                };
                let rv = if r_t {
                    View {
                        data: &r,
                        rs: 1,
                        cs: k,
                    }
                } else {
                    View {
                        data: &r,
                        rs: n,
                        cs: 1,
                    }
                };
                for accumulate in [false, true] {
                    let start = values(m * (n + 3), 9);
                    let mut want = start.clone();
                    chain(m, n, k, &mut want, n + 3, accumulate, lv, rv);
                    for threads in [1, 3] {
                        let mut got = start.clone();
                        matmul(m, n, k, &mut got, n + 3, accumulate, lv, rv, None, threads);
                        // Bit for bit, the padding between rows included
                        // (untouched).
                        assert!(
                            got.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()),
                            "{m}×{n}×{k} transposed {l_t}/{r_t} accumulate {accumulate} threads {threads}"
                        );
                    }
                    // Against f64: the error of a k-term f32 sum.
                    for i in 0..m {
                        for j in 0..n {
                            let mut exact = if accumulate {
                                start[i * (n + 3) + j] as f64
                            } else {
                                0.0
                            };
                            for kk in 0..k {
                                exact += lv.data[i * lv.rs + kk * lv.cs] as f64
                                    * rv.data[kk * rv.rs + j * rv.cs] as f64;
                            }
                            let e = (want[i * (n + 3) + j] as f64 - exact).abs();
                            assert!(
                                e <= 1e-6 * (k as f64 + 1.0),
                                "{e} at {i},{j} of {m}×{n}×{k}"
                            );
                        }
                    }
                }
            }
        }
    }

    /// The epilogue sees each element once, after its whole chain, and
    /// knows its column: as the chain then the function, element by element.
    #[test]
    fn the_epilogue_runs_once_on_each_final_element() {
        let f = |j0: usize, row: &mut [f32]| {
            for (c, x) in row.iter_mut().enumerate() {
                *x = x.max(0.0) * 0.5 + (j0 + c) as f32;
            }
        };
        for &(m, n, k) in &[(7, 40, 600), (300, 17, 9), (20, 70, 1200), (4, 5, 0)] {
            let (l, r) = (values(m * k.max(1), 3), values(k.max(1) * n, 4));
            let lv = View {
                data: &l,
                rs: k,
                cs: 1,
            };
            let rv = View {
                data: &r,
                rs: n,
                cs: 1,
            };
            let mut want = vec![0.0; m * n];
            chain(m, n, k, &mut want, n, false, lv, rv);
            for row in want.chunks_mut(n) {
                f(0, row);
            }
            for threads in [1, 2] {
                let mut got = vec![f32::NAN; m * n];
                matmul(m, n, k, &mut got, n, false, lv, rv, Some(&f), threads);
                assert!(
                    got.iter()
                        .zip(&want)
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{m}×{n}×{k} threads {threads}"
                );
            }
        }
    }
}
