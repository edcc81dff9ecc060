//! Affetto's joint PID, exactly as affctrllib computes it.
//!
//! For each joint, once per 30 Hz tick:
//!
//! ```text
//! e  = q_des − q
//! Σ += e                                  (per-call sum, no dt)
//! u  = kP·e + kD·(dq_des − dq) + kI·Σ
//! ca = clip(stiffness + u, 0, 600) kPa    (agonist valve)
//! cb = clip(stiffness − u, 0, 600) kPa    (antagonist valve)
//! ```
//!
//! The simulator runs it inside [`crate::SimArm`]'s [`Robot::step`](purkinje_core::Robot::step);
//! the Affetto driver reuses it host-side.

use purkinje_core::{Joints, N_JOINTS};
use serde::{Deserialize, Serialize};

/// Lowest valve pressure command, in kPa.
pub const VALVE_MIN_KPA: f64 = 0.0;
/// Highest valve pressure command, in kPa.
pub const VALVE_MAX_KPA: f64 = 600.0;

/// Gains of one joint's PID (units: kPa per % of range, per %/s, per %·tick).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PidGains {
    /// Proportional gain, kPa per % of error.
    pub kp: f64,
    /// Derivative gain, kPa per %/s of velocity error.
    pub kd: f64,
    /// Integral gain, kPa per %·tick of accumulated error (the sum has no dt).
    pub ki: f64,
}

impl PidGains {
    /// Gains (kP, kD, kI).
    pub const fn new(kp: f64, kd: f64, ki: f64) -> Self {
        Self { kp, kd, ki }
    }
}

/// The gains affctrllib uses on Affetto's arm joints (indices 2–5 = J1–J4).
pub const AFFETTO_ARM_GAINS: [PidGains; N_JOINTS] = [
    PidGains::new(5.48, 0.044, 0.0005),
    PidGains::new(3.08, 0.148, 0.0036),
    PidGains::new(3.64, 0.016, 0.001),
    PidGains::new(3.4, 0.016, 0.0009),
];

/// Affetto's stiffness (the pressure both chambers hold at zero control), in kPa.
pub const AFFETTO_STIFFNESS_KPA: f64 = 400.0;

/// Affetto's antagonistic-valve PID over four joints (state: the error sums).
#[derive(Debug, Clone, PartialEq)]
pub struct AffettoPid {
    /// Per-joint gains, J1–J4.
    pub gains: [PidGains; N_JOINTS],
    /// Pressure both valves hold at zero control, in kPa (Affetto: 400).
    pub stiffness_kpa: f64,
    integral: [f64; N_JOINTS],
}

impl AffettoPid {
    /// A PID with the given gains and stiffness, error sums at zero.
    pub fn new(gains: [PidGains; N_JOINTS], stiffness_kpa: f64) -> Self {
        Self { gains, stiffness_kpa, integral: [0.0; N_JOINTS] }
    }

    /// Affetto's arm PID: [`AFFETTO_ARM_GAINS`], stiffness 400 kPa.
    pub fn affetto_arm() -> Self {
        Self::new(AFFETTO_ARM_GAINS, AFFETTO_STIFFNESS_KPA)
    }

    /// One control update: valve commands `[ca, cb]` per joint, in kPa, clipped to 0–600.
    ///
    /// A non-finite error (a NaN sensor value) leaves that joint's sum untouched and gives
    /// neutral valves (`stiffness`, `stiffness`), so one bad reading never poisons the state.
    pub fn update(
        &mut self,
        q_des: &Joints,
        dq_des: &Joints,
        q: &Joints,
        dq: &Joints,
    ) -> [[f64; 2]; N_JOINTS] {
        let mut out = [[self.stiffness_kpa; 2]; N_JOINTS];
        for (i, valves) in out.iter_mut().enumerate() {
            let g = self.gains[i];
            let e = q_des[i] - q[i];
            let de = dq_des[i] - dq[i];
            if !e.is_finite() {
                continue;
            }
            self.integral[i] += e;
            let d = if de.is_finite() { g.kd * de } else { 0.0 };
            let u = g.kp * e + d + g.ki * self.integral[i];
            valves[0] = (self.stiffness_kpa + u).clamp(VALVE_MIN_KPA, VALVE_MAX_KPA);
            valves[1] = (self.stiffness_kpa - u).clamp(VALVE_MIN_KPA, VALVE_MAX_KPA);
        }
        out
    }

    /// Clears the error sums.
    pub fn reset(&mut self) {
        self.integral = [0.0; N_JOINTS];
    }

    /// The current error sums Σ(q_des − q), in %·tick.
    pub fn integral(&self) -> [f64; N_JOINTS] {
        self.integral
    }

    /// Sets the error sums (e.g. to continue a controller that ran before a recording began).
    /// Non-finite values become 0.
    pub fn set_integral(&mut self, sums: [f64; N_JOINTS]) {
        self.integral = sums.map(|v| if v.is_finite() { v } else { 0.0 });
    }
}

impl Default for AffettoPid {
    fn default() -> Self {
        Self::affetto_arm()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_affctrllib_formula() {
        let mut pid = AffettoPid::affetto_arm();
        let q_des = Joints([60.0, 40.0, 50.0, 50.0]);
        let dq_des = Joints([0.0, 0.0, 10.0, 0.0]);
        let q = Joints([50.0, 50.0, 50.0, 52.0]);
        let dq = Joints([5.0, -5.0, 0.0, 0.0]);
        let v1 = pid.update(&q_des, &dq_des, &q, &dq);
        let u0 = 5.48 * 10.0 + 0.044 * -5.0 + 0.0005 * 10.0;
        assert!((v1[0][0] - (400.0 + u0)).abs() < 1e-12);
        assert!((v1[0][1] - (400.0 - u0)).abs() < 1e-12);
        // second call: the integral is the per-call sum (no dt)
        let v2 = pid.update(&q_des, &dq_des, &q, &dq);
        let u0b = 5.48 * 10.0 + 0.044 * -5.0 + 0.0005 * 20.0;
        assert!((v2[0][0] - (400.0 + u0b)).abs() < 1e-12);
        assert_eq!(pid.integral()[3], -4.0);
        pid.reset();
        assert_eq!(pid.integral(), [0.0; 4]);
    }

    #[test]
    fn valves_are_clipped() {
        let mut pid = AffettoPid::affetto_arm();
        let v = pid.update(
            &Joints::splat(100.0),
            &Joints::splat(0.0),
            &Joints::splat(0.0),
            &Joints::splat(0.0),
        );
        assert_eq!(v[0], [600.0, 0.0]);
        for j in v {
            assert_eq!(j[0], 600.0);
            assert!((0.0..=600.0).contains(&j[1]));
        }
        let v = pid.update(
            &Joints::splat(f64::NAN),
            &Joints::splat(0.0),
            &Joints::splat(0.0),
            &Joints::splat(0.0),
        );
        assert_eq!(v[0], [400.0, 400.0]);
    }
}
