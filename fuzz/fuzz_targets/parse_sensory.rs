//! Fuzzes Affetto's packet parsers: any datagram must give a packet or an error, never a
//! panic, and a parsed packet must hold exactly the expected number of finite values.
#![no_main]

use libfuzzer_sys::fuzz_target;
use purkinje_affetto::protocol::{
    AFFETTO_DOF, format_sensory, format_valve_command, parse_sensory, parse_valve_command,
};

fuzz_target!(|data: &[u8]| {
    // The first byte picks the joint count (0..=15), so short and long packets are both hit.
    let (n, bytes) = match data.split_first() {
        Some((&b, rest)) if b & 0x80 != 0 => (usize::from(b & 0x0f), rest),
        _ => (AFFETTO_DOF, data),
    };
    if let Ok(p) = parse_sensory(bytes, n) {
        assert_eq!(p.joints.len(), n);
        for j in &p.joints {
            assert!(j.q_pct.is_finite() && j.pa_kpa.is_finite() && j.pb_kpa.is_finite());
        }
        // what we format, we parse back
        let again = parse_sensory(format_sensory(&p).as_bytes(), n).expect("re-parse");
        assert_eq!(again.joints.len(), n);
    }
    if let Ok(v) = parse_valve_command(bytes, n) {
        assert_eq!(v.len(), n);
        let kpa: Vec<[f64; 2]> = v
            .iter()
            .map(|c| [purkinje_affetto::protocol::code_to_kpa(c[0]), purkinje_affetto::protocol::code_to_kpa(c[1])])
            .collect();
        let back = parse_valve_command(format_valve_command(&kpa).as_bytes(), n).expect("re-parse");
        assert_eq!(back, v);
    }
});
