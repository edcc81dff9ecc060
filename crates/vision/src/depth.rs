//! The depth at the ball (thesis Appendix .3).
//!
//! The RealSense depth image has many zeros (failed measurements), often right at the ball's
//! centre. The thesis's fix: the mean of the non-zero values of the 5 × 5 window around the
//! centre pixel, which cut the failed readings from ~50 % to ~6 % of frames. The robust
//! option here takes the median instead, and a jump gate rejects a reading that differs from
//! the last accepted one by more than `jump_gate_mm` (the physically impossible ~400 → ~800 mm
//! jumps of the thesis's Figure 5); after `gate_reset_after` rejections in a row the next
//! reading is accepted again, so a wrong first value cannot lock the reader out.

use purkinje_core::Pixel;
use serde::{Deserialize, Serialize};

use crate::error::ConfigError;

pub use crate::image::DepthImage;

/// How the valid values of the window are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DepthMethod {
    /// The mean of the non-zero values (the thesis's).
    #[default]
    Mean,
    /// The median of the non-zero values (the mean of the middle two for an even count).
    Median,
}

/// Settings of the depth reading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DepthConfig {
    /// Side of the square window around the centre pixel, odd, 1–31 px (default 5, the
    /// thesis's; 1 reads the centre pixel alone, which fails about half the time).
    pub window: usize,
    /// Mean (default, the thesis's) or median of the non-zero values.
    pub method: DepthMethod,
    /// Reject a reading farther than this from the last accepted one, mm (default `None`:
    /// no gate). A ball on a child-sized arm moves at most ~30 mm per 30 Hz frame.
    pub jump_gate_mm: Option<f64>,
    /// After this many gated readings in a row, accept the next one (default 5).
    pub gate_reset_after: usize,
}

impl Default for DepthConfig {
    fn default() -> Self {
        Self { window: 5, method: DepthMethod::Mean, jump_gate_mm: None, gate_reset_after: 5 }
    }
}

impl DepthConfig {
    /// Validates the settings and builds a reader (with no last value yet).
    pub fn build(&self) -> Result<DepthReader, ConfigError> {
        if self.window.is_multiple_of(2) || !(1..=31).contains(&self.window) {
            return Err(ConfigError::DepthWindow { size: self.window });
        }
        if let Some(g) = self.jump_gate_mm
            && !(g.is_finite() && g > 0.0)
        {
            return Err(ConfigError::JumpGate { value: g });
        }
        Ok(DepthReader { config: *self, last_mm: None, rejected_in_a_row: 0 })
    }
}

/// One depth reading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DepthReading {
    /// The depth in mm; `None` is "no depth" (no valid pixel, or gated).
    pub depth_mm: Option<f64>,
    /// Share of the window's pixels that held a measurement (0–1; pixels outside the image
    /// count as missing).
    pub valid_share: f64,
    /// True when the jump gate rejected the window's value.
    pub gated: bool,
}

/// The window's combined value and valid share, without any gate.
pub fn read_window(
    depth: &DepthImage,
    centre: Pixel,
    window: usize,
    method: DepthMethod,
) -> (Option<f64>, f64) {
    let half = (window / 2) as i64;
    let (cx, cy) = (centre.x.round() as i64, centre.y.round() as i64);
    let (w, h) = (i64::from(depth.width()), i64::from(depth.height()));
    let mut values: Vec<u16> = Vec::with_capacity(window * window);
    for y in cy - half..=cy + half {
        for x in cx - half..=cx + half {
            if (0..w).contains(&x) && (0..h).contains(&y) {
                let v = depth.get_pixel(x as u32, y as u32);
                if v != 0 {
                    values.push(v);
                }
            }
        }
    }
    let share = values.len() as f64 / (window * window) as f64;
    if values.is_empty() {
        return (None, share);
    }
    let value = match method {
        DepthMethod::Mean => {
            values.iter().map(|&v| f64::from(v)).sum::<f64>() / values.len() as f64
        }
        DepthMethod::Median => {
            values.sort_unstable();
            let n = values.len();
            if n % 2 == 1 {
                f64::from(values[n / 2])
            } else {
                (f64::from(values[n / 2 - 1]) + f64::from(values[n / 2])) / 2.0
            }
        }
    };
    (Some(value), share)
}

/// A depth reader with the last accepted value (for the jump gate). Build it with
/// [`DepthConfig::build`].
#[derive(Debug, Clone)]
pub struct DepthReader {
    config: DepthConfig,
    last_mm: Option<f64>,
    rejected_in_a_row: usize,
}

impl DepthReader {
    /// The settings.
    pub fn config(&self) -> &DepthConfig {
        &self.config
    }

    /// Reads the depth at `centre` (the tracked ball's centre) and updates the gate.
    pub fn read(&mut self, depth: &DepthImage, centre: Pixel) -> DepthReading {
        let (value, valid_share) =
            read_window(depth, centre, self.config.window, self.config.method);
        let Some(v) = value else {
            return DepthReading { depth_mm: None, valid_share, gated: false };
        };
        if let (Some(gate), Some(last)) = (self.config.jump_gate_mm, self.last_mm)
            && (v - last).abs() > gate
            && self.rejected_in_a_row < self.config.gate_reset_after
        {
            self.rejected_in_a_row += 1;
            return DepthReading { depth_mm: None, valid_share, gated: true };
        }
        self.rejected_in_a_row = 0;
        self.last_mm = Some(v);
        DepthReading { depth_mm: Some(v), valid_share, gated: false }
    }

    /// Forgets the last value (the next reading is accepted whatever it is).
    pub fn reset(&mut self) {
        self.last_mm = None;
        self.rejected_in_a_row = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image_with(patch: &[[u16; 5]; 5], cx: u32, cy: u32) -> DepthImage {
        let mut img = DepthImage::new(20, 20);
        for (dy, row) in patch.iter().enumerate() {
            for (dx, &v) in row.iter().enumerate() {
                img.put_pixel(cx + dx as u32 - 2, cy + dy as u32 - 2, v);
            }
        }
        img
    }

    #[test]
    fn median_and_gate() {
        let flat = image_with(&[[450; 5]; 5], 10, 10);
        let far = image_with(&[[900; 5]; 5], 10, 10);
        let cfg = DepthConfig {
            method: DepthMethod::Median,
            jump_gate_mm: Some(100.0),
            gate_reset_after: 2,
            ..DepthConfig::default()
        };
        let mut r = cfg.build().unwrap();
        let c = Pixel::new(10.2, 9.8);
        assert_eq!(r.read(&flat, c).depth_mm, Some(450.0));
        let g = r.read(&far, c);
        assert!(g.gated && g.depth_mm.is_none() && g.valid_share == 1.0);
        assert!(r.read(&far, c).gated);
        assert_eq!(r.read(&far, c).depth_mm, Some(900.0), "accepted after 2 rejections");
        assert_eq!(r.read(&far, c).depth_mm, Some(900.0));
    }

    #[test]
    fn median_resists_an_outlier() {
        let mut patch = [[0u16; 5]; 5];
        patch[0] = [450, 452, 451, 0, 0];
        patch[4] = [2000, 0, 0, 0, 0];
        let img = image_with(&patch, 10, 10);
        let (m, share) = read_window(&img, Pixel::new(10.0, 10.0), 5, DepthMethod::Median);
        assert_eq!(m, Some(451.5), "mean of the middle two of 450, 451, 452, 2000");
        assert!((share - 4.0 / 25.0).abs() < 1e-12);
        let (mean, _) = read_window(&img, Pixel::new(10.0, 10.0), 5, DepthMethod::Mean);
        assert!(mean.unwrap() > 800.0);
    }

    #[test]
    fn window_clipped_at_the_border_counts_outside_as_missing() {
        let img = DepthImage::from_pixel(4, 4, 500);
        let (v, share) = read_window(&img, Pixel::new(0.0, 0.0), 5, DepthMethod::Mean);
        assert_eq!(v, Some(500.0));
        assert!((share - 9.0 / 25.0).abs() < 1e-12);
    }

    #[test]
    fn validation_rules() {
        let bad = DepthConfig { window: 4, ..DepthConfig::default() };
        assert!(matches!(bad.build(), Err(ConfigError::DepthWindow { size: 4 })));
        let bad = DepthConfig { jump_gate_mm: Some(-3.0), ..DepthConfig::default() };
        assert!(matches!(bad.build(), Err(ConfigError::JumpGate { .. })));
        let bad = DepthConfig { jump_gate_mm: Some(f64::NAN), ..DepthConfig::default() };
        assert!(matches!(bad.build(), Err(ConfigError::JumpGate { .. })));
    }
}
