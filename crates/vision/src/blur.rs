//! Separable Gaussian blur of an interleaved 8-bit RGB image, in 8.8 fixed point.
//!
//! The kernel is OpenCV's: `g(k) ∝ exp(−k² / 2σ²)` for `k = −r..=r` (size `2r + 1`), with
//! `σ = 0.3 · ((size − 1)/2 − 1) + 0.8` when σ is given as 0. Its weights are rounded to
//! integers summing to 256, so a horizontal pass and a vertical pass each stay in `u16`
//! arithmetic (the compiler vectorises them; no floating point per pixel). Borders are
//! reflected without repeating the edge pixel (OpenCV's default `BORDER_REFLECT_101`).
//! Each pass rounds back to 8 bits, so the result is within ±1 level of an exact blur.

use crate::error::ConfigError;

/// Largest supported kernel size, in px.
pub const MAX_KERNEL: usize = 31;

/// An integer Gaussian kernel: `weights[0]` is the centre, `weights[k]` the weight at ±k; the
/// full kernel sums to 256.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GaussianKernel {
    weights: Vec<u16>,
}

impl GaussianKernel {
    /// The kernel of odd `size` (1..=31) and standard deviation `sigma` in px (0: OpenCV's
    /// default for the size).
    pub fn new(size: usize, sigma: f64) -> Result<Self, ConfigError> {
        if size.is_multiple_of(2) || !(1..=MAX_KERNEL).contains(&size) {
            return Err(ConfigError::BlurSize { size });
        }
        if !sigma.is_finite() || sigma < 0.0 {
            return Err(ConfigError::BlurSigma { sigma });
        }
        let radius = size / 2;
        let sigma = if sigma > 0.0 { sigma } else { 0.3 * ((size as f64 - 1.0) * 0.5 - 1.0) + 0.8 };
        let g: Vec<f64> =
            (0..=radius).map(|k| (-((k * k) as f64) / (2.0 * sigma * sigma)).exp()).collect();
        let total: f64 = g[0] + 2.0 * g[1..].iter().sum::<f64>();
        let mut weights: Vec<u16> = g.iter().map(|w| (256.0 * w / total).round() as u16).collect();
        let side: i32 = weights[1..].iter().map(|&w| i32::from(w)).sum();
        weights[0] = (256 - 2 * side).clamp(0, 256) as u16;
        Ok(Self { weights })
    }

    /// Half-width of the kernel (size = 2 · radius + 1).
    pub fn radius(&self) -> usize {
        self.weights.len() - 1
    }

    /// The weights from the centre outwards (the kernel is symmetric; they sum to 256 over
    /// the full width).
    pub fn weights(&self) -> &[u16] {
        &self.weights
    }

    /// The full kernel as floating-point weights summing to 1 (for comparisons).
    pub fn to_f32(&self) -> Vec<f32> {
        let r = self.radius();
        (0..=2 * r).map(|i| f32::from(self.weights[i.abs_diff(r)]) / 256.0).collect()
    }
}

/// OpenCV's `BORDER_REFLECT_101` index for `i` in `-n+1 ..= 2n-2`.
#[inline]
fn reflect101(i: isize, n: usize) -> usize {
    let n = n as isize;
    if n == 1 {
        return 0;
    }
    let mut i = i;
    while i < 0 || i >= n {
        i = if i < 0 { -i } else { 2 * (n - 1) - i };
    }
    i as usize
}

/// `acc[j] += w * (a[j] + b[j])`, vectorised by the compiler.
#[inline]
fn accumulate_pair(acc: &mut [u16], a: &[u8], b: &[u8], w: u16) {
    for ((acc, &a), &b) in acc.iter_mut().zip(a).zip(b) {
        *acc += w * (u16::from(a) + u16::from(b));
    }
}

/// `out[j] = (acc[j] + 128) >> 8`.
#[inline]
fn round_out(out: &mut [u8], acc: &[u16]) {
    for (o, &a) in out.iter_mut().zip(acc) {
        *o = ((u32::from(a) + 128) >> 8) as u8;
    }
}

/// Reusable buffers for [`blur_rgb`].
#[derive(Debug, Default, Clone)]
pub struct BlurScratch {
    horizontal: Vec<u8>,
    acc: Vec<u16>,
}

/// Blurs the interleaved RGB buffer `src` (`width × height × 3` bytes) into `dst` with the
/// separable kernel. `scratch` holds the intermediate image between calls.
pub fn blur_rgb(
    src: &[u8],
    dst: &mut [u8],
    width: usize,
    height: usize,
    kernel: &GaussianKernel,
    scratch: &mut BlurScratch,
) {
    const C: usize = 3;
    let stride = width * C;
    assert_eq!(src.len(), stride * height, "source is not width x height x 3");
    assert_eq!(dst.len(), src.len(), "destination size differs from the source");
    let r = kernel.radius();
    let w = kernel.weights();
    if r == 0 || width == 0 || height == 0 {
        dst.copy_from_slice(src);
        return;
    }
    scratch.horizontal.resize(src.len(), 0);
    scratch.acc.resize(stride, 0);
    let tmp = &mut scratch.horizontal;
    let acc = &mut scratch.acc;

    // Horizontal pass, row by row; taps are 3 bytes apart in the interleaved row.
    for y in 0..height {
        let row = &src[y * stride..(y + 1) * stride];
        let out = &mut tmp[y * stride..(y + 1) * stride];
        if width > 2 * r {
            let n = stride - 2 * r * C;
            let centre = &row[r * C..r * C + n];
            for (a, &c) in acc[..n].iter_mut().zip(centre) {
                *a = w[0] * u16::from(c);
            }
            for k in 1..=r {
                let left = &row[(r - k) * C..(r - k) * C + n];
                let right = &row[(r + k) * C..(r + k) * C + n];
                accumulate_pair(&mut acc[..n], left, right, w[k]);
            }
            round_out(&mut out[r * C..r * C + n], &acc[..n]);
        }
        // Border pixels (and every pixel of a narrow image) through reflected indices.
        let interior = if width > 2 * r { r..width - r } else { 0..0 };
        for x in (0..width).filter(|x| !interior.contains(x)) {
            for c in 0..C {
                let mut s = u32::from(w[0]) * u32::from(row[x * C + c]);
                for (k, &wk) in w.iter().enumerate().skip(1) {
                    let xl = reflect101(x as isize - k as isize, width);
                    let xr = reflect101(x as isize + k as isize, width);
                    s += u32::from(wk) * (u32::from(row[xl * C + c]) + u32::from(row[xr * C + c]));
                }
                out[x * C + c] = ((s + 128) >> 8) as u8;
            }
        }
    }

    // Vertical pass: whole rows at a time, reflected row indices at the top and bottom.
    for y in 0..height {
        let centre = &tmp[y * stride..(y + 1) * stride];
        for (a, &c) in acc.iter_mut().zip(centre) {
            *a = w[0] * u16::from(c);
        }
        for (k, &wk) in w.iter().enumerate().skip(1) {
            let yu = reflect101(y as isize - k as isize, height);
            let yd = reflect101(y as isize + k as isize, height);
            let up = &tmp[yu * stride..(yu + 1) * stride];
            let down = &tmp[yd * stride..(yd + 1) * stride];
            accumulate_pair(acc, up, down, wk);
        }
        round_out(&mut dst[y * stride..(y + 1) * stride], acc);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact separable blur in f64 with the same (integer) kernel and borders.
    fn reference(src: &[u8], width: usize, height: usize, kernel: &GaussianKernel) -> Vec<f64> {
        let k = kernel.to_f32();
        let r = kernel.radius() as isize;
        let mut h = vec![0.0; src.len()];
        for y in 0..height {
            for x in 0..width {
                for c in 0..3 {
                    let mut s = 0.0;
                    for (i, &w) in k.iter().enumerate() {
                        let xx = reflect101(x as isize + i as isize - r, width);
                        s += w as f64 * src[(y * width + xx) * 3 + c] as f64;
                    }
                    h[(y * width + x) * 3 + c] = s;
                }
            }
        }
        let mut out = vec![0.0; src.len()];
        for y in 0..height {
            for x in 0..width {
                for c in 0..3 {
                    let mut s = 0.0;
                    for (i, &w) in k.iter().enumerate() {
                        let yy = reflect101(y as isize + i as isize - r, height);
                        s += w as f64 * h[(yy * width + x) * 3 + c];
                    }
                    out[(y * width + x) * 3 + c] = s;
                }
            }
        }
        out
    }

    #[test]
    fn kernel_sums_to_256_and_is_gaussian() {
        let k = GaussianKernel::new(11, 2.0).unwrap();
        let w = k.weights();
        assert_eq!(w.len(), 6);
        let total: u32 = u32::from(w[0]) + 2 * w[1..].iter().map(|&v| u32::from(v)).sum::<u32>();
        assert_eq!(total, 256);
        // exp(-1/8) ratio between neighbours of the centre, within rounding
        assert!((f64::from(w[1]) / f64::from(w[0]) - (-0.125f64).exp()).abs() < 0.03);
        assert!(w.windows(2).all(|p| p[0] >= p[1]));
    }

    #[test]
    fn kernel_validation_rules() {
        assert!(matches!(GaussianKernel::new(10, 2.0), Err(ConfigError::BlurSize { size: 10 })));
        assert!(matches!(GaussianKernel::new(33, 2.0), Err(ConfigError::BlurSize { size: 33 })));
        assert!(matches!(GaussianKernel::new(11, -1.0), Err(ConfigError::BlurSigma { .. })));
        assert!(matches!(GaussianKernel::new(11, f64::NAN), Err(ConfigError::BlurSigma { .. })));
        assert!(GaussianKernel::new(11, 0.0).is_ok());
        assert_eq!(GaussianKernel::new(1, 0.0).unwrap().weights(), &[256]);
    }

    #[test]
    fn matches_an_exact_blur_within_one_level() {
        let kernel = GaussianKernel::new(11, 2.0).unwrap();
        let mut scratch = BlurScratch::default();
        for (width, height) in [(37, 23), (7, 5), (1, 1), (12, 40)] {
            let src: Vec<u8> =
                (0..width * height * 3).map(|i| ((i * 7919 + i / 3 * 31) % 256) as u8).collect();
            let mut dst = vec![0; src.len()];
            blur_rgb(&src, &mut dst, width, height, &kernel, &mut scratch);
            let exact = reference(&src, width, height, &kernel);
            for (i, (&d, &e)) in dst.iter().zip(&exact).enumerate() {
                assert!((d as f64 - e).abs() <= 1.0, "{width}x{height} at {i}: {d} vs {e}");
            }
        }
    }

    #[test]
    fn a_flat_image_stays_flat() {
        let kernel = GaussianKernel::new(11, 2.0).unwrap();
        let src = vec![173u8; 20 * 15 * 3];
        let mut dst = vec![0; src.len()];
        blur_rgb(&src, &mut dst, 20, 15, &kernel, &mut BlurScratch::default());
        assert!(dst.iter().all(|&v| v == 173));
    }

    #[test]
    fn reflect101_matches_opencv() {
        let n = 5;
        let got: Vec<usize> = (-4..9).map(|i| reflect101(i, n)).collect();
        assert_eq!(got, vec![4, 3, 2, 1, 0, 1, 2, 3, 4, 3, 2, 1, 0]);
    }
}
