//! Significance and effect size between two conditions (e.g. best MSE per run).
//!
//! - [`welch_t_test`]: Welch's unequal-variance t-test, as SciPy's
//!   `ttest_ind(a, b, equal_var=False)`:
//!   `t = (x̄_a − x̄_b) / √(s_a²/n_a + s_b²/n_b)`, with Welch–Satterthwaite degrees of freedom
//!   `ν = (s_a²/n_a + s_b²/n_b)² / ((s_a²/n_a)²/(n_a − 1) + (s_b²/n_b)²/(n_b − 1))` and the
//!   two-sided p-value `2 · (1 − F_ν(|t|))` from Student's t distribution (statrs).
//! - [`cohens_d`]: `(x̄_a − x̄_b) / s_p` with the pooled sample standard deviation
//!   `s_p = √(((n_a − 1)s_a² + (n_b − 1)s_b²) / (n_a + n_b − 2))`;
//!   [`hedges_g`]: `d · (1 − 3 / (4(n_a + n_b) − 9))`, the usual small-sample correction.
//! - [`compare`] gives all of them with the sample sizes ([`Comparison`]).
//!
//! Fewer than 2 values in a sample, non-finite values, or zero variance in both samples give a
//! typed [`StatsError`], never a panic or a silent NaN.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Which of the two samples an error is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Sample {
    /// The first argument.
    A,
    /// The second argument.
    B,
}

impl std::fmt::Display for Sample {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Sample::A => "a",
            Sample::B => "b",
        })
    }
}

/// Why a test statistic could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StatsError {
    /// A sample has fewer than 2 values, so it has no variance estimate.
    #[error("sample {sample} has {n} value(s); at least 2 are needed")]
    TooFewValues {
        /// The sample.
        sample: Sample,
        /// Its size.
        n: usize,
    },
    /// A sample holds a NaN or infinity.
    #[error("sample {sample} has a non-finite value {value} at index {index}")]
    NonFinite {
        /// The sample.
        sample: Sample,
        /// Position of the value.
        index: usize,
        /// The value.
        value: f64,
    },
    /// Both samples are constant: the standard error is zero and t is undefined.
    #[error("both samples have zero variance (means {mean_a} and {mean_b}); t is undefined")]
    ZeroVariance {
        /// Mean of sample a.
        mean_a: f64,
        /// Mean of sample b.
        mean_b: f64,
    },
}

/// The result of Welch's t-test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WelchTest {
    /// The t statistic (positive when sample a's mean is larger).
    pub t: f64,
    /// Welch–Satterthwaite degrees of freedom.
    pub df: f64,
    /// Two-sided p-value.
    pub p_two_sided: f64,
    /// Mean of sample a.
    pub mean_a: f64,
    /// Mean of sample b.
    pub mean_b: f64,
    /// Size of sample a.
    pub n_a: usize,
    /// Size of sample b.
    pub n_b: usize,
}

struct Moments {
    n: f64,
    mean: f64,
    var: f64,
}

fn moments(values: &[f64], sample: Sample) -> Result<Moments, StatsError> {
    if values.len() < 2 {
        return Err(StatsError::TooFewValues { sample, n: values.len() });
    }
    if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(StatsError::NonFinite { sample, index, value });
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    Ok(Moments { n, mean, var })
}

/// Welch's unequal-variance t-test of `a` against `b` (SciPy's `ttest_ind(a, b,
/// equal_var=False)`). Each sample needs at least 2 finite values, and at least one of them a
/// non-zero variance.
pub fn welch_t_test(a: &[f64], b: &[f64]) -> Result<WelchTest, StatsError> {
    let ma = moments(a, Sample::A)?;
    let mb = moments(b, Sample::B)?;
    let (qa, qb) = (ma.var / ma.n, mb.var / mb.n);
    let se2 = qa + qb;
    if se2 <= 0.0 {
        return Err(StatsError::ZeroVariance { mean_a: ma.mean, mean_b: mb.mean });
    }
    let t = (ma.mean - mb.mean) / se2.sqrt();
    let df = se2 * se2 / (qa * qa / (ma.n - 1.0) + qb * qb / (mb.n - 1.0));
    let p = match StudentsT::new(0.0, 1.0, df) {
        // sf(|t|) = 1 − cdf(|t|), computed without cancellation for large |t|
        Ok(dist) => (2.0 * dist.sf(t.abs())).min(1.0),
        Err(_) => f64::NAN, // unreachable for se2 > 0 and finite inputs: df ≥ min(n) − 1 ≥ 1
    };
    Ok(WelchTest {
        t,
        df,
        p_two_sided: p,
        mean_a: ma.mean,
        mean_b: mb.mean,
        n_a: a.len(),
        n_b: b.len(),
    })
}

/// Cohen's d with the pooled sample standard deviation (positive when a's mean is larger).
pub fn cohens_d(a: &[f64], b: &[f64]) -> Result<f64, StatsError> {
    let ma = moments(a, Sample::A)?;
    let mb = moments(b, Sample::B)?;
    let pooled = ((ma.n - 1.0) * ma.var + (mb.n - 1.0) * mb.var) / (ma.n + mb.n - 2.0);
    if pooled <= 0.0 {
        return Err(StatsError::ZeroVariance { mean_a: ma.mean, mean_b: mb.mean });
    }
    Ok((ma.mean - mb.mean) / pooled.sqrt())
}

/// Hedges' g: Cohen's d times the small-sample correction `1 − 3 / (4(n_a + n_b) − 9)`.
pub fn hedges_g(a: &[f64], b: &[f64]) -> Result<f64, StatsError> {
    let d = cohens_d(a, b)?;
    let n = (a.len() + b.len()) as f64;
    Ok(d * (1.0 - 3.0 / (4.0 * n - 9.0)))
}

/// Welch's test and both effect sizes between two samples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// Welch's t-test (holds the sample sizes).
    pub welch: WelchTest,
    /// Cohen's d.
    pub cohens_d: f64,
    /// Hedges' g.
    pub hedges_g: f64,
}

/// Welch's t-test, Cohen's d and Hedges' g of `a` against `b`.
pub fn compare(a: &[f64], b: &[f64]) -> Result<Comparison, StatsError> {
    Ok(Comparison {
        welch: welch_t_test(a, b)?,
        cohens_d: cohens_d(a, b)?,
        hedges_g: hedges_g(a, b)?,
    })
}

#[cfg(test)]
// the reference values are written with all the digits the hand computation gave
#[allow(clippy::excessive_precision)]
mod tests {
    use super::*;

    /// (a, b, t, ν, p)
    type Case<'a> = (&'a [f64], &'a [f64], f64, f64, f64);

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs().max(1e-300)
    }

    // Reference values: the three examples of Wikipedia's "Welch's t-test" article (published
    // to 2–3 digits: t = −2.46, ν = 24.9, p = 0.021; t = −1.57, ν = 9.9, p = 0.149;
    // t = −2.22, ν = 24.5, p = 0.036). The full-precision values were computed by hand
    // in 30-digit arithmetic (mpmath; p = I_{ν/(ν+t²)}(ν/2, 1/2), the regularised incomplete
    // beta function), independently of statrs.
    const A1: [f64; 15] =
        [27.5, 21.0, 19.0, 23.6, 17.0, 17.9, 16.9, 20.1, 21.9, 22.6, 23.1, 19.6, 19.0, 21.7, 21.4];
    const A2: [f64; 15] =
        [27.1, 22.0, 20.8, 23.4, 23.4, 23.5, 25.8, 22.0, 24.8, 20.2, 21.9, 22.1, 22.9, 20.5, 24.4];
    const B1: [f64; 10] = [17.2, 20.9, 22.6, 18.1, 21.7, 21.4, 23.5, 24.2, 14.7, 21.8];
    const B2: [f64; 20] = [
        21.5, 22.8, 21.0, 23.0, 21.6, 23.6, 22.5, 20.7, 23.4, 21.8, 20.7, 21.7, 21.5, 22.5, 23.6,
        21.5, 22.5, 23.5, 21.5, 21.8,
    ];
    const C1: [f64; 10] = [19.8, 20.4, 19.6, 17.8, 18.5, 18.9, 18.3, 18.9, 19.5, 22.0];
    const C2: [f64; 20] = [
        28.2, 26.6, 20.1, 23.3, 25.2, 22.1, 17.7, 27.6, 20.6, 13.7, 23.2, 17.5, 20.6, 18.0, 23.9,
        21.6, 24.3, 20.4, 23.9, 13.3,
    ];

    #[test]
    fn welch_matches_published_examples() {
        let cases: [Case<'_>; 3] = [
            (&A1, &A2, -2.4553563982860051, 24.988529290231414, 0.021378001462867032),
            (&B1, &B2, -1.5654335235985052, 9.9047412486508289, 0.14884169660532799),
            (&C1, &C2, -2.2255120399698532, 24.524634944257348, 0.035484530830010218),
        ];
        for (a, b, t, df, p) in cases {
            let w = welch_t_test(a, b).expect("valid samples");
            assert!(close(w.t, t, 1e-10), "t {} vs {t}", w.t);
            assert!(close(w.df, df, 1e-10), "df {} vs {df}", w.df);
            assert!(close(w.p_two_sided, p, 1e-8), "p {} vs {p}", w.p_two_sided);
            assert_eq!((w.n_a, w.n_b), (a.len(), b.len()));
        }
    }

    #[test]
    fn welch_small_samples_and_symmetry() {
        // hand-computed (mpmath): t = −3.841143835488627, ν = 4.9862445290740635,
        // p = 0.012173248851655278
        let w = welch_t_test(&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0, 7.5]).expect("valid");
        assert!(close(w.t, -3.841143835488627, 1e-12));
        assert!(close(w.df, 4.9862445290740635, 1e-12));
        assert!(close(w.p_two_sided, 0.012173248851655278, 1e-8));
        let r = welch_t_test(&[4.0, 5.0, 6.0, 7.5], &[1.0, 2.0, 3.0]).expect("valid");
        assert_eq!(r.t, -w.t);
        assert_eq!(r.p_two_sided, w.p_two_sided);
    }

    #[test]
    fn identical_samples_give_p_one() {
        let w = welch_t_test(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0]).expect("valid");
        assert_eq!(w.t, 0.0);
        assert!(close(w.p_two_sided, 1.0, 1e-12));
    }

    #[test]
    fn one_constant_sample_is_fine() {
        let w = welch_t_test(&[5.0, 5.0, 5.0], &[1.0, 2.0, 3.0]).expect("b has variance");
        // s_b²/n_b = 1/3, t = 3/√(1/3) = 3√3, ν = n_b − 1 = 2
        assert!(close(w.t, 3.0 * 3f64.sqrt(), 1e-12));
        assert!(close(w.df, 2.0, 1e-12));
        assert!(w.p_two_sided > 0.0 && w.p_two_sided < 0.05);
    }

    #[test]
    fn effect_sizes_match_hand_computation() {
        // mpmath: d = −0.89656939070392264, g = −0.87233778554976257
        assert!(close(cohens_d(&A1, &A2).expect("valid"), -0.89656939070392264, 1e-12));
        assert!(close(hedges_g(&A1, &A2).expect("valid"), -0.87233778554976257, 1e-12));
        let c = compare(&A1, &A2).expect("valid");
        assert_eq!(c.cohens_d, cohens_d(&A1, &A2).expect("valid"));
    }

    #[test]
    fn too_few_values_is_an_error() {
        assert_eq!(
            welch_t_test(&[1.0], &[1.0, 2.0]),
            Err(StatsError::TooFewValues { sample: Sample::A, n: 1 })
        );
        assert_eq!(
            cohens_d(&[1.0, 2.0], &[]),
            Err(StatsError::TooFewValues { sample: Sample::B, n: 0 })
        );
    }

    #[test]
    fn zero_variance_is_an_error() {
        assert_eq!(
            welch_t_test(&[2.0, 2.0], &[3.0, 3.0, 3.0]),
            Err(StatsError::ZeroVariance { mean_a: 2.0, mean_b: 3.0 })
        );
        assert!(matches!(hedges_g(&[2.0, 2.0], &[3.0, 3.0]), Err(StatsError::ZeroVariance { .. })));
    }

    #[test]
    fn non_finite_is_an_error() {
        assert!(matches!(
            welch_t_test(&[1.0, 2.0], &[1.0, f64::NAN]),
            Err(StatsError::NonFinite { sample: Sample::B, index: 1, .. })
        ));
    }

    #[test]
    fn huge_separation_gives_tiny_but_positive_p() {
        let w = welch_t_test(&[0.0, 0.001, 0.002], &[1000.0, 1000.001, 1000.002]).expect("valid");
        assert!(w.p_two_sided >= 0.0 && w.p_two_sided < 1e-6);
    }
}
