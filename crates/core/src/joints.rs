use serde::{Deserialize, Serialize};

use crate::units::{HOME_PCT, clamp_command_pct};

/// Number of arm joints driven by purkinje (the thesis's J1–J4; Affetto indices 2–5).
pub const N_JOINTS: usize = 4;

/// Names of J1–J4 as the thesis (§4.6) describes them.
pub const JOINT_NAMES: [&str; N_JOINTS] =
    ["J1 shoulder lift", "J2 shoulder rotation", "J3 elbow rotation", "J4 elbow bend"];

/// Four joint angles in % of range, index 0 = J1 … index 3 = J4.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Joints(pub [f64; N_JOINTS]);

impl Joints {
    /// Every joint at the same value.
    pub const fn splat(value_pct: f64) -> Self {
        Self([value_pct; N_JOINTS])
    }

    /// The home posture: 50 % on every joint.
    pub const fn home() -> Self {
        Self::splat(HOME_PCT)
    }

    /// Clamped to the safe command range 5–95 % (non-finite entries become 50 %).
    pub fn clamped_command(self) -> Self {
        Self(self.0.map(clamp_command_pct))
    }

    /// True when every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|v| v.is_finite())
    }

    /// Largest absolute difference to `other`, in %.
    pub fn max_abs_diff(&self, other: &Joints) -> f64 {
        self.0.iter().zip(other.0.iter()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max)
    }
}

impl Default for Joints {
    fn default() -> Self {
        Self::home()
    }
}

impl std::ops::Index<usize> for Joints {
    type Output = f64;
    fn index(&self, i: usize) -> &f64 {
        &self.0[i]
    }
}

impl std::ops::IndexMut<usize> for Joints {
    fn index_mut(&mut self, i: usize) -> &mut f64 {
        &mut self.0[i]
    }
}

/// An end-effector position in camera pixels (x to the right, y downward, as images index).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pixel {
    /// Horizontal pixel coordinate.
    pub x: f64,
    /// Vertical pixel coordinate (grows downward).
    pub y: f64,
}

impl Pixel {
    /// A pixel at (x, y).
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }

    /// Euclidean distance to `other`, in px.
    pub fn distance(&self, other: &Pixel) -> f64 {
        ((self.x - other.x).powi(2) + (self.y - other.y).powi(2)).sqrt()
    }

    /// As a `[x, y]` array.
    pub const fn to_array(self) -> [f64; 2] {
        [self.x, self.y]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamped_command_is_safe() {
        let j = Joints([f64::NAN, -3.0, 120.0, 33.0]).clamped_command();
        assert_eq!(j, Joints([50.0, 5.0, 95.0, 33.0]));
    }

    #[test]
    fn pixel_distance() {
        assert!((Pixel::new(0.0, 0.0).distance(&Pixel::new(3.0, 4.0)) - 5.0).abs() < 1e-12);
    }
}
