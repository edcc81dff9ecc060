//! A module's run over a whole input sequence with two time steps in flight, so that each
//! pass over the recurrent matrix W serves two steps and reads only half of W.
//!
//! # Why
//!
//! Eq. 2.1, `x(t) = (1 − α) x(t−1) + α tanh(W_in [1; u(t)] + W x(t−1))`, reads all of W once per
//! step. For the thesis's 1000-neuron ESN modules W is 8 MB: larger than a core's L2, so a run
//! is bound by how fast the last-level cache streams W (the products of [`crate::kernel`] run
//! near that rate). The recurrence forbids computing two steps' products from one read of W
//! in general, but not for all of W: the rows of x(t) come out panel by panel, and as soon as
//! panel c of x(t) is known, every tile of W in column panel c can take its part of
//! `W x(t)` for step t + 1 while it is loaded for step t.
//!
//! # The sweeps
//!
//! W is cut into blocks of [`BLOCK_PANELS`] row panels, B = 16 rows in f64 and 32 in f32
//! (the two steps' partial sums of one block fill eight AVX2 registers, and the block's two
//! panels stream side by side), and each block row into tiles of B columns (tile (p, c): row block
//! p, column block c; P blocks in all). Sweep k finishes step k ("finishing") and starts step
//! k + 1 ("leading"):
//!
//! - sweep 0 goes up (p = 0, 1, …): step 0 takes every tile of row block p, column blocks in
//!   ascending order; step 1 takes the tiles c < p (their x(0) is known: rows finish in order);
//! - odd sweeps go down (p = P−1, …, 0): step k takes tiles c ≥ p (it had c < p while leading),
//!   step k + 1 takes tiles c > p (blocks above p finished first in this sweep);
//! - even sweeps after the first go up: step k takes tiles c ≤ p (it had c > p), step k + 1
//!   takes c < p.
//!
//! After sweep 0, a sweep reads the tiles on one side of the diagonal and the diagonal:
//! (P² + P) / 2 of the P² tiles. A row block is finished (`x = (1−α) x + α tanh(acc)`) as soon
//! as its finishing step has taken its last tile.
//!
//! # The order of the sums
//!
//! Each `(W x(t−1))_i` is still one chain of rounded multiplies and adds, started from the
//! input term `W_in,i0 + W_in,i1 u_1 + …` (in that order). Steps 0 and all odd steps add the
//! columns in ascending order, j = 0 … N−1, as [`crate::kernel`] does. Even steps t ≥ 2 add
//! the columns after row i's own block first (ascending), then those from 0 up to the end of
//! its own block (ascending): the same terms, rotated. So results differ from the one-step
//! product's in the last bits, and are the same on every CPU and for every thread count (the
//! order is fixed; no fused multiply–add). Measured on the 2-core development machine (AMD
//! EPYC Zen 3, BENCHMARKS.md, issue 12): a 1000-neuron module's 608 steps take ~1.5× less
//! time than step by step; a 100-neuron one (W in L2) gains nothing, so reBASICS's candidates,
//! which decide after every step, run step by step ([`crate::module::EsnModule::step`], and
//! their f32 screening run in [`crate::rebasics`]).

use crate::activation::Activation;
use crate::kernel::Kernel;

/// Row panels per block of a sweep (module docs): two panels of [`crate::kernel::Lane::PANEL`]
/// rows (16 rows of f64, 32 of f32), whose two steps' sums fill eight AVX2 registers.
pub const BLOCK_PANELS: usize = 2;

/// One module's run: eq. 2.1 from x(−1) = 0 over `steps` steps.
#[derive(Debug, Clone, Copy)]
pub struct Run<'a, T> {
    /// N.
    pub n: usize,
    /// W in the row panels of [`crate::kernel`] (already rescaled).
    pub w: &'a [T],
    /// `W_in`, N × (1 + D), row-major (column 0 multiplies the constant 1).
    pub w_in: &'a [T],
    /// D.
    pub inputs: usize,
    /// The leak α.
    pub a: T,
    /// `1 − α`.
    pub b: T,
    /// The unit whose x(t) is returned.
    pub readout: usize,
    /// Steps.
    pub steps: usize,
    /// u(t), `steps` × D, row-major.
    pub u: &'a [T],
}

impl<T: Activation> Run<'_, T> {
    /// The readout unit's x(t) at every step, on the fastest kernel.
    pub fn readout(&self) -> Vec<T> {
        self.readout_with(Kernel::best())
    }

    /// [`Run::readout`] on a given kernel (one this CPU does not run falls back to the
    /// portable one; all give the same bits).
    pub fn readout_with(&self, kernel: Kernel) -> Vec<T> {
        assert!(self.n == 0 || self.readout < self.n, "readout unit outside the module");
        let mut stepper = Stepper::new(*self, kernel);
        let mut out = Vec::with_capacity(self.steps);
        while let Some(x) = stepper.advance() {
            out.push(x[self.readout]);
        }
        out
    }
}

/// A [`Run`] step by step: [`Stepper::advance`] finishes the next step (one sweep, which
/// also starts the step after it) and gives its state, so a caller can stop after any step.
#[derive(Debug, Clone)]
pub struct Stepper<'a, T> {
    run: Run<'a, T>,
    kernel: Kernel,
    /// The next step to finish.
    k: usize,
    /// x(k − 1): read by the finishing step; after a sweep, the state it finished.
    x_prev: Vec<T>,
    /// x(k), written panel by panel during the sweep.
    x_cur: Vec<T>,
    /// Step k's sums and step k + 1's.
    acc_fin: Vec<T>,
    acc_lead: Vec<T>,
    /// `W_in` by columns ([`input_columns`]).
    w_in_cols: Vec<T>,
}

impl<'a, T: Activation> Stepper<'a, T> {
    /// Ready to finish step 0 (x(−1) = 0). Panics if the slices do not match the sizes.
    pub fn new(run: Run<'a, T>, kernel: Kernel) -> Self {
        let Run { n, w, w_in, inputs, steps, u, .. } = run;
        assert_eq!(u.len(), steps * inputs, "inputs do not match {steps} steps of {inputs}");
        let len = n.div_ceil(T::PANEL) * T::PANEL;
        assert_eq!(w.len(), len * n, "panel data does not match {n} neurons");
        assert_eq!(w_in.len(), n * (1 + inputs), "input weights do not match {n} neurons");
        let w_in_cols = input_columns(w_in, n, inputs);
        let mut acc_fin = vec![T::default(); len];
        if steps > 0 {
            input_term_columns(kernel, &w_in_cols, &u[..inputs], &mut acc_fin[..n]);
        }
        let zeros = vec![T::default(); len];
        Self {
            run,
            kernel,
            k: 0,
            x_prev: zeros.clone(),
            x_cur: zeros.clone(),
            acc_fin,
            acc_lead: zeros,
            w_in_cols,
        }
    }

    /// Finishes the next step t and returns x(t) (N values), or `None` after the last step.
    pub fn advance(&mut self) -> Option<&[T]> {
        let Run { n, inputs, steps, u, .. } = self.run;
        let k = self.k;
        if k >= steps || n == 0 {
            return None;
        }
        if k + 1 < steps {
            let next = &u[(k + 1) * inputs..(k + 2) * inputs];
            input_term_columns(self.kernel, &self.w_in_cols, next, &mut self.acc_lead[..n]);
        }
        let mut s = Sweep {
            run: &self.run,
            k,
            x_prev: &self.x_prev,
            x_cur: &mut self.x_cur,
            acc_fin: &mut self.acc_fin,
            acc_lead: &mut self.acc_lead,
        };
        sweep(self.kernel, &mut s);
        std::mem::swap(&mut self.x_prev, &mut self.x_cur);
        std::mem::swap(&mut self.acc_fin, &mut self.acc_lead);
        self.k += 1;
        Some(&self.x_prev[..n])
    }
}

/// One sweep's inputs and outputs.
struct Sweep<'s, 'a, T> {
    run: &'s Run<'a, T>,
    k: usize,
    x_prev: &'s [T],
    x_cur: &'s mut [T],
    acc_fin: &'s mut [T],
    acc_lead: &'s mut [T],
}

/// [`sweep_portable`] on `kernel`.
fn sweep<T: Activation>(kernel: Kernel, s: &mut Sweep<'_, '_, T>) {
    crate::kernel::dispatch!(kernel, sweep_avx512, sweep_avx2, sweep_portable, (s))
}

crate::kernel::target_wrappers!(sweep_avx512, sweep_avx2 => sweep_portable
    <T: Activation>(s: &mut Sweep<'_, '_, T>));

/// Which way a sweep goes and which tiles each of its two steps takes.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Direction {
    /// Sweep 0: the finishing step takes every tile.
    First,
    /// Down: finishing c ≥ p, leading c > p.
    Down,
    /// Up: finishing c ≤ p, leading c < p.
    Up,
}

/// Sweep k (module docs): finishes step k into `x_cur` and adds step k + 1's terms it can.
#[inline(always)]
fn sweep_portable<T: Activation>(s: &mut Sweep<'_, '_, T>) {
    match T::PANEL {
        8 => sweep_panels::<T, 8>(s),
        _ => sweep_panels::<T, 16>(s),
    }
}

/// [`sweep_portable`] for panels of `P` rows.
#[inline(always)]
fn sweep_panels<T: Activation, const P: usize>(s: &mut Sweep<'_, '_, T>) {
    let n = s.run.n;
    let panels = n.div_ceil(P);
    let blocks = panels.div_ceil(BLOCK_PANELS);
    let direction = match s.k {
        0 => Direction::First,
        _ if s.k % 2 == 1 => Direction::Down,
        _ => Direction::Up,
    };
    for step in 0..blocks {
        let q = if direction == Direction::Down { blocks - 1 - step } else { step };
        let first = q * BLOCK_PANELS;
        if panels - first >= 2 {
            block::<T, P, 2>(s, direction, first);
        } else {
            block::<T, P, 1>(s, direction, first);
        }
    }
}

/// Sweep `s`'s work on the block of `R` row panels of `P` rows from panel `first` on.
#[inline(always)]
fn block<T: Activation, const P: usize, const R: usize>(
    s: &mut Sweep<'_, '_, T>,
    direction: Direction,
    first: usize,
) {
    let Run { n, w, a, b, steps, .. } = *s.run;
    let lead = s.k + 1 < steps;
    let stride = n * P;
    let data: [&[[T; P]]; R] = std::array::from_fn(|g| {
        w[(first + g) * stride..(first + g + 1) * stride].as_chunks::<P>().0
    });
    let rows = first * P..(first + R) * P;
    let load = |acc: &[T]| -> [[T; P]; R] {
        std::array::from_fn(|g| acc[rows.start + g * P..][..P].try_into().expect("a panel"))
    };
    let mut fin = load(s.acc_fin);
    let mut ld = load(s.acc_lead);
    // Column ranges: [own, after) is the block's own columns.
    let own = rows.start;
    let after = rows.end.min(n);
    let (x_prev, x_cur) = (s.x_prev, &mut *s.x_cur);
    match direction {
        Direction::First => {
            both(data, 0, own, x_prev, x_cur, &mut fin, &mut ld, lead);
            one(data, own, n, x_prev, &mut fin);
        }
        Direction::Down => {
            one(data, own, after, x_prev, &mut fin);
            both(data, after, n, x_prev, x_cur, &mut fin, &mut ld, lead);
        }
        Direction::Up => {
            both(data, 0, own, x_prev, x_cur, &mut fin, &mut ld, lead);
            one(data, own, after, x_prev, &mut fin);
        }
    }
    s.acc_lead[rows.clone()].copy_from_slice(ld.as_flattened());
    // Step k's rows of the block are complete: x(k) = b x(k−1) + a tanh(acc), one
    // elementwise pass (it vectorises, tanh included).
    let sums = &fin.as_flattened()[..after - own];
    for ((x, &xp), &t) in x_cur[own..after].iter_mut().zip(&x_prev[own..after]).zip(sums) {
        *x = b * xp + a * t.tanh_of();
    }
}

/// `acc_i = W_in,i0 + W_in,i1 u_1 + …` (in that order) for every row i (also the first part
/// of [`crate::module::EsnModule::step`]).
#[inline(always)]
pub(crate) fn input_term<T: Activation>(w_in: &[T], inputs: usize, u: &[T], acc: &mut [T]) {
    for (i, s) in acc.iter_mut().enumerate() {
        let row = &w_in[i * (1 + inputs)..(i + 1) * (1 + inputs)];
        let mut v = row[0];
        for (&wk, &uk) in row[1..].iter().zip(u) {
            v = v + wk * uk;
        }
        *s = v;
    }
}

/// `W_in` (N × (1 + D), row-major) by columns: column k is `[k·N, (k+1)·N)`.
fn input_columns<T: Copy>(w_in: &[T], n: usize, inputs: usize) -> Vec<T> {
    (0..=inputs).flat_map(|k| (0..n).map(move |i| w_in[i * (1 + inputs) + k])).collect()
}

/// [`input_term`] from W_in's columns ([`input_columns`]; `acc` holds N values): the same
/// sums in the same order, computed for all rows side by side (it vectorises), on `kernel`.
fn input_term_columns<T: Activation>(kernel: Kernel, cols: &[T], u: &[T], acc: &mut [T]) {
    crate::kernel::dispatch!(kernel, columns_avx512, columns_avx2, columns_portable, (cols, u, acc))
}

crate::kernel::target_wrappers!(columns_avx512, columns_avx2 => columns_portable
    <T: Activation>(cols: &[T], u: &[T], acc: &mut [T]));

#[inline(always)]
fn columns_portable<T: Activation>(cols: &[T], u: &[T], acc: &mut [T]) {
    let n = acc.len();
    if n == 0 {
        return;
    }
    acc.copy_from_slice(&cols[..n]);
    for (col, &uk) in cols[n..].chunks_exact(n).zip(u) {
        for (s, &wk) in acc.iter_mut().zip(col) {
            *s = *s + wk * uk;
        }
    }
}

/// `acc += W[block rows, j] x_j` for j in `from..to` (ascending), one step.
#[inline(always)]
fn one<T: Activation, const P: usize, const R: usize>(
    data: [&[[T; P]]; R],
    from: usize,
    to: usize,
    x: &[T],
    acc: &mut [[T; P]; R],
) {
    if from >= to {
        return;
    }
    // Local copies of the sums, so that they live in registers through the loop.
    let mut sums = *acc;
    let x = &x[from..to];
    let cols: [&[[T; P]]; R] = std::array::from_fn(|g| &data[g][from..to]);
    // (lets the compiler drop the bounds checks below)
    assert!(cols.iter().all(|c| c.len() == x.len()), "a column per x");
    for (j, &xj) in x.iter().enumerate() {
        for (a, c) in sums.iter_mut().zip(&cols) {
            for (s, &wv) in a.iter_mut().zip(&c[j]) {
                *s = *s + wv * xj;
            }
        }
    }
    *acc = sums;
}

/// [`one`] for the finishing step (on `xf`) and, when `lead`, the leading one (on `xl`) from
/// the same loads: two independent chains per row.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn both<T: Activation, const P: usize, const R: usize>(
    data: [&[[T; P]]; R],
    from: usize,
    to: usize,
    xf: &[T],
    xl: &[T],
    fin: &mut [[T; P]; R],
    ld: &mut [[T; P]; R],
    lead: bool,
) {
    if !lead {
        one(data, from, to, xf, fin);
        return;
    }
    if from >= to {
        return;
    }
    let (mut af, mut al) = (*fin, *ld);
    let (xf, xl) = (&xf[from..to], &xl[from..to]);
    let cols: [&[[T; P]]; R] = std::array::from_fn(|g| &data[g][from..to]);
    assert!(cols.iter().all(|c| c.len() == xf.len()), "a column per x");
    for (j, (&f, &l)) in xf.iter().zip(xl).enumerate() {
        for ((sf, sl), c) in af.iter_mut().zip(al.iter_mut()).zip(&cols) {
            for ((a, b), &wv) in sf.iter_mut().zip(sl.iter_mut()).zip(&c[j]) {
                *a = *a + wv * f;
                *b = *b + wv * l;
            }
        }
    }
    (*fin, *ld) = (af, al);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::Panels;
    use rand::RngExt as _;

    /// Eq. 2.1 written out scalar, each step's sum for row i in the order of the module docs
    /// (blocks of [`BLOCK_PANELS`] panels).
    fn reference<T: Activation>(
        n: usize,
        w: &[T],
        w_in: &[T],
        d: usize,
        a: T,
        b: T,
        u: &[T],
    ) -> Vec<Vec<T>> {
        let block = T::PANEL * BLOCK_PANELS;
        let steps = u.len() / d;
        let mut x = vec![T::default(); n];
        let mut all = Vec::new();
        for t in 0..steps {
            let mut next = vec![T::default(); n];
            for i in 0..n {
                let row = &w_in[i * (1 + d)..(i + 1) * (1 + d)];
                let mut s = row[0];
                for k in 0..d {
                    s = s + row[1 + k] * u[t * d + k];
                }
                let own = (i / block) * block;
                let after = (own + block).min(n);
                let order: Vec<usize> = if t >= 2 && t % 2 == 0 {
                    (after..n).chain(0..after).collect()
                } else {
                    (0..n).collect()
                };
                for j in order {
                    s = s + w[i * n + j] * x[j];
                }
                next[i] = b * x[i] + a * s.tanh_of();
            }
            x = next;
            all.push(x.clone());
        }
        all
    }

    fn check<T: Activation>(to: impl Fn(f64) -> T, bits: impl Fn(T) -> u64) {
        let mut rng = purkinje_core::seed::rng(3);
        for (n, d, steps) in [
            (1, 1, 5),
            (5, 2, 7),
            (16, 1, 6),
            (17, 3, 9),
            (40, 2, 8),
            (48, 1, 7),
            (100, 1, 11),
            (161, 6, 10),
            // one step (sweep 0 alone, nothing to lead) and two (a first and a last sweep)
            (33, 2, 1),
            (33, 2, 2),
            (70, 1, 3),
        ] {
            let w: Vec<T> = (0..n * n).map(|_| to((rng.random::<f64>() - 0.5) * 0.3)).collect();
            let w_in: Vec<T> = (0..n * (1 + d)).map(|_| to(rng.random::<f64>() - 0.5)).collect();
            let u: Vec<T> = (0..steps * d).map(|_| to(rng.random::<f64>() * 2.0 - 1.0)).collect();
            let (a, b) = (to(0.5), to(0.5));
            let want = reference(n, &w, &w_in, d, a, b, &u);
            let p = Panels::from_rows(n, &w, |v| v);
            for readout in [0, n / 2, n - 1] {
                for kernel in Kernel::available() {
                    let run = Run {
                        n,
                        w: p.as_slice(),
                        w_in: &w_in,
                        inputs: d,
                        a,
                        b,
                        readout,
                        steps,
                        u: &u,
                    };
                    let got: Vec<u64> = run.readout_with(kernel).into_iter().map(&bits).collect();
                    let expect: Vec<u64> = want.iter().map(|x| bits(x[readout])).collect();
                    assert_eq!(got, expect, "n = {n}, d = {d}, readout {readout}, {kernel:?}");
                }
            }
        }
    }

    #[test]
    fn every_unit_follows_the_documented_order_bit_for_bit() {
        check(|v| v, f64::to_bits);
        check(|v| v as f32, |v: f32| u64::from(v.to_bits()));
    }

    #[test]
    fn an_empty_module_runs_no_step() {
        let run = Run {
            n: 0,
            w: &[],
            w_in: &[],
            inputs: 2,
            a: 0.5,
            b: 0.5,
            readout: 0,
            steps: 3,
            u: &[0.1; 6],
        };
        assert!(run.readout().is_empty());
    }

    #[test]
    fn a_stepper_stops_when_asked_and_after_the_last_step() {
        let n = 20;
        let w: Vec<f64> = (0..n * n).map(|k| ((k as f64) * 0.618).fract() * 0.2 - 0.1).collect();
        let w_in: Vec<f64> = (0..2 * n).map(|k| ((k as f64) * 0.377).fract() - 0.5).collect();
        let u = vec![0.3; 4];
        let p = Panels::from_rows(n, &w, |v| v);
        let run = Run {
            n,
            w: p.as_slice(),
            w_in: &w_in,
            inputs: 1,
            a: 0.5,
            b: 0.5,
            readout: 3,
            steps: 4,
            u: &u,
        };
        let all = run.readout();
        let mut st = Stepper::new(run, Kernel::best());
        for want in &all[..2] {
            assert_eq!(st.advance().map(|x| x[3]), Some(*want));
        }
        let mut rest = Stepper::new(run, Kernel::best());
        let states: Vec<Vec<f64>> =
            std::iter::from_fn(|| rest.advance().map(<[f64]>::to_vec)).collect();
        assert_eq!(states.len(), 4);
        assert_eq!(states.iter().map(|x| x[3]).collect::<Vec<_>>(), all);
        assert!(rest.advance().is_none());
    }
}
