//! Frequency content of module outputs, as the thesis's Figures 5.14/5.15 summarise it, and
//! point-convergence detection.
//!
//! - [`module_spectrum`]: the real FFT of one output sampled at `sample_hz` (30 Hz control
//!   rate: 600 samples give bins of 0.05 Hz up to 15 Hz): for bin k, frequency
//!   `k · sample_hz / T`, magnitude `|X_k|` and phase `arg X_k` in degrees (−180, 180], with
//!   `X_k = Σ_t x_t e^{−2πi k t / T}` (numpy's `np.fft.rfft`, unnormalised, mean not removed).
//! - [`summarize`]: per frequency band, the cumulative magnitude over all modules and FFT
//!   bins in the band, and the share of those (module, bin) phases in each 45° phase bin.
//! - [`point_convergence`]: the first step from which a signal stops changing.

use purkinje_core::Matrix;
use realfft::RealFftPlanner;
use serde::{Deserialize, Serialize};

/// The spectrum of one module's output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Spectrum {
    /// Frequency of each bin in Hz (0, Δf, …, sample_hz/2 for even T).
    pub freqs_hz: Vec<f64>,
    /// `|X_k|`.
    pub magnitude: Vec<f64>,
    /// `arg X_k` in degrees, in (−180, 180].
    pub phase_deg: Vec<f64>,
}

/// Number of 45° phase bins: [−180, −135), …, [135, 180].
pub const PHASE_BINS: usize = 8;

/// The real FFT of `signal` sampled at `sample_hz`.
pub fn module_spectrum(signal: &[f64], sample_hz: f64) -> Spectrum {
    let t = signal.len();
    if t == 0 {
        return Spectrum { freqs_hz: Vec::new(), magnitude: Vec::new(), phase_deg: Vec::new() };
    }
    let mut planner = RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(t);
    let mut input = signal.to_vec();
    let mut out = fft.make_output_vec();
    // Lengths match by construction, so this cannot fail.
    if fft.process(&mut input, &mut out).is_err() {
        return Spectrum { freqs_hz: Vec::new(), magnitude: Vec::new(), phase_deg: Vec::new() };
    }
    let df = sample_hz / t as f64;
    Spectrum {
        freqs_hz: (0..out.len()).map(|k| k as f64 * df).collect(),
        magnitude: out.iter().map(|c| c.norm()).collect(),
        phase_deg: out.iter().map(|c| c.im.atan2(c.re).to_degrees()).collect(),
    }
}

/// The spectrum of every column of `features` (T × M).
pub fn ensemble_spectra(features: &Matrix, sample_hz: f64) -> Vec<Spectrum> {
    (0..features.cols).map(|c| module_spectrum(&features.col(c), sample_hz)).collect()
}

/// The Fig. 5.14/5.15 summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpectrumSummary {
    /// Band edges in Hz; band b is `[edges[b], edges[b+1])` (the last band includes its top).
    pub band_edges_hz: Vec<f64>,
    /// Sum of `|X_k|` over modules and bins in each band.
    pub cumulative_magnitude: Vec<f64>,
    /// Per band, the share (0–1) of (module, bin) phases in each 45° phase bin, starting at
    /// −180°. All zero for a band with no bins.
    pub phase_share: Vec<[f64; PHASE_BINS]>,
}

/// The bands the thesis's figures draw: 0–1 Hz in 0.1 Hz steps (zoomed), then 1–15 Hz in
/// 1 Hz steps.
pub fn thesis_band_edges() -> Vec<f64> {
    let mut e: Vec<f64> = (0..10).map(|i| i as f64 * 0.1).collect();
    e.extend((1..=15).map(f64::from));
    e
}

/// The phase bin (0..8) of a phase in degrees.
pub fn phase_bin(phase_deg: f64) -> usize {
    (((phase_deg + 180.0) / 45.0).floor().max(0.0) as usize).min(PHASE_BINS - 1)
}

/// Summarises spectra into bands (see [`SpectrumSummary`]).
pub fn summarize(spectra: &[Spectrum], band_edges_hz: &[f64]) -> SpectrumSummary {
    let bands = band_edges_hz.len().saturating_sub(1);
    let mut mag = vec![0.0; bands];
    let mut counts = vec![[0usize; PHASE_BINS]; bands];
    let eps = 1e-9;
    for s in spectra {
        for ((&f, &m), &p) in s.freqs_hz.iter().zip(&s.magnitude).zip(&s.phase_deg) {
            let band = (0..bands).find(|&b| {
                let top = band_edges_hz[b + 1];
                f + eps >= band_edges_hz[b] && (f + eps < top || (b + 1 == bands && f <= top + eps))
            });
            if let Some(b) = band {
                mag[b] += m;
                counts[b][phase_bin(p)] += 1;
            }
        }
    }
    let phase_share = counts
        .iter()
        .map(|c| {
            let total: usize = c.iter().sum();
            let mut share = [0.0; PHASE_BINS];
            if total > 0 {
                for (s, &n) in share.iter_mut().zip(c) {
                    *s = n as f64 / total as f64;
                }
            }
            share
        })
        .collect();
    SpectrumSummary {
        band_edges_hz: band_edges_hz.to_vec(),
        cumulative_magnitude: mag,
        phase_share,
    }
}

/// Point convergence: the first index `t` such that `|x_s − x_{s−1}| ≤ tol` for every
/// `s > t` (the signal stays put from `t` on); `None` when it is still changing at its last
/// step. A constant signal converges at 0.
pub fn point_convergence(signal: &[f64], tol: f64) -> Option<usize> {
    if signal.is_empty() {
        return None;
    }
    let mut t = signal.len() - 1;
    while t > 0 && (signal[t] - signal[t - 1]).abs() <= tol {
        t -= 1;
    }
    (t < signal.len() - 1 || signal.len() == 1).then_some(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parseval() {
        let x: Vec<f64> = (0..600)
            .map(|t| ((t * 7919 % 613) as f64 / 613.0 - 0.5) + (t as f64 * 0.1).sin())
            .collect();
        let s = module_spectrum(&x, 30.0);
        assert_eq!(s.magnitude.len(), 301);
        let time: f64 = x.iter().map(|v| v * v).sum();
        let m = &s.magnitude;
        let freq: f64 =
            (m[0] * m[0] + 2.0 * m[1..300].iter().map(|v| v * v).sum::<f64>() + m[300] * m[300])
                / 600.0;
        assert!((time - freq).abs() < 1e-9 * time, "{time} vs {freq}");
        assert!((s.freqs_hz[1] - 0.05).abs() < 1e-12);
        assert!((s.freqs_hz[300] - 15.0).abs() < 1e-12);
    }

    #[test]
    fn pure_sine_lands_in_its_bin_with_its_phase() {
        // 2 Hz = bin 40 at 0.05 Hz resolution; cos(ωt + φ) has phase φ.
        let phi = 60f64.to_radians();
        let x: Vec<f64> = (0..600)
            .map(|t| 1.5 * (2.0 * std::f64::consts::PI * 2.0 * t as f64 / 30.0 + phi).cos())
            .collect();
        let s = module_spectrum(&x, 30.0);
        let (k, &peak) = s.magnitude.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap();
        assert_eq!(k, 40);
        assert!((peak - 1.5 * 300.0).abs() < 1e-9);
        assert!((s.phase_deg[40] - 60.0).abs() < 1e-9);
        let sum = summarize(&[s], &thesis_band_edges());
        let band = sum.band_edges_hz.iter().position(|&e| e == 2.0).unwrap();
        assert!((sum.cumulative_magnitude[band] - 450.0).abs() < 1e-6);
        // 20 FFT bins in [2, 3) Hz, one of them carries the sine at 60° (bin [45, 90)).
        assert!(sum.phase_share[band].iter().sum::<f64>() > 0.999);
    }

    #[test]
    fn phase_bins_cover_the_circle() {
        assert_eq!(phase_bin(-180.0), 0);
        assert_eq!(phase_bin(-135.0), 1);
        assert_eq!(phase_bin(0.0), 4);
        assert_eq!(phase_bin(179.9), 7);
        assert_eq!(phase_bin(180.0), 7);
    }

    #[test]
    fn point_convergence_finds_where_a_signal_stops() {
        assert_eq!(point_convergence(&[3.0, 2.0, 1.0, 1.0, 1.0], 0.0), Some(2));
        assert_eq!(point_convergence(&[1.0, 2.0, 3.0], 0.0), None);
        assert_eq!(point_convergence(&[5.0, 5.0], 0.0), Some(0));
        assert_eq!(point_convergence(&[1.0, 1.5, 1.5 + 1e-12], 1e-9), Some(1));
    }
}
