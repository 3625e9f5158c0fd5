//! Multi-layer perceptrons on batches, forward and backward, on
//! [`crate::matmul`]'s products. Parameters and gradients are flat `f32` buffers (per layer: the
//! weight matrix `out × in`, row-major, then the bias), so that the optimiser,
//! checkpoints and gradient clipping see one vector. This is the one
//! interface the learner uses for network math (a GPU implementation would
//! replace this module, not PPO).

use crate::matmul::{Epilogue, Shared, View};
use serde::{Deserialize, Serialize};

/// `exp(x)` for x ≤ 0 without a library call, so that a loop over a layer
/// vectorises: Cody–Waite reduction by ln 2 and a degree-6 polynomial
/// (relative error ~2e-7, as single precision allows).
#[inline(always)]
fn exp_nonpositive(x: f32) -> f32 {
    // Rounding by adding 1.5·2²³ leaves n in the low mantissa bits, so 2ⁿ
    // is built with integer operations only (Rust's saturating float→int
    // cast would not vectorise).
    const SHIFTER: f32 = 12_582_912.0;
    let x = x.max(-87.0);
    let t = x * std::f32::consts::LOG2_E + SHIFTER;
    let n = t - SHIFTER;
    let r = x - n * 0.693_145_75 - n * 1.428_606_8e-6;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (0.166_666_67 + r * (0.041_666_42 + r * (0.008_333_03 + r * 0.001_389_5)))));
    let two_n = f32::from_bits(t.to_bits().wrapping_sub(0x4b40_0000).wrapping_add(127) << 23);
    p * two_n
}

/// Hidden-layer nonlinearity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    #[default]
    Elu,
    Relu,
    Tanh,
}

impl Activation {
    /// `x = act(x)` in place over a row: one loop per activation,
    /// branch-free inside, so that it vectorises.
    fn apply_in_place(self, x: &mut [f32]) {
        match self {
            Activation::Elu => {
                for x in x.iter_mut() {
                    let e = exp_nonpositive(x.min(0.0)) - 1.0;
                    *x = if *x > 0.0 { *x } else { e };
                }
            }
            Activation::Relu => {
                for x in x.iter_mut() {
                    *x = x.max(0.0);
                }
            }
            Activation::Tanh => {
                for x in x.iter_mut() {
                    *x = x.tanh();
                }
            }
        }
    }

    /// `dz = da ⊙ act'(z)`, with act' written in terms of the output `a`
    /// alone (ELU and ReLU: a > 0 exactly where z > 0), so that the tape
    /// keeps outputs only.
    fn backward_slice(self, a: &[f32], da: &[f32], dz: &mut [f32]) {
        // Zipped, so that no index is checked and the loops vectorise.
        let each = dz.iter_mut().zip(a.iter().zip(da));
        match self {
            Activation::Elu => {
                for (dz, (&a, &da)) in each {
                    *dz = da * if a > 0.0 { 1.0 } else { a + 1.0 };
                }
            }
            Activation::Relu => {
                for (dz, (&a, &da)) in each {
                    *dz = if a > 0.0 { da } else { 0.0 };
                }
            }
            Activation::Tanh => {
                for (dz, (&a, &da)) in each {
                    *dz = da * (1.0 - a * a);
                }
            }
        }
    }
}

/// Splits `rows` rows into one block per thread (at least 256 rows each),
/// as `(blocks, rows per block)`, so that element-wise passes, a real share of
/// the work, run on every thread; the split depends on the thread count
/// only, which keeps reductions over blocks deterministic.
fn row_blocks(threads: usize, rows: usize) -> (usize, usize) {
    let blocks = threads.max(1).min(rows.div_ceil(256)).max(1);
    (blocks, rows.div_ceil(blocks).max(1))
}

/// Runs `f(first_row, row_count, block_index)` for every row block, in parallel when `threads > 1`.
fn for_row_blocks(threads: usize, rows: usize, f: impl Fn(usize, usize, usize) + Sync) {
    use rayon::prelude::*;
    let (blocks, per) = row_blocks(threads, rows);
    let block = |k: usize| {
        let first = k * per;
        let n = per.min(rows.saturating_sub(first));
        if n > 0 {
            f(first, n, k);
        }
    };
    if blocks > 1 {
        (0..blocks).into_par_iter().for_each(block);
    } else {
        block(0);
    }
}

/// The arithmetic of a pass's matrix products.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    /// f32 throughout ([`crate::matmul`]).
    #[default]
    F32,
    /// bf16 inputs with f32 accumulation on AMX or AVX512-BF16
    /// ([`crate::bf16`]), where a product fills whole tiles (at least 32
    /// rows, 16 columns and 32 of the inner dimension); f32 for the small
    /// ones (the output layers).
    Bf16,
}

/// `dst (m×n, row-major with row stride dst_rs) = [dst +] lhs · rhs` in
/// `precision`, then `epilogue` on each final piece of the output; `packed`:
/// `rhs` packed before, for bf16.
#[allow(clippy::too_many_arguments)]
fn product(
    precision: Precision,
    (m, n, k): (usize, usize, usize),
    dst: &mut [f32],
    dst_rs: usize,
    accumulate: bool,
    lhs: View<'_>,
    rhs: View<'_>,
    packed: Option<&crate::bf16::PackedB>,
    epilogue: Option<Epilogue<'_>>,
    threads: usize,
) {
    if precision == Precision::Bf16 && fills_tiles(m, n, k) {
        match packed {
            Some(b) => {
                crate::bf16::matmul_packed(m, dst, dst_rs, accumulate, lhs, b, epilogue, threads)
            }
            None => crate::bf16::matmul(
                m, n, k, dst, dst_rs, accumulate, lhs, rhs, epilogue, threads,
            ),
        }
    } else {
        crate::matmul::matmul(
            m, n, k, dst, dst_rs, accumulate, lhs, rhs, epilogue, threads,
        );
    }
}

/// A row-major matrix with `cols` columns (`transposed`: its transpose's view).
fn view(data: &[f32], cols: usize, transposed: bool) -> View<'_> {
    let (rs, cs) = if transposed { (1, cols) } else { (cols, 1) };
    View { data, rs, cs }
}

/// Whether an m × n × k product goes to bf16: it fills whole tiles.
fn fills_tiles(m: usize, n: usize, k: usize) -> bool {
    m >= 32 && n >= 16 && k >= 32
}

/// An MLP's weight matrices packed for bf16 products (each layer's Wᵀ for
/// the forward pass and W for the input gradients): made once after each
/// parameter update and read by every block of rows until the next.
#[derive(Clone, Debug, Default)]
pub struct PackedWeights {
    forward: Vec<crate::bf16::PackedB>,
    backward: Vec<crate::bf16::PackedB>,
}

/// The shape of an MLP: `sizes[0]` inputs, hidden layers, `sizes.last()` outputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mlp {
    pub sizes: Vec<usize>,
    pub activation: Activation,
}

/// Activations kept by a forward pass for the backward pass.
#[derive(Clone, Debug, Default)]
pub struct Tape {
    /// The matrix products' arithmetic (f32 unless set).
    precision: Precision,
    batch: usize,
    /// Per layer: the outputs a (batch × out); the backward pass needs
    /// no pre-activations.
    a: Vec<Vec<f32>>,
    /// dL/da of each layer's output, and dL/dz.
    grad_a: Vec<Vec<f32>>,
    dz: Vec<Vec<f32>>,
    /// Per row block, a layer's Σ_rows dZ (threads × out).
    partial_bias: Vec<f32>,
}

impl Mlp {
    pub fn new(sizes: Vec<usize>, activation: Activation) -> Self {
        assert!(sizes.len() >= 2, "an MLP needs inputs and outputs");
        Self { sizes, activation }
    }

    pub fn inputs(&self) -> usize {
        self.sizes[0]
    }
    pub fn outputs(&self) -> usize {
        *self.sizes.last().unwrap()
    }
    pub fn layers(&self) -> usize {
        self.sizes.len() - 1
    }

    /// Offsets of layer `l`'s weights and bias in the parameter vector.
    pub fn layout(&self, l: usize) -> (usize, usize) {
        let mut offset = 0;
        for i in 0..l {
            offset += self.sizes[i + 1] * (self.sizes[i] + 1);
        }
        (offset, offset + self.sizes[l + 1] * self.sizes[l])
    }

    pub fn parameter_count(&self) -> usize {
        (0..self.layers())
            .map(|l| self.sizes[l + 1] * (self.sizes[l] + 1))
            .sum()
    }

    /// Orthogonal-like initialisation as rsl_rl's default (PyTorch's
    /// `nn.Linear`: uniform ±1/√fan_in for weights and biases).
    pub fn init(&self, params: &mut [f32], mut uniform: impl FnMut() -> f32) {
        for l in 0..self.layers() {
            let (w, b) = self.layout(l);
            let bound = 1.0 / (self.sizes[l] as f32).sqrt();
            let end = b + self.sizes[l + 1];
            for p in &mut params[w..end] {
                *p = (2.0 * uniform() - 1.0) * bound;
            }
        }
    }

    /// Packs the weight matrices of `params` for bf16 passes
    /// ([`Mlp::forward_packed`], [`Mlp::backward_packed`]), reusing `packed`.
    pub fn pack_weights(&self, params: &[f32], packed: &mut PackedWeights) {
        use crate::bf16::PackedB;
        let layers = self.layers();
        packed.forward.resize_with(layers, PackedB::new);
        packed.backward.resize_with(layers, PackedB::new);
        for l in 0..layers {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let (w, b) = self.layout(l);
            let data = &params[w..b];
            // Forward: x Wᵀ, Wᵀ being n_in × n_out. Input gradients: dZ W
            // (none for the first layer). Only what goes to the tiles: a
            // product that does not fill them never reads its pack.
            if fills_tiles(32, n_out, n_in) {
                packed.forward[l].pack(view(data, n_in, true), n_in, n_out);
            }
            if l > 0 && fills_tiles(32, n_in, n_out) {
                packed.backward[l].pack(view(data, n_in, false), n_out, n_in);
            }
        }
    }

    /// Forward pass of `batch` rows of `input`; the output is
    /// `tape.output()` (batch × outputs). The last layer is linear.
    pub fn forward(
        &self,
        params: &[f32],
        input: &[f32],
        batch: usize,
        tape: &mut Tape,
        threads: usize,
    ) {
        self.forward_packed(params, None, input, batch, tape, threads);
    }

    /// [`Mlp::forward`] with the weights also packed ([`Mlp::pack_weights`]
    /// of the same `params`), which bf16 passes then do not pack again.
    pub fn forward_packed(
        &self,
        params: &[f32],
        packed: Option<&PackedWeights>,
        input: &[f32],
        batch: usize,
        tape: &mut Tape,
        threads: usize,
    ) {
        let layers = self.layers();
        let precision = tape.precision;
        tape.batch = batch;
        tape.a.resize_with(layers, Vec::new);
        tape.grad_a.resize_with(layers, Vec::new);
        for l in 0..layers {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let (w, b) = self.layout(l);
            let (below, rest) = tape.a.split_at_mut(l);
            let out = &mut rest[0];
            out.resize(batch * n_out, 0.0);
            // a = act(x Wᵀ + bias), the bias and activation on each piece
            // of the product as it is made, while it is in registers.
            let x: &[f32] = if l == 0 { input } else { &below[l - 1] };
            let bias = &params[b..b + n_out];
            let act = (l + 1 < layers).then_some(self.activation);
            let finish = |j0: usize, row: &mut [f32]| {
                for (x, b) in row.iter_mut().zip(&bias[j0..]) {
                    *x += b;
                }
                if let Some(act) = act {
                    act.apply_in_place(row);
                }
            };
            product(
                precision,
                (batch, n_out, n_in),
                out,
                n_out,
                false,
                view(x, n_in, false),
                view(&params[w..b], n_in, true),
                packed.map(|p| &p.forward[l]),
                Some(&finish),
                threads,
            );
        }
    }

    /// Backward pass: given dL/d(output) (batch × outputs), adds dL/dθ to
    /// `grads` (same layout as the parameters).
    pub fn backward(
        &self,
        params: &[f32],
        input: &[f32],
        tape: &mut Tape,
        grad_output: &[f32],
        grads: &mut [f32],
        threads: usize,
    ) {
        self.backward_packed(params, None, input, tape, grad_output, grads, threads);
    }

    /// [`Mlp::backward`] with the weights also packed, as [`Mlp::forward_packed`].
    #[allow(clippy::too_many_arguments)]
    pub fn backward_packed(
        &self,
        params: &[f32],
        packed: Option<&PackedWeights>,
        input: &[f32],
        tape: &mut Tape,
        grad_output: &[f32],
        grads: &mut [f32],
        threads: usize,
    ) {
        let layers = self.layers();
        let (batch, precision) = (tape.batch, tape.precision);
        tape.dz.resize_with(layers, Vec::new);
        for l in (0..layers).rev() {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let (w, b) = self.layout(l);
            let Tape {
                a,
                grad_a,
                dz,
                partial_bias,
                ..
            } = tape;
            // dL/dz = dL/da ⊙ act'(z); dL/da comes from the layer above.
            let upstream: &[f32] = if l + 1 == layers {
                grad_output
            } else {
                &grad_a[l]
            };
            let dz_l = &mut dz[l];
            dz_l.resize(batch * n_out, 0.0);
            // On every thread: dZ of a block of rows, and that block's Σ_rows dZ.
            let act = (l + 1 < layers).then_some(self.activation);
            partial_bias.clear();
            partial_bias.resize(threads.max(1) * n_out, 0.0);
            let (dz_view, partial) = (Shared::new(dz_l), Shared::new(partial_bias));
            let a_l = &a[l];
            for_row_blocks(threads, batch, |first, rows, k| {
                let r = first * n_out..(first + rows) * n_out;
                // SAFETY: row blocks, and block indices, are disjoint.
                let (dz, sum) = unsafe {
                    (
                        dz_view.range(r.start, r.len()),
                        partial.range(k * n_out, n_out),
                    )
                };
                for (row, first) in dz.chunks_mut(n_out).zip(r.step_by(n_out)) {
                    let span = first..first + n_out;
                    match act {
                        Some(act) => act.backward_slice(&a_l[span.clone()], &upstream[span], row),
                        None => row.copy_from_slice(&upstream[span]),
                    }
                    for (s, d) in sum.iter_mut().zip(row.iter()) {
                        *s += d;
                    }
                }
            });
            // db += Σ_rows dZ, the blocks summed in a fixed order.
            for sum in partial_bias.chunks(n_out) {
                for (g, s) in grads[b..b + n_out].iter_mut().zip(sum) {
                    *g += s;
                }
            }
            // dW (out × in) += dZᵀ X
            let x: &[f32] = if l == 0 { input } else { &a[l - 1] };
            product(
                precision,
                (n_out, n_in, batch),
                &mut grads[w..b],
                n_in,
                true,
                view(dz_l, n_out, true),
                view(x, n_in, false),
                None,
                None,
                threads,
            );
            // dL/da of the layer below = dZ W
            if l > 0 {
                let below = &mut grad_a[l - 1];
                below.resize(batch * n_in, 0.0);
                product(
                    precision,
                    (batch, n_in, n_out),
                    below,
                    n_in,
                    false,
                    view(dz_l, n_out, false),
                    view(&params[w..b], n_in, false),
                    packed.map(|p| &p.backward[l]),
                    None,
                    threads,
                );
            }
        }
    }
}

impl Tape {
    /// A tape whose passes multiply in `precision`.
    pub fn with_precision(precision: Precision) -> Self {
        Self {
            precision,
            ..Self::default()
        }
    }

    pub fn output(&self) -> &[f32] {
        self.a.last().map_or(&[], |a| a.as_slice())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rng(seed: &mut u64) -> f32 {
        *seed ^= *seed << 13;
        *seed ^= *seed >> 7;
        *seed ^= *seed << 17;
        (*seed >> 40) as f32 / (1u64 << 24) as f32
    }

    #[test]
    fn the_fast_exponential_is_accurate() {
        let mut worst = 0.0f64;
        let mut x = -30.0f64;
        while x <= 0.0 {
            let got = exp_nonpositive(x as f32) as f64;
            let want = (x as f32 as f64).exp();
            worst = worst.max((got - want).abs() / want);
            x += 0.001;
        }
        assert!(worst < 5e-7, "worst relative error {worst:e}");
        assert_eq!(exp_nonpositive(0.0), 1.0);
        assert!(exp_nonpositive(-200.0) >= 0.0 && exp_nonpositive(-200.0) < 1e-37);
    }

    #[test]
    fn forward_matches_a_hand_computed_network() {
        // 2 → 2 (ELU) → 1: W1 = [[1, −1], [0.5, 2]], b1 = [0, −1]; W2 = [[1, 3]], b2 = [0.5].
        let mlp = Mlp::new(vec![2, 2, 1], Activation::Elu);
        let params = [1.0, -1.0, 0.5, 2.0, 0.0, -1.0, 1.0, 3.0, 0.5];
        let mut tape = Tape::default();
        mlp.forward(&params, &[0.3, 0.2], 1, &mut tape, 1);
        // z1 = [0.1, 0.15 + 0.4 − 1 = −0.45]; a1 = [0.1, e^−0.45 − 1]
        let want = 0.1 + 3.0 * ((-0.45f32).exp() - 1.0) + 0.5;
        assert!(
            (tape.output()[0] - want).abs() < 1e-6,
            "{} vs {want}",
            tape.output()[0]
        );
    }

    #[test]
    fn every_gradient_matches_finite_differences() {
        for act in [Activation::Elu, Activation::Tanh] {
            let mlp = Mlp::new(vec![5, 7, 6, 3], act);
            let mut seed = 7u64;
            let mut params = vec![0.0; mlp.parameter_count()];
            mlp.init(&mut params, || rng(&mut seed));
            let batch = 4;
            let input: Vec<f32> = (0..batch * 5).map(|_| rng(&mut seed) * 2.0 - 1.0).collect();
            let weights: Vec<f32> = (0..batch * 3).map(|_| rng(&mut seed) - 0.5).collect();
            // L = Σ weights ⊙ output
            let loss = |p: &[f32]| -> f64 {
                let mut t = Tape::default();
                mlp.forward(p, &input, batch, &mut t, 1);
                t.output()
                    .iter()
                    .zip(&weights)
                    .map(|(o, w)| (*o as f64) * (*w as f64))
                    .sum()
            };
            let mut tape = Tape::default();
            mlp.forward(&params, &input, batch, &mut tape, 1);
            let mut grads = vec![0.0; params.len()];
            mlp.backward(&params, &input, &mut tape, &weights, &mut grads, 1);
            let mut worst: f64 = 0.0;
            for i in 0..params.len() {
                let h = 1e-2;
                let mut p = params.clone();
                p[i] += h;
                let up = loss(&p);
                p[i] -= 2.0 * h;
                let down = loss(&p);
                let numeric = (up - down) / (2.0 * h as f64);
                worst = worst.max((numeric - grads[i] as f64).abs() / (1e-3 + numeric.abs()));
            }
            assert!(
                worst < 2e-2,
                "{act:?}: worst relative gradient error {worst:e}"
            );
        }
    }

    /// Mixed precision against f32 on a network and batch of a real
    /// update's shape (every hidden product in bf16): outputs within 1 % and
    /// each layer's weight and bias gradients within 2 % (relative norms),
    /// where bf16's 8-bit mantissa rounds each input by up to 0.4 %.
    #[test]
    fn bf16_products_agree_with_f32_in_outputs_and_gradients() {
        if !crate::bf16::available() {
            eprintln!("neither AMX-BF16 nor AVX512-BF16 here: skipped");
            return;
        }
        let mlp = Mlp::new(vec![48, 256, 128, 12], Activation::Elu);
        let mut seed = 5u64;
        let mut params = vec![0.0; mlp.parameter_count()];
        mlp.init(&mut params, || rng(&mut seed));
        let batch = 300;
        let input: Vec<f32> = (0..batch * 48)
            .map(|_| 4.0 * rng(&mut seed) - 2.0)
            .collect();
        let upstream: Vec<f32> = (0..batch * 12).map(|_| rng(&mut seed) - 0.5).collect();
        let run = |precision: Precision| {
            let mut tape = Tape::with_precision(precision);
            mlp.forward(&params, &input, batch, &mut tape, 1);
            let out = tape.output().to_vec();
            let mut grads = vec![0.0; params.len()];
            mlp.backward(&params, &input, &mut tape, &upstream, &mut grads, 1);
            (out, grads)
        };
        let (out32, g32) = run(Precision::F32);
        let (out16, g16) = run(Precision::Bf16);
        // With the weights packed once (the bias and activation then run on
        // each piece of the product as it is made): the same numbers.
        let mut packed = PackedWeights::default();
        mlp.pack_weights(&params, &mut packed);
        let mut tape = Tape::with_precision(Precision::Bf16);
        mlp.forward_packed(&params, Some(&packed), &input, batch, &mut tape, 1);
        assert_eq!(tape.output(), &out16[..], "packed forward");
        let mut grads = vec![0.0; params.len()];
        mlp.backward_packed(
            &params,
            Some(&packed),
            &input,
            &mut tape,
            &upstream,
            &mut grads,
            1,
        );
        assert_eq!(grads, g16, "packed backward");
        let relative = |a: &[f32], b: &[f32]| {
            let d: f64 = a.iter().zip(b).map(|(x, y)| ((x - y) as f64).powi(2)).sum();
            let n: f64 = b.iter().map(|y| (*y as f64).powi(2)).sum();
            (d / n).sqrt()
        };
        let e = relative(&out16, &out32);
        assert!(e > 0.0 && e < 1e-2, "outputs differ by {e:e}");
        for l in 0..mlp.layers() {
            let (w, b) = mlp.layout(l);
            let end = b + mlp.sizes[l + 1];
            let (ew, eb) = (
                relative(&g16[w..b], &g32[w..b]),
                relative(&g16[b..end], &g32[b..end]),
            );
            eprintln!("layer {l}: weight gradients {ew:.2e}, bias {eb:.2e}");
            assert!(ew < 2e-2 && eb < 2e-2, "layer {l}: {ew:e}, {eb:e}");
        }
    }
}
