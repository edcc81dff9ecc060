//! The spectral radius of a large dense matrix without computing every eigenvalue: Arnoldi
//! (a Krylov method) with a residual test, for the ESN ensemble's 1000 × 1000 modules.
//!
//! Arnoldi builds an orthonormal basis `V_m = [v_1 … v_m]` of the Krylov space
//! `span{v_1, A v_1, …, A^{m−1} v_1}` (classical Gram–Schmidt, repeated when a pass cancels
//! much of the vector — the DGKS criterion — which keeps `V_m` orthonormal to working
//! precision) and the m × m upper Hessenberg
//! `H_m = V_mᵀ A V_m` with
//!
//! ```text
//! A V_m = V_m H_m + h_{m+1,m} v_{m+1} e_mᵀ.
//! ```
//!
//! The eigenvalues of `H_m` (Ritz values, by [`crate::eigen`]'s Francis QR) approximate the
//! outer eigenvalues of A first. For a Ritz pair `(θ, y)` (`H_m y = θ y`, `‖y‖ = 1`) the
//! residual is exact and cheap: `‖A V_m y − θ V_m y‖ = |h_{m+1,m}| · |y_m|`, i.e. θ is an exact
//! eigenvalue of a matrix within that distance of A. From [`CHECK_FROM`] steps on, every
//! [`CHECK_EVERY`] steps, the Ritz value θ of largest modulus is taken as ρ(A) once
//!
//! - its relative residual `|h_{m+1,m}| |y_m| / |θ|` is at most [`RESIDUAL_TOL`], and
//! - |θ| agrees with the previous check's largest |θ| to [`AGREE_TOL`] (relative), so a
//!   larger eigenvalue that Arnoldi had not yet found would have had to stay hidden over
//!   [`CHECK_EVERY`] further steps.
//!
//! Otherwise, after [`MAX_STEPS`] steps or on an invariant subspace (`h_{m+1,m} = 0`, which
//! holds only some of the eigenvalues), it gives up ([`arnoldi_radius`] returns `None`) and
//! the caller falls back to the dense solve. On uniform random 1000 × 1000 matrices it stops
//! after about 260–300 steps (BENCHMARKS.md, issue 12); the tests check it against the dense
//! solve. The start vector is fixed and everything runs on one thread in a fixed order, so
//! the result depends on nothing but the matrix.

use crate::eigen::{self, EigenError};
use crate::kernel::Panels;

/// First step count at which convergence is checked.
pub const CHECK_FROM: usize = 240;
/// Steps between checks.
pub const CHECK_EVERY: usize = 20;
/// Most Arnoldi steps before giving up.
pub const MAX_STEPS: usize = 400;
/// Largest relative residual `|h_{m+1,m}| |y_m| / |θ|` accepted.
pub const RESIDUAL_TOL: f64 = 1e-14;
/// Largest relative change of the largest |θ| between two checks accepted.
pub const AGREE_TOL: f64 = 1e-13;

/// What [`arnoldi_radius`] found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KrylovRadius {
    /// ρ(A): the modulus of the converged Ritz value.
    pub radius: f64,
    /// Arnoldi steps taken (= matrix–vector products).
    pub steps: usize,
    /// The relative residual of that Ritz pair.
    pub residual: f64,
}

/// ρ of the row-major `n × n` matrix `a` by Arnoldi (module docs), or `None` when it did not
/// converge (then use the dense solve). `Err` only if the small QR iteration fails.
pub fn arnoldi_radius(n: usize, a: &[f64]) -> Result<Option<KrylovRadius>, EigenError> {
    arnoldi_radius_panels(&Panels::from_rows(n, a, |v| v))
}

/// [`arnoldi_radius`] of a matrix in row panels (its products on [`crate::kernel`]; the same
/// bits as the row-major product, each `(A x)_i` summed over j ascending from 0).
pub fn arnoldi_radius_panels(a: &Panels<f64>) -> Result<Option<KrylovRadius>, EigenError> {
    let n = a.size();
    let max_steps = MAX_STEPS.min(n.saturating_sub(1));
    if max_steps < CHECK_FROM {
        return Ok(None);
    }
    // V row by row (v_j = v[j*n..(j+1)*n]); H (max_steps + 1) × max_steps row-major.
    let mut v = vec![0.0; (max_steps + 1) * n];
    let hc = max_steps;
    let mut h = vec![0.0; (max_steps + 1) * hc];
    // A fixed start vector with no special structure: 1 + 0.5 sin(0.37 i), normalised.
    for (i, x) in v[..n].iter_mut().enumerate() {
        *x = 1.0 + 0.5 * (0.37 * i as f64).sin();
    }
    normalise(&mut v[..n]);
    let mut w = vec![0.0; n];
    let mut coef = vec![0.0; max_steps + 1];
    let mut previous: Option<f64> = None;
    for j in 0..max_steps {
        w.fill(0.0);
        a.mul_acc(&v[j * n..(j + 1) * n], &mut w);
        // Classical Gram–Schmidt, w ← w − V_j (V_jᵀ w), repeated once when the first pass
        // cancelled more than 1 − 1/√2 of w's norm (the DGKS criterion).
        let mut before = dot(&w, &w).sqrt();
        for pass in 0..2 {
            let basis = &v[..(j + 1) * n];
            for (c, vk) in coef.iter_mut().zip(basis.chunks_exact(n)) {
                *c = dot(vk, &w);
            }
            for (c, vk) in coef[..=j].iter().zip(basis.chunks_exact(n)) {
                for (wi, &vi) in w.iter_mut().zip(vk) {
                    *wi -= c * vi;
                }
            }
            for (k, c) in coef[..=j].iter().enumerate() {
                h[k * hc + j] += c;
            }
            let after = dot(&w, &w).sqrt();
            if pass == 1 || after >= std::f64::consts::FRAC_1_SQRT_2 * before {
                break;
            }
            before = after;
        }
        let beta = dot(&w, &w).sqrt();
        h[(j + 1) * hc + j] = beta;
        // An invariant subspace (up to rounding): its Ritz values are only some eigenvalues.
        let column: f64 = (0..=j).map(|k| h[k * hc + j].abs()).sum();
        if beta.is_nan() || beta <= 1e-12 * column {
            return Ok(None);
        }
        for (x, &wi) in v[(j + 1) * n..(j + 2) * n].iter_mut().zip(&w) {
            *x = wi / beta;
        }
        let m = j + 1;
        if m >= CHECK_FROM && (m - CHECK_FROM).is_multiple_of(CHECK_EVERY) {
            let hm: Vec<f64> = (0..m * m).map(|idx| h[(idx / m) * hc + idx % m]).collect();
            let ritz = eigen::hessenberg_eigenvalues(m, hm.clone())?;
            let Some(&(re, im)) =
                ritz.iter().max_by(|p, q| p.0.hypot(p.1).total_cmp(&q.0.hypot(q.1)))
            else {
                return Ok(None);
            };
            let theta = re.hypot(im);
            let y_last = ritz_vector_last(m, &hm, re, im);
            let residual = beta * y_last / theta;
            let agrees = previous.is_some_and(|p| (p - theta).abs() <= AGREE_TOL * theta);
            if residual <= RESIDUAL_TOL && agrees {
                return Ok(Some(KrylovRadius { radius: theta, steps: m, residual }));
            }
            previous = Some(theta);
        }
    }
    Ok(None)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    // Four interleaved partial sums in a fixed order (deterministic, latency hidden).
    let mut s = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..4 {
            s[l] += x[l] * y[l];
        }
    }
    let mut t = (s[0] + s[1]) + (s[2] + s[3]);
    for (x, y) in ra.iter().zip(rb) {
        t += x * y;
    }
    t
}

fn normalise(x: &mut [f64]) {
    let s = dot(x, x).sqrt();
    for v in x {
        *v /= s;
    }
}

/// |y_m| for the unit eigenvector y of the m × m upper Hessenberg `hm` (row-major) for the
/// eigenvalue `re + i·im`: two steps of inverse iteration with a shift a hair off θ, in
/// complex arithmetic (Gaussian elimination with partial pivoting down the subdiagonal).
fn ritz_vector_last(m: usize, hm: &[f64], re: f64, im: f64) -> f64 {
    type C = (f64, f64);
    let mul = |a: C, b: C| (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0);
    let div = |a: C, b: C| {
        let d = b.0 * b.0 + b.1 * b.1;
        ((a.0 * b.0 + a.1 * b.1) / d, (a.1 * b.0 - a.0 * b.1) / d)
    };
    let scale = re.hypot(im).max(f64::MIN_POSITIVE);
    let shift = (re + 1e-13 * scale, im);
    let mut y: Vec<C> = vec![(1.0, 0.0); m];
    for _ in 0..2 {
        // LU of (H − shift I), an upper Hessenberg matrix, with row swaps between i and i+1.
        let mut u: Vec<C> = (0..m * m).map(|idx| (hm[idx], 0.0)).collect();
        for i in 0..m {
            u[i * m + i].0 -= shift.0;
            u[i * m + i].1 -= shift.1;
        }
        let mut b = y.clone();
        for i in 0..m.saturating_sub(1) {
            let (p, q) = (u[i * m + i], u[(i + 1) * m + i]);
            if q.0.hypot(q.1) > p.0.hypot(p.1) {
                for j in i..m {
                    u.swap(i * m + j, (i + 1) * m + j);
                }
                b.swap(i, i + 1);
            }
            let piv = u[i * m + i];
            if piv == (0.0, 0.0) {
                continue;
            }
            let f = div(u[(i + 1) * m + i], piv);
            for j in i..m {
                let t = mul(f, u[i * m + j]);
                u[(i + 1) * m + j].0 -= t.0;
                u[(i + 1) * m + j].1 -= t.1;
            }
            let t = mul(f, b[i]);
            b[i + 1].0 -= t.0;
            b[i + 1].1 -= t.1;
        }
        for i in (0..m).rev() {
            let mut s = b[i];
            for j in i + 1..m {
                let t = mul(u[i * m + j], b[j]);
                s.0 -= t.0;
                s.1 -= t.1;
            }
            let mut d = u[i * m + i];
            if d == (0.0, 0.0) {
                d = (f64::EPSILON * scale, 0.0);
            }
            b[i] = div(s, d);
        }
        let norm = b.iter().map(|c| c.0 * c.0 + c.1 * c.1).sum::<f64>().sqrt();
        if !(norm.is_finite() && norm > 0.0) {
            return f64::INFINITY;
        }
        y = b.iter().map(|c| (c.0 / norm, c.1 / norm)).collect();
    }
    y[m - 1].0.hypot(y[m - 1].1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt as _;

    fn random(n: usize, seed: u64, p: f64) -> Vec<f64> {
        let mut rng = purkinje_core::seed::rng(seed);
        let mut a: Vec<f64> = (0..n * n).map(|_| rng.random::<f64>() - 0.5).collect();
        if p < 1.0 {
            for x in &mut a {
                if rng.random::<f64>() >= p {
                    *x = 0.0;
                }
            }
        }
        a
    }

    #[test]
    fn arnoldi_radius_agrees_with_the_dense_solve_to_1e12() {
        for (n, seed, p) in [(300, 1, 1.0), (300, 2, 1.0), (400, 3, 0.1), (500, 4, 1.0)] {
            let a = random(n, seed, p);
            let dense = eigen::eigenvalues_hqr(n, &a)
                .unwrap()
                .iter()
                .map(|(r, i)| r.hypot(*i))
                .fold(0.0, f64::max);
            let k = arnoldi_radius(n, &a).unwrap().expect("converged");
            assert!((k.radius - dense).abs() <= 1e-12 * dense, "n={n}: {} vs {dense}", k.radius);
            assert!(k.residual <= RESIDUAL_TOL && k.steps < n);
        }
    }

    #[test]
    fn small_matrices_and_invariant_subspaces_give_up() {
        // Too small to save anything: the caller's dense solve.
        assert_eq!(arnoldi_radius(100, &random(100, 5, 1.0)).unwrap(), None);
        // Diagonal: the start vector's Krylov space is the whole space only after n steps;
        // a block-diagonal matrix with a zero block ends early on an invariant subspace.
        let n = 300;
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            a[i * n + i] = if i % 2 == 0 { 1.0 } else { 2.0 };
        }
        // two distinct eigenvalues: a Krylov space of dimension 2, then h ≈ 0
        assert_eq!(arnoldi_radius(n, &a).unwrap(), None);
    }
}
