//! Units and fixed constants of the Affetto setup.
//!
//! - Joint angles are in % of each joint's range (0–100); commands only within
//!   [`CMD_MIN_PCT`]–[`CMD_MAX_PCT`].
//! - Time is counted in ticks of the 30 Hz control loop: 1 tick = [`TICK_S`] seconds.
//! - Image positions are in pixels; 1 px ≈ [`CM_PER_PX`] cm at the arm (thesis §4.5).
//! - Pressures are in kPa.

/// Control rate of Affetto's arm commands (thesis §3.1), in Hz.
pub const TICK_HZ: f64 = 30.0;
/// Duration of one control tick, in seconds.
pub const TICK_S: f64 = 1.0 / TICK_HZ;
/// Lowest joint command allowed for safety, in % of range.
pub const CMD_MIN_PCT: f64 = 5.0;
/// Highest joint command allowed for safety, in % of range.
pub const CMD_MAX_PCT: f64 = 95.0;
/// Home posture of every joint, in % of range.
pub const HOME_PCT: f64 = 50.0;
/// Centimetres per camera pixel at the arm's distance (thesis §4.5: 0.085–0.089).
pub const CM_PER_PX: f64 = 0.087;

/// Converts a duration in seconds to a whole number of ticks (rounded to nearest).
pub fn seconds_to_ticks(seconds: f64) -> u64 {
    if seconds.is_finite() && seconds > 0.0 { (seconds * TICK_HZ).round() as u64 } else { 0 }
}

/// Converts a number of ticks to seconds.
pub fn ticks_to_seconds(ticks: u64) -> f64 {
    ticks as f64 * TICK_S
}

/// Clamps one joint command to the safe range 5–95 %. A non-finite value (NaN, ±∞) becomes
/// [`HOME_PCT`]: no command outside the safe range can ever be produced.
pub fn clamp_command_pct(value: f64) -> f64 {
    if value.is_finite() { value.clamp(CMD_MIN_PCT, CMD_MAX_PCT) } else { HOME_PCT }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamp_keeps_every_value_in_range() {
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1e300, 0.0, 4.99, 50.0, 95.01, 1e300]
        {
            let c = clamp_command_pct(v);
            assert!((CMD_MIN_PCT..=CMD_MAX_PCT).contains(&c), "{v} -> {c}");
        }
        assert_eq!(clamp_command_pct(42.0), 42.0);
    }

    #[test]
    fn ticks_round_trip() {
        assert_eq!(seconds_to_ticks(2.0), 60);
        assert_eq!(seconds_to_ticks(-1.0), 0);
        assert_eq!(seconds_to_ticks(f64::NAN), 0);
        assert!((ticks_to_seconds(30) - 1.0).abs() < 1e-12);
    }
}
