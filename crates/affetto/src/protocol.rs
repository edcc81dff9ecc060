//! Affetto's UDP wire format, as its public control library (affctrllib) speaks it.
//!
//! - **Sensory packets** (robot PC → host, 100 Hz, host port 50000): ASCII, for each of the
//!   robot's joints (13 on Affetto) the triplet `q pa pb` separated by whitespace — the joint
//!   angle `q` in % of range and the two chamber pressures `pa`, `pb` in kPa. affctrllib
//!   strips the datagram and splits it on whitespace ([`parse_sensory`] does the same, and
//!   also drops trailing NUL bytes).
//! - **Valve commands** (host → robot PC, 30 Hz, robot port 50010): ASCII, interleaved
//!   `ca0 cb0 ca1 cb1 …` for every joint, integers 0–255 where 255 = 600 kPa (affctrllib's
//!   `scale`: clip to the input range 0–600 kPa, multiply by 255/600, format with `.0f`).
//!   [`format_valve_command`] writes them; [`parse_valve_command`] reads them back (the
//!   virtual Affetto's side).
//!
//! Parsing never panics: any datagram (truncated, extra fields, non-numbers, huge numbers,
//! empty, not UTF-8) gives either a packet or a [`PacketError`] that says what was wrong.

use std::fmt::Write as _;

/// Lowest valve pressure, in kPa (affctrllib's `input_range[0]`).
pub const VALVE_MIN_KPA: f64 = 0.0;
/// Highest valve pressure, in kPa (affctrllib's `input_range[1]`).
pub const VALVE_MAX_KPA: f64 = 600.0;
/// Largest valve command value on the wire (8-bit DAC).
pub const VALVE_MAX_CODE: u8 = 255;
/// Largest magnitude a sensory value may have before the packet is rejected as implausible
/// (angles are 0–100 %, pressures 0–600 kPa; this only catches garbage such as `1e300`).
pub const SENSORY_ABS_LIMIT: f64 = 1.0e4;
/// Number of joints Affetto reports (its default joint count).
pub const AFFETTO_DOF: usize = 13;

/// One joint's sensor reading.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct JointReading {
    /// Joint angle (potentiometer), in % of range.
    pub q_pct: f64,
    /// Pressure of chamber a, in kPa.
    pub pa_kpa: f64,
    /// Pressure of chamber b, in kPa.
    pub pb_kpa: f64,
}

/// One sensory datagram: a reading for every joint of the robot, in Affetto's joint order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SensoryPacket {
    /// Readings, index = Affetto joint index (0-based).
    pub joints: Vec<JointReading>,
}

/// Why a datagram was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PacketError {
    /// The datagram held no fields at all.
    #[error("empty packet, expected {expected} values")]
    Empty {
        /// Number of values expected.
        expected: usize,
    },
    /// The datagram is not valid UTF-8 text.
    #[error("packet is not ASCII text (invalid UTF-8 at byte {at})")]
    NotText {
        /// Byte offset of the first invalid byte.
        at: usize,
    },
    /// Too few or too many fields (truncated or extra values).
    #[error("packet has {found} values, expected {expected} ({joints} joints x {per_joint})")]
    FieldCount {
        /// Fields found.
        found: usize,
        /// Fields expected.
        expected: usize,
        /// Joint count configured.
        joints: usize,
        /// Fields per joint (3 for sensory `q pa pb`, 2 for valve `ca cb`).
        per_joint: usize,
    },
    /// A field is not a number.
    #[error("value {index} ('{text}') is not a number")]
    NotANumber {
        /// 0-based position of the field in the packet.
        index: usize,
        /// The field (truncated to 16 characters).
        text: String,
    },
    /// A field is a number outside what the protocol allows (non-finite, implausibly large,
    /// or a valve value outside 0–255).
    #[error("value {index} = {value} is out of range (expected {expected})")]
    OutOfRange {
        /// 0-based position of the field in the packet.
        index: usize,
        /// The value.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
}

/// Splits a datagram into whitespace-separated fields, as affctrllib's `split_received_msg`
/// (decode, strip, split on whitespace). Trailing NUL padding is ignored.
fn fields(bytes: &[u8]) -> Result<Vec<&str>, PacketError> {
    let end = bytes.iter().rposition(|&b| b != 0).map_or(0, |i| i + 1);
    let text = std::str::from_utf8(&bytes[..end])
        .map_err(|e| PacketError::NotText { at: e.valid_up_to() })?;
    Ok(text.split_ascii_whitespace().collect())
}

fn number(index: usize, text: &str) -> Result<f64, PacketError> {
    text.parse::<f64>()
        .map_err(|_| PacketError::NotANumber { index, text: text.chars().take(16).collect() })
}

fn check_count(found: usize, joints: usize, per_joint: usize) -> Result<(), PacketError> {
    let expected = joints * per_joint;
    if found == 0 {
        return Err(PacketError::Empty { expected });
    }
    if found != expected {
        return Err(PacketError::FieldCount { found, expected, joints, per_joint });
    }
    Ok(())
}

/// Parses one sensory datagram of `n_joints` joints (`q pa pb` each).
pub fn parse_sensory(bytes: &[u8], n_joints: usize) -> Result<SensoryPacket, PacketError> {
    let fields = fields(bytes)?;
    check_count(fields.len(), n_joints, 3)?;
    let mut values = [0.0; 3];
    let mut joints = Vec::with_capacity(n_joints);
    for (j, chunk) in fields.chunks_exact(3).enumerate() {
        for (k, text) in chunk.iter().enumerate() {
            let index = 3 * j + k;
            let v = number(index, text)?;
            if !v.is_finite() || v.abs() > SENSORY_ABS_LIMIT {
                return Err(PacketError::OutOfRange {
                    index,
                    value: v,
                    expected: "a finite value within ±1e4",
                });
            }
            values[k] = v;
        }
        joints.push(JointReading { q_pct: values[0], pa_kpa: values[1], pb_kpa: values[2] });
    }
    Ok(SensoryPacket { joints })
}

/// Formats a sensory datagram (the virtual Affetto's side): `q pa pb` per joint, two
/// decimals, space-separated.
pub fn format_sensory(packet: &SensoryPacket) -> String {
    let mut out = String::with_capacity(packet.joints.len() * 24);
    for (i, r) in packet.joints.iter().enumerate() {
        if i > 0 {
            out.push(' ');
        }
        let _ = write!(out, "{:.2} {:.2} {:.2}", r.q_pct, r.pa_kpa, r.pb_kpa);
    }
    out
}

/// Converts a pressure in kPa to its 8-bit valve code: clipped to 0–600 kPa, scaled by
/// 255/600 and rounded (affctrllib's `scale` + `.0f`). A non-finite pressure becomes 0
/// (vent), so no undefined value reaches a valve.
pub fn kpa_to_code(kpa: f64) -> u8 {
    if !kpa.is_finite() {
        return 0;
    }
    let c = kpa.clamp(VALVE_MIN_KPA, VALVE_MAX_KPA) * f64::from(VALVE_MAX_CODE)
        / (VALVE_MAX_KPA - VALVE_MIN_KPA);
    c.round() as u8
}

/// Converts an 8-bit valve code back to kPa.
pub fn code_to_kpa(code: u8) -> f64 {
    VALVE_MIN_KPA + f64::from(code) * (VALVE_MAX_KPA - VALVE_MIN_KPA) / f64::from(VALVE_MAX_CODE)
}

/// Formats a valve command datagram: `ca0 cb0 ca1 cb1 …` (one `[ca, cb]` pair in kPa per
/// joint, in Affetto's joint order) as integer codes 0–255.
pub fn format_valve_command(valves_kpa: &[[f64; 2]]) -> String {
    let mut out = String::with_capacity(valves_kpa.len() * 8);
    for (i, [a, b]) in valves_kpa.iter().enumerate() {
        if i > 0 {
            out.push(' ');
        }
        let _ = write!(out, "{} {}", kpa_to_code(*a), kpa_to_code(*b));
    }
    out
}

/// Parses a valve command datagram of `n_joints` joints into `[ca, cb]` codes per joint.
/// Values must be numbers within 0–255 (fractions are rounded, as a robot PC reading
/// `%f` would).
pub fn parse_valve_command(bytes: &[u8], n_joints: usize) -> Result<Vec<[u8; 2]>, PacketError> {
    let fields = fields(bytes)?;
    check_count(fields.len(), n_joints, 2)?;
    let mut out = Vec::with_capacity(n_joints);
    let mut pair = [0u8; 2];
    for (j, chunk) in fields.chunks_exact(2).enumerate() {
        for (k, text) in chunk.iter().enumerate() {
            let index = 2 * j + k;
            let v = number(index, text)?;
            if !(0.0..=f64::from(VALVE_MAX_CODE)).contains(&v) {
                return Err(PacketError::OutOfRange { index, value: v, expected: "0-255" });
            }
            pair[k] = v.round() as u8;
        }
        out.push(pair);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensory_round_trip() {
        let packet = SensoryPacket {
            joints: (0..AFFETTO_DOF)
                .map(|i| JointReading {
                    q_pct: i as f64 * 7.25,
                    pa_kpa: 100.0 + i as f64,
                    pb_kpa: 412.5 - i as f64,
                })
                .collect(),
        };
        let text = format_sensory(&packet);
        let back = parse_sensory(text.as_bytes(), AFFETTO_DOF).unwrap();
        assert_eq!(back, packet);
    }

    #[test]
    fn sensory_accepts_affctrllib_whitespace_and_nul_padding() {
        let p = parse_sensory(b"  1 2 3\t4.5  5e1\n6 \n\0\0", 2).unwrap();
        assert_eq!(p.joints[1], JointReading { q_pct: 4.5, pa_kpa: 50.0, pb_kpa: 6.0 });
    }

    #[test]
    fn sensory_errors_say_what_is_wrong() {
        assert_eq!(parse_sensory(b"", 13), Err(PacketError::Empty { expected: 39 }));
        assert_eq!(parse_sensory(b" \n", 1), Err(PacketError::Empty { expected: 3 }));
        assert!(matches!(
            parse_sensory(b"1 2 3 4", 1),
            Err(PacketError::FieldCount { found: 4, expected: 3, .. })
        ));
        assert!(matches!(
            parse_sensory(b"1 2", 1),
            Err(PacketError::FieldCount { found: 2, expected: 3, .. })
        ));
        assert!(matches!(
            parse_sensory(b"1 x 3", 1),
            Err(PacketError::NotANumber { index: 1, .. })
        ));
        assert!(matches!(
            parse_sensory(b"1 2 1e400", 1),
            Err(PacketError::OutOfRange { index: 2, .. })
        ));
        assert!(matches!(
            parse_sensory(b"nan 2 3", 1),
            Err(PacketError::OutOfRange { index: 0, .. })
        ));
        assert!(matches!(parse_sensory(&[b'1', b' ', 0xff], 1), Err(PacketError::NotText { .. })));
        let msg = parse_sensory(b"1 2", 1).unwrap_err().to_string();
        assert!(msg.contains("2 values") && msg.contains("expected 3"), "{msg}");
    }

    #[test]
    fn valve_codes_follow_affctrllib_scale() {
        assert_eq!(kpa_to_code(0.0), 0);
        assert_eq!(kpa_to_code(600.0), 255);
        assert_eq!(kpa_to_code(400.0), 170); // 400 * 255 / 600 = 170
        assert_eq!(kpa_to_code(-50.0), 0);
        assert_eq!(kpa_to_code(1e9), 255);
        assert_eq!(kpa_to_code(f64::NAN), 0);
        for code in 0..=255u8 {
            assert_eq!(kpa_to_code(code_to_kpa(code)), code);
        }
    }

    #[test]
    fn valve_command_is_interleaved_and_round_trips() {
        let valves = [[400.0, 400.0], [600.0, 0.0], [123.0, 477.0]];
        let text = format_valve_command(&valves);
        assert_eq!(text, "170 170 255 0 52 203");
        let back = parse_valve_command(text.as_bytes(), 3).unwrap();
        assert_eq!(back, vec![[170, 170], [255, 0], [52, 203]]);
        for (pair, v) in back.iter().zip(valves) {
            for k in 0..2 {
                assert!((code_to_kpa(pair[k]) - v[k]).abs() <= 600.0 / 255.0 / 2.0 + 1e-9);
            }
        }
        assert!(matches!(
            parse_valve_command(b"1 256", 1),
            Err(PacketError::OutOfRange { index: 1, .. })
        ));
        assert!(matches!(parse_valve_command(b"1 2 3", 1), Err(PacketError::FieldCount { .. })));
    }
}
