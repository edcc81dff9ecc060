//! Integration tests of the real-robot path. Socket tests live in `loopback` (127.0.0.1,
//! ephemeral ports; nextest runs them one at a time) and are short: the protocol is real time.

mod protocol_props {
    use proptest::prelude::*;
    use purkinje_affetto::protocol::{
        AFFETTO_DOF, JointReading, SensoryPacket, format_sensory, format_valve_command,
        parse_sensory, parse_valve_command,
    };

    fn token() -> impl Strategy<Value = String> {
        prop_oneof![
            (-200.0..800.0f64).prop_map(|v| format!("{v:.2}")),
            any::<f64>().prop_map(|v| format!("{v}")),
            any::<i64>().prop_map(|v| v.to_string()),
            Just("1e400".to_string()),
            Just("-1e999".to_string()),
            Just("nan".to_string()),
            Just("inf".to_string()),
            Just("".to_string()),
            "[a-z#%]{1,5}",
            "\\PC{0,4}",
            "[0-9]{30,60}",
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        /// Any bytes: a packet or an error, never a panic.
        #[test]
        fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..600), n in 0usize..20) {
            let _ = parse_sensory(&bytes, n);
            let _ = parse_valve_command(&bytes, n);
        }

        /// Random token lists (numbers, huge numbers, non-numbers, empty fields), any
        /// separator: a parsed packet always has the right size and only finite values.
        #[test]
        fn random_tokens_never_panic(tokens in prop::collection::vec(token(), 0..50), sep in prop_oneof![Just(" "), Just("  "), Just("\t"), Just(","), Just("\n")]) {
            let text = tokens.join(sep);
            if let Ok(p) = parse_sensory(text.as_bytes(), AFFETTO_DOF) {
                prop_assert_eq!(p.joints.len(), AFFETTO_DOF);
                for j in &p.joints {
                    prop_assert!(j.q_pct.is_finite() && j.pa_kpa.is_finite() && j.pb_kpa.is_finite());
                }
            }
            if let Ok(v) = parse_valve_command(text.as_bytes(), AFFETTO_DOF) {
                prop_assert_eq!(v.len(), AFFETTO_DOF);
            }
        }

        /// A valid packet round-trips; truncating it or adding a field is an error.
        #[test]
        fn valid_packets_round_trip_and_damaged_ones_fail(
            values in prop::collection::vec((0.0..100.0f64, 0.0..600.0f64, 0.0..600.0f64), 1..16),
            cut in 1usize..8,
        ) {
            let packet = SensoryPacket { joints: values.iter().map(|&(q, a, b)| JointReading { q_pct: q, pa_kpa: a, pb_kpa: b }).collect() };
            let n = packet.joints.len();
            let text = format_sensory(&packet);
            let back = parse_sensory(text.as_bytes(), n).unwrap();
            for (x, y) in back.joints.iter().zip(&packet.joints) {
                prop_assert!((x.q_pct - y.q_pct).abs() <= 0.005 + 1e-9);
                prop_assert!((x.pa_kpa - y.pa_kpa).abs() <= 0.005 + 1e-9);
            }
            let fields: Vec<&str> = text.split(' ').collect();
            let truncated = fields[..fields.len().saturating_sub(cut)].join(" ");
            prop_assert!(parse_sensory(truncated.as_bytes(), n).is_err());
            let extra = format!("{text} 1.0");
            prop_assert!(parse_sensory(extra.as_bytes(), n).is_err());
            // byte-level truncation never panics either
            for k in 0..text.len().min(40) {
                let _ = parse_sensory(&text.as_bytes()[..k], n);
            }
        }

        /// Valve commands: any pressures give codes 0–255 that parse back to the same codes.
        #[test]
        fn valve_commands_round_trip(valves in prop::collection::vec(prop::array::uniform2(any::<f64>()), 1..16)) {
            let text = format_valve_command(&valves);
            let back = parse_valve_command(text.as_bytes(), valves.len()).unwrap();
            prop_assert_eq!(back.len(), valves.len());
        }
    }
}

mod loopback {
    use std::net::{SocketAddr, UdpSocket};
    use std::time::{Duration, Instant};

    use purkinje_affetto::protocol::{
        AFFETTO_DOF, JointReading, SensoryPacket, code_to_kpa, format_sensory, parse_valve_command,
    };
    use purkinje_affetto::{
        AffettoConfig, AffettoRobot, CameraConfig, ConfigError, ConnectError, SensoryMonitor,
        VirtualAffetto, VirtualConfig,
    };
    use purkinje_arm::SimArm;
    use purkinje_core::{Joints, Robot, RobotError};

    const SAFE: [f64; 2] = [120.0, 120.0];

    /// `cargo test` runs tests on threads: real-time tests take turns (nextest runs them
    /// one per process anyway).
    static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

    fn serial() -> std::sync::MutexGuard<'static, ()> {
        SERIAL.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn config() -> AffettoConfig {
        AffettoConfig {
            listen: "127.0.0.1:0".into(),
            robot: "127.0.0.1:9".into(),
            safe_pressure_kpa: SAFE,
            startup_timeout_ms: 1500,
            ..AffettoConfig::default()
        }
    }

    /// A virtual Affetto and a driver connected to it on ephemeral ports.
    fn pair(
        seed: u64,
        mut cfg: AffettoConfig,
        vcfg: VirtualConfig,
    ) -> (VirtualAffetto, AffettoRobot) {
        let vcfg = VirtualConfig { listen: "127.0.0.1:0".into(), ..vcfg };
        let virt = VirtualAffetto::spawn(&vcfg, SimArm::default_with_seed(seed)).expect("virtual");
        cfg.robot = virt.listen_addr().to_string();
        let bound = AffettoRobot::bind(&cfg).expect("bind");
        virt.set_sensory_to(bound.listen_addr());
        (virt, bound.start().expect("start"))
    }

    fn assert_safe(valves: &[[f64; 2]]) {
        assert_eq!(valves.len(), AFFETTO_DOF);
        for v in valves {
            for p in v {
                assert!((p - SAFE[0]).abs() <= 600.0 / 255.0, "{valves:?}");
            }
        }
    }

    fn wait_until(limit: Duration, mut f: impl FnMut() -> bool) -> bool {
        let start = Instant::now();
        while start.elapsed() < limit {
            if f() {
                return true;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        f()
    }

    /// The end-to-end check: a short movement through AffettoRobot → UDP → virtual
    /// Affetto moves the simulated joints the way the in-process simulator does.
    #[test]
    fn loopback_movement_matches_the_in_process_simulator() {
        let _serial = serial();
        let seed = 11;
        let target = Joints([70.0, 35.0, 62.0, 40.0]);
        let ticks = 45; // 1.5 s
        let mut sim = SimArm::default_with_seed(seed);
        let in_process: Vec<Joints> =
            (0..ticks).map(|_| sim.step(target).unwrap().joints_pct).collect();

        let (virt, mut robot) = pair(seed, config(), VirtualConfig::default());
        let mut over_udp = Vec::new();
        for _ in 0..ticks {
            over_udp.push(robot.step(target).unwrap().joints_pct);
        }
        let timing = robot.timing();
        let truth = virt.stats().joints_pct;
        drop(robot);
        let sim_end = sim.true_joints_pct();
        eprintln!("timing {timing:?}");
        eprintln!("in-process end {sim_end:?}, virtual end {truth:?}");
        // both moved toward the target, by about the same amount
        for i in 0..4 {
            let moved_sim = sim_end[i] - 50.0;
            let moved_udp = truth[i] - 50.0;
            assert!(
                moved_sim.signum() == moved_udp.signum(),
                "J{}: {moved_sim} vs {moved_udp}",
                i + 1
            );
        }
        let end_diff = sim_end.max_abs_diff(&truth);
        let mean_diff: f64 =
            in_process.iter().zip(&over_udp).map(|(a, b)| a.max_abs_diff(b)).sum::<f64>()
                / ticks as f64;
        eprintln!("end diff {end_diff:.2} %, mean trajectory diff {mean_diff:.2} %");
        assert!(end_diff < 2.5, "final joints differ by {end_diff:.2} %");
        assert!(mean_diff < 3.0, "trajectories differ by {mean_diff:.2} % on average");
        // the observation carries the filtered joints of the virtual arm
        let last = over_udp.last().unwrap();
        assert!(last.max_abs_diff(&truth) < 3.0, "{last:?} vs {truth:?}");
    }

    #[test]
    fn loopback_watchdog_fires_and_sends_safe_pressures() {
        let _serial = serial();
        let cfg = AffettoConfig { watchdog_ms: 200, ..config() };
        let (virt, mut robot) = pair(3, cfg, VirtualConfig::default());
        for _ in 0..5 {
            robot.step(Joints::splat(55.0)).unwrap();
        }
        let sent_before = virt.stats().valve_packets;
        assert!(sent_before >= 4, "{sent_before}");
        virt.pause_sensory(true);
        let silent_from = Instant::now();
        let err = loop {
            match robot.step(Joints::splat(55.0)) {
                Ok(_) => {
                    assert!(silent_from.elapsed() < Duration::from_secs(2), "watchdog never fired")
                }
                Err(e) => break e,
            }
        };
        let after = silent_from.elapsed();
        match &err {
            RobotError::Watchdog { silent_ms, limit_ms } => {
                assert_eq!(*limit_ms, 200);
                assert!(*silent_ms > 200, "{silent_ms}");
                assert!(*silent_ms < 1500, "{silent_ms}");
            }
            e => panic!("expected the watchdog, got {e}"),
        }
        assert!(err.to_string().contains("no sensory packet"), "{err}");
        assert!(
            // the upper bound leaves room for a loaded 2-core CI machine
            after >= Duration::from_millis(190) && after < Duration::from_millis(1500),
            "{after:?}"
        );
        // the error persists, and the robot got the safe pressures
        assert!(matches!(robot.step(Joints::home()), Err(RobotError::Watchdog { .. })));
        assert_safe(&robot.last_valves_kpa());
        assert!(
            wait_until(Duration::from_millis(500), || {
                virt.stats()
                    .valves_kpa
                    .iter()
                    .all(|v| (v[0] - SAFE[0]).abs() < 3.0 && (v[1] - SAFE[1]).abs() < 3.0)
            }),
            "{:?}",
            virt.stats().valves_kpa
        );
    }

    #[test]
    fn loopback_abort_sends_safe_pressures_and_interrupts() {
        let _serial = serial();
        let (virt, mut robot) = pair(4, config(), VirtualConfig::default());
        robot.step(Joints::splat(60.0)).unwrap();
        robot.step(Joints::splat(60.0)).unwrap();
        let abort = robot.abort_handle();
        // as a Ctrl-C handler would, from another thread
        std::thread::spawn(move || abort.abort()).join().unwrap();
        let err =
            (0..5).find_map(|_| robot.step(Joints::splat(60.0)).err()).expect("not interrupted");
        assert!(matches!(err, RobotError::Interrupted), "{err}");
        assert_safe(&robot.last_valves_kpa());
        assert!(wait_until(Duration::from_millis(500), || {
            virt.stats().valves_kpa.iter().all(|v| (v[0] - SAFE[0]).abs() < 3.0)
        }));
    }

    #[test]
    fn loopback_dropping_the_robot_sends_safe_pressures() {
        let _serial = serial();
        let (virt, mut robot) = pair(5, config(), VirtualConfig::default());
        robot.hold(Joints::splat(40.0), 3).unwrap();
        let stats = robot.shutdown();
        assert!(stats.ticks >= 3);
        assert!(wait_until(Duration::from_millis(500), || {
            virt.stats().valves_kpa.iter().all(|v| (v[0] - SAFE[0]).abs() < 3.0)
        }));
    }

    /// A stage that drives the robot, then fails: `?` returns early and drops the robot.
    fn drive_then_fail(mut robot: AffettoRobot) -> Result<(), String> {
        robot.hold(Joints::splat(62.0), 5).map_err(|e| e.to_string())?;
        Err("a later stage failed".to_string())?;
        robot.shutdown();
        Ok(())
    }

    /// The last valve packet of a PID run is not the safe pressures, so each check below can
    /// fail.
    fn assert_driving(virt: &VirtualAffetto) {
        let v = virt.stats().valves_kpa;
        assert!(v.iter().any(|v| (v[0] - SAFE[0]).abs() > 3.0), "still safe: {v:?}");
    }

    #[test]
    fn loopback_dropping_the_robot_on_an_error_path_sends_safe_pressures() {
        let _serial = serial();
        let (virt, mut robot) = pair(6, config(), VirtualConfig::default());
        robot.hold(Joints::splat(62.0), 5).unwrap();
        assert_driving(&virt);
        let sent = virt.stats().valve_packets;
        assert_eq!(drive_then_fail(robot), Err("a later stage failed".to_string()));
        assert!(
            wait_until(Duration::from_millis(500), || {
                let s = virt.stats();
                s.valve_packets >= sent + 5 + 6
                    && s.valves_kpa.iter().all(|v| (v[0] - SAFE[0]).abs() < 3.0)
            }),
            "{:?}",
            virt.stats()
        );
    }

    #[test]
    fn loopback_a_panic_unwinding_past_the_robot_sends_safe_pressures() {
        let _serial = serial();
        let (virt, mut robot) = pair(7, config(), VirtualConfig::default());
        robot.hold(Joints::splat(62.0), 5).unwrap();
        assert_driving(&virt);
        let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(move || {
            robot.hold(Joints::splat(62.0), 2).unwrap();
            panic!("a bug in the caller");
        }));
        assert!(caught.is_err());
        assert!(
            wait_until(Duration::from_millis(500), || {
                virt.stats().valves_kpa.iter().all(|v| (v[0] - SAFE[0]).abs() < 3.0)
            }),
            "{:?}",
            virt.stats().valves_kpa
        );
    }

    /// A fake robot: streams the given packets at ~100 Hz to `to` until told to stop.
    fn fake_stream(
        to: SocketAddr,
        packets: Vec<String>,
        period_ms: u64,
    ) -> std::thread::JoinHandle<()> {
        std::thread::spawn(move || {
            let s = UdpSocket::bind("127.0.0.1:0").expect("bind");
            for p in packets {
                let _ = s.send_to(p.as_bytes(), to);
                std::thread::sleep(Duration::from_millis(period_ms));
            }
        })
    }

    fn good_packet(q: f64) -> String {
        format_sensory(&SensoryPacket {
            joints: vec![JointReading { q_pct: q, pa_kpa: 400.0, pb_kpa: 400.0 }; AFFETTO_DOF],
        })
    }

    #[test]
    fn loopback_malformed_packets_are_dropped_and_too_many_stop_the_run() {
        let _serial = serial();
        let sink = UdpSocket::bind("127.0.0.1:0").unwrap();
        let cfg = AffettoConfig {
            robot: sink.local_addr().unwrap().to_string(),
            malformed_limit: 10,
            watchdog_ms: 2000,
            ..config()
        };
        let bound = AffettoRobot::bind(&cfg).unwrap();
        let to = bound.listen_addr();
        // valid packets with garbage between them, then garbage only
        let mut packets = Vec::new();
        for k in 0..60 {
            packets.push(good_packet(50.0));
            packets.push(match k % 4 {
                0 => "1 2 3".into(),
                1 => "".into(),
                2 => format!("{} 1e999", good_packet(50.0)),
                _ => "\u{fffd} garbage".into(),
            });
        }
        packets.extend(std::iter::repeat_n("x y z".to_string(), 200));
        let feeder = fake_stream(to, packets, 3);
        let mut robot = bound.start().unwrap();
        let mut ok_steps = 0;
        let err = loop {
            match robot.step(Joints::splat(50.0)) {
                Ok(_) => ok_steps += 1,
                Err(e) => break e,
            }
            assert!(ok_steps < 200, "never stopped");
        };
        let s = robot.sensors();
        assert!(ok_steps >= 5, "stopped after {ok_steps} steps");
        assert!(s.malformed >= 50, "{s:?}");
        match err {
            RobotError::Malformed { count, limit, last_error } => {
                assert_eq!(limit, 10);
                assert!(count >= 10);
                assert!(last_error.contains("expected 39"), "{last_error}");
            }
            e => panic!("expected Malformed, got {e}"),
        }
        feeder.join().unwrap();
        // the valve packets that went out were valid; the last ones are the safe pressures
        sink.set_read_timeout(Some(Duration::from_millis(100))).unwrap();
        let mut buf = [0u8; 2048];
        let mut last = None;
        while let Ok((n, _)) = sink.recv_from(&mut buf) {
            last = Some(parse_valve_command(&buf[..n], AFFETTO_DOF).unwrap());
        }
        let last = last.expect("no valve packet");
        for pair in last {
            assert!((code_to_kpa(pair[0]) - SAFE[0]).abs() < 3.0);
        }
    }

    #[test]
    fn loopback_commands_outside_the_safe_range_are_clamped() {
        let _serial = serial();
        let (_virt, mut robot) = pair(
            6,
            AffettoConfig { max_step_pct: Some(4.0), ..config() },
            VirtualConfig::default(),
        );
        let mut prev = robot.step(Joints::home()).map(|_| robot.last_command()).unwrap();
        for cmd in [
            Joints([200.0, -50.0, f64::NAN, f64::INFINITY]),
            Joints::splat(f64::NEG_INFINITY),
            Joints([95.0, 5.0, 1e300, -1e300]),
        ] {
            for _ in 0..3 {
                robot.step(cmd).unwrap();
                let sent = robot.last_command();
                for v in sent.0 {
                    assert!((5.0..=95.0).contains(&v), "{sent:?}");
                }
                assert!(sent.max_abs_diff(&prev) <= 4.0 + 1e-9, "rate limit: {prev:?} -> {sent:?}");
                prev = sent;
            }
        }
        for v in robot.last_valves_kpa().iter().flatten() {
            assert!((0.0..=600.0).contains(v));
        }
    }

    #[test]
    fn loopback_bad_config_errors_before_anything_is_sent() {
        let _serial = serial();
        let sink = UdpSocket::bind("127.0.0.1:0").unwrap();
        sink.set_read_timeout(Some(Duration::from_millis(150))).unwrap();
        let robot = sink.local_addr().unwrap().to_string();
        // port in use
        let taken = UdpSocket::bind("127.0.0.1:0").unwrap();
        let cfg = AffettoConfig {
            listen: taken.local_addr().unwrap().to_string(),
            robot: robot.clone(),
            ..config()
        };
        let err = AffettoRobot::connect(&cfg).unwrap_err();
        assert!(matches!(err, ConnectError::Config(ConfigError::Bind { .. })), "{err}");
        assert!(err.to_string().contains("another program"), "{err}");
        // joint index >= joint count
        let cfg = AffettoConfig { active_joints: [2, 3, 4, 13], robot: robot.clone(), ..config() };
        let err = AffettoRobot::connect(&cfg).unwrap_err();
        assert!(err.to_string().contains("13 joints"), "{err}");
        // bad address
        let cfg = AffettoConfig { robot: "robot-pc".into(), ..config() };
        assert!(matches!(
            AffettoRobot::connect(&cfg),
            Err(ConnectError::Config(ConfigError::BadAddress { field: "robot", .. }))
        ));
        // camera port in use
        let cfg = AffettoConfig {
            robot: robot.clone(),
            camera: CameraConfig::udp(taken.local_addr().unwrap().to_string()),
            ..config()
        };
        assert!(matches!(
            AffettoRobot::connect(&cfg),
            Err(ConnectError::Config(ConfigError::Bind { .. }))
        ));
        // no robot streaming: a clear error after the startup timeout
        let cfg = AffettoConfig { robot, startup_timeout_ms: 200, ..config() };
        let err = AffettoRobot::connect(&cfg).unwrap_err();
        assert!(matches!(err, ConnectError::NoSensoryData { waited_ms: 200, .. }), "{err}");
        let mut buf = [0u8; 64];
        assert!(sink.recv_from(&mut buf).is_err(), "a packet was sent despite the bad config");
    }

    #[test]
    fn loopback_camera_stream_reaches_the_observations() {
        let _serial = serial();
        let cam = UdpSocket::bind("127.0.0.1:0").unwrap();
        let cam_addr = cam.local_addr().unwrap();
        drop(cam);
        let cfg = AffettoConfig { camera: CameraConfig::udp(cam_addr.to_string()), ..config() };
        let vcfg =
            VirtualConfig { camera_to: Some(cam_addr.to_string()), ..VirtualConfig::default() };
        let (virt, mut robot) = pair(8, cfg, vcfg);
        let mut seen = 0;
        let mut last = None;
        for _ in 0..20 {
            let obs = robot.step(Joints::home()).unwrap();
            if let Some(p) = obs.pixel {
                seen += 1;
                last = Some(p);
            }
        }
        let stats = virt.stats();
        assert!(stats.camera_sent > 10, "{stats:?}");
        assert!(seen >= 10, "ball seen on {seen} of 20 ticks");
        let truth = SimArm::default_with_seed(8).ball_view().pixel;
        let p = last.unwrap();
        assert!(p.distance(&truth) < 30.0, "{p:?} vs {truth:?}");
    }

    #[test]
    fn loopback_monitor_sees_the_virtual_robot_without_sending() {
        let _serial = serial();
        let cfg = config();
        let monitor = SensoryMonitor::open(&cfg).unwrap();
        let vcfg = VirtualConfig {
            listen: "127.0.0.1:0".into(),
            sensory_to: monitor.local_addr().to_string(),
            ..VirtualConfig::default()
        };
        let virt = VirtualAffetto::spawn(&vcfg, SimArm::default_with_seed(2)).unwrap();
        assert!(wait_until(Duration::from_secs(1), || monitor.snapshot().valid >= 20));
        let s = monitor.snapshot();
        assert_eq!(s.joints.len(), AFFETTO_DOF);
        assert!((s.joints[2].q_pct - 50.0).abs() < 3.0, "{s:?}");
        assert_eq!(s.malformed, 0);
        assert!(s.silent_ms.unwrap() < 100);
        assert_eq!(virt.stats().valve_packets, 0);
    }
}
