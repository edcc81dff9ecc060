//! [`SimArm`]: the simulated Affetto arm.
//!
//! # The plant (per joint i, on a fixed fine step `dt = 1/(30·substeps_per_tick)` s)
//!
//! ```text
//! valves (ca, cb) ──dead time──> (ca', cb')
//! pa += (ca' − pa)·dt/τ,   pb += (cb' − pb)·dt/τ                         first-order lag
//! net = (pa − pb) + c·Σ_neighbours (pa_j − pb_j)                          coupling
//!       − k_s·(pa + pb)/800·(q − 50)                                      passive stiffness
//!       − gravity(q)                                                      posture-dependent load
//! stuck:    stays stuck (v = 0) until |net| > F_s·(1 + w_f·cold) for longer than the
//!           breakaway time
//! sliding:  v ← (v + g·w(t)·(net − sign(v)·F_c·(1 + w_f·cold))·dt) / (1 + b·(1 + w_b·cold)·dt)
//!           sticks again when v crosses zero; |v| ≤ v_max; q ∈ [0, 100]
//! ```
//!
//! Gravity (kPa), with α β γ δ the J1–J4 angles and `lever = (L1 + L2 cos δ)/(L1 + L2)`:
//! J1 `G1·sin α·lever`, J2 `G2·sin β·cos α·lever`, J3 `G3·sin γ·sin δ`, J4 `G4·sin(δ + β)`.
//!
//! `w(t) = max(0.2, 1 + σ·OU(t))` is the slowly wandering sliding gain (loop-to-loop
//! variability acting only while a joint slides); `cold ∈ [0, 1]` grows at rest
//! (`d cold/dt = (1 − cold)/τ_cool`) and decays with travel (`× exp(−|dq|/D_warm)`): the
//! warm-up effect.
//!
//! # One tick ([`Robot::step`])
//!
//! The command is clamped to 5–95 %, Affetto's PID ([`AffettoPid`]) turns it into valve
//! commands from the last potentiometer reading (dq by finite difference of the readings,
//! dq_des = 0), the plant advances by `substeps_per_tick` fine steps, and the tick ends with a
//! new potentiometer reading and a camera frame.

use purkinje_core::seed::{ChaCha8Rng, derive_seed, rng};
use purkinje_core::units::TICK_S;
use purkinje_core::{Joints, N_JOINTS, Observation, Pixel, Robot, RobotError};
use rand::RngExt as _;
use rand_distr::StandardNormal;

use crate::kinematics::{self, BallView};
use crate::params::{JointParams, ParamError, SimArmParams};
use crate::pid::{AffettoPid, VALVE_MAX_KPA, VALVE_MIN_KPA};

/// Pressure sum at which the passive stiffness is nominal, in kPa.
const NOMINAL_PRESSURE_SUM_KPA: f64 = 800.0;
/// The gravity load is re-evaluated every this many fine steps (it changes slowly; the
/// trigonometry dominates the cost of a step).
const GRAVITY_EVERY: u64 = 4;

/// The simulated Affetto arm (see the module documentation for the model).
#[derive(Debug, Clone)]
pub struct SimArm {
    params: SimArmParams,
    /// Per-joint parameters after the per-robot jitter.
    joints: [JointParams; N_JOINTS],
    pid: AffettoPid,
    dt: f64,
    q: [f64; N_JOINTS],
    v: [f64; N_JOINTS],
    stuck: [bool; N_JOINTS],
    breakaway: [u32; N_JOINTS],
    breakaway_steps: u32,
    pressures: [[f64; 2]; N_JOINTS],
    delay: Vec<[[f64; 2]; N_JOINTS]>,
    delay_idx: usize,
    last_valves: [[f64; 2]; N_JOINTS],
    gravity: [f64; N_JOINTS],
    wander: [f64; N_JOINTS],
    wander_rho: f64,
    cold: [f64; N_JOINTS],
    substeps_done: u64,
    tick: u64,
    last_command: Joints,
    last_sensed: Joints,
    prev_sensed: Joints,
    rng_sensor: ChaCha8Rng,
    rng_camera: ChaCha8Rng,
    rng_depth: ChaCha8Rng,
    rng_wander: ChaCha8Rng,
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample::<f64, _>(StandardNormal)
}

impl SimArm {
    /// A simulated arm at rest at home (50 % on every joint), seeded by `seed`.
    pub fn new(params: SimArmParams, seed: u64) -> Result<SimArm, ParamError> {
        params.validate()?;
        let mut rng_params = rng(derive_seed(seed, "sim.params", 0));
        let mut joints = params.joints;
        if params.param_jitter > 0.0 {
            for j in &mut joints {
                let mut f =
                    || (1.0 + params.param_jitter * normal(&mut rng_params)).clamp(0.5, 1.5);
                j.drive_gain *= f();
                let fr = f();
                j.static_friction_kpa *= fr;
                j.sliding_friction_kpa *= fr;
                j.gravity_kpa *= f();
                j.pressure_tau_s *= f();
            }
        }
        let dt = params.plant_dt_s();
        let neutral = [[params.stiffness_kpa; 2]; N_JOINTS];
        let delay_len = (params.dead_time_s / dt).round() as usize;
        let home = Joints::home();
        Ok(SimArm {
            pid: AffettoPid::new(params.pid_gains, params.stiffness_kpa),
            joints,
            dt,
            q: home.0,
            v: [0.0; N_JOINTS],
            stuck: [true; N_JOINTS],
            breakaway: [0; N_JOINTS],
            breakaway_steps: (params.breakaway_s / dt).round() as u32,
            pressures: neutral,
            delay: vec![neutral; delay_len],
            delay_idx: 0,
            last_valves: neutral,
            gravity: [0.0; N_JOINTS],
            wander: [0.0; N_JOINTS],
            wander_rho: (-TICK_S / params.wander.tau_s).exp(),
            cold: [params.warmup.initial_cold; N_JOINTS],
            substeps_done: 0,
            tick: 0,
            last_command: home,
            last_sensed: home,
            prev_sensed: home,
            rng_sensor: rng(derive_seed(seed, "sim.sensor", 0)),
            rng_camera: rng(derive_seed(seed, "sim.camera", 0)),
            rng_depth: rng(derive_seed(seed, "sim.depth", 0)),
            rng_wander: rng(derive_seed(seed, "sim.wander", 0)),
            params,
        })
    }

    /// The default arm ([`SimArmParams::default`]) seeded by `seed`.
    pub fn default_with_seed(seed: u64) -> SimArm {
        // The defaults are validated by a unit test; an error here is a programming error.
        match SimArm::new(SimArmParams::default(), seed) {
            Ok(arm) => arm,
            Err(e) => unreachable!("default parameters are invalid: {e}"),
        }
    }

    /// The parameters this arm was built with (before the per-robot jitter).
    pub fn params(&self) -> &SimArmParams {
        &self.params
    }

    /// The per-joint parameters in effect (after the per-robot jitter).
    pub fn joint_params(&self) -> &[JointParams; N_JOINTS] {
        &self.joints
    }

    /// Duration of one fine plant step, in s.
    pub fn plant_dt_s(&self) -> f64 {
        self.dt
    }

    /// Simulated time since creation, in s.
    pub fn sim_time_s(&self) -> f64 {
        self.substeps_done as f64 * self.dt
    }

    /// Chamber pressures `[pa, pb]` per joint, in kPa.
    pub fn chamber_pressures_kpa(&self) -> [[f64; 2]; N_JOINTS] {
        self.pressures
    }

    /// The last valve commands the plant received, in kPa.
    pub fn last_valves_kpa(&self) -> [[f64; 2]; N_JOINTS] {
        self.last_valves
    }

    /// True joint angles (noise-free), in %.
    pub fn true_joints_pct(&self) -> Joints {
        Joints(self.q)
    }

    /// True joint velocities, in %/s.
    pub fn true_velocity_pct_s(&self) -> Joints {
        Joints(self.v)
    }

    /// How cold each joint is, 0 (warm) to 1 (cold): the warm-up state.
    pub fn coldness(&self) -> [f64; N_JOINTS] {
        self.cold
    }

    /// Affetto's PID as the arm runs it (e.g. to inspect or reset its error sums).
    pub fn pid_mut(&mut self) -> &mut AffettoPid {
        &mut self.pid
    }

    /// A potentiometer reading: the true angles plus Gaussian noise, clipped to 0–100 %.
    pub fn sense_joints_pct(&mut self) -> Joints {
        let sigma = self.params.sensor_noise_pct;
        let mut out = self.q;
        for v in &mut out {
            *v = (*v + sigma * normal(&mut self.rng_sensor)).clamp(0.0, 100.0);
        }
        Joints(out)
    }

    /// What the camera sees of the ball, without noise.
    pub fn ball_view(&self) -> BallView {
        kinematics::ball_view(&self.params.geometry, &self.params.camera, &Joints(self.q))
    }

    /// One camera frame: the detected ball centre (noisy; `None` when lost or outside the
    /// image) and the depth channel's value (`None` when disabled or every pixel of the
    /// window is a hole).
    pub fn observe_camera(&mut self) -> (Option<Pixel>, Option<f64>) {
        let view = self.ball_view();
        let cam = self.params.camera;
        let lost: f64 = self.rng_camera.random();
        let nx = normal(&mut self.rng_camera);
        let ny = normal(&mut self.rng_camera);
        let pixel = (view.in_image && lost >= cam.lost_prob).then(|| {
            Pixel::new(
                view.pixel.x + cam.pixel_noise_px * nx,
                view.pixel.y + cam.pixel_noise_px * ny,
            )
        });
        let depth = if self.params.depth.enabled && pixel.is_some() {
            self.depth_reading(view.depth_mm)
        } else {
            None
        };
        (pixel, depth)
    }

    /// Appendix .3's depth channel: holes in a window, the mean of the non-zero values,
    /// occasional jumps to ghost depths.
    fn depth_reading(&mut self, true_mm: f64) -> Option<f64> {
        let d = self.params.depth;
        let r = &mut self.rng_depth;
        let bad = r.random::<f64>() < d.bad_frame_prob;
        let hole = if bad { d.bad_frame_hole_prob } else { d.hole_prob };
        let n_px = d.window_px * d.window_px;
        let valid = (0..n_px).filter(|_| r.random::<f64>() >= hole).count();
        if valid == 0 {
            return None;
        }
        let value = if r.random::<f64>() < d.jump_prob {
            let band = d.ghost_bands_mm[usize::from(r.random::<bool>())];
            band[0] + (band[1] - band[0]) * r.random::<f64>()
        } else {
            true_mm + d.noise_mm / (valid as f64).sqrt() * normal(r)
        };
        Some(value)
    }

    /// Advances the plant by `substeps` fine steps with the given valve commands `[ca, cb]`
    /// per joint (kPa; clipped to 0–600, non-finite values become the stiffness).
    pub fn advance_with_valves(&mut self, valves_kpa: [[f64; 2]; N_JOINTS], substeps: u32) {
        let stiffness = self.params.stiffness_kpa;
        let valves = valves_kpa.map(|pair| {
            pair.map(
                |v| if v.is_finite() { v.clamp(VALVE_MIN_KPA, VALVE_MAX_KPA) } else { stiffness },
            )
        });
        self.last_valves = valves;
        let per_tick = u64::from(self.params.substeps_per_tick);
        for _ in 0..substeps {
            self.fine_step(valves);
            self.substeps_done += 1;
            if self.substeps_done.is_multiple_of(per_tick) {
                self.update_wander();
            }
        }
    }

    fn update_wander(&mut self) {
        let rho = self.wander_rho;
        let s = (1.0 - rho * rho).sqrt();
        for w in &mut self.wander {
            *w = rho * *w + s * normal(&mut self.rng_wander);
        }
    }

    fn fine_step(&mut self, valves: [[f64; 2]; N_JOINTS]) {
        let dt = self.dt;
        let applied = if self.delay.is_empty() {
            valves
        } else {
            let out = self.delay[self.delay_idx];
            self.delay[self.delay_idx] = valves;
            self.delay_idx = (self.delay_idx + 1) % self.delay.len();
            out
        };
        let mut dp = [0.0; N_JOINTS];
        for i in 0..N_JOINTS {
            let k = (dt / self.joints[i].pressure_tau_s).min(1.0);
            let p = &mut self.pressures[i];
            p[0] += (applied[i][0] - p[0]) * k;
            p[1] += (applied[i][1] - p[1]) * k;
            dp[i] = p[0] - p[1];
        }
        if self.substeps_done.is_multiple_of(GRAVITY_EVERY) {
            self.gravity = self.gravity_kpa();
        }
        let gravity = self.gravity;
        let coupling = self.params.coupling;
        let warm = self.params.warmup;
        let cool_k = dt / warm.cool_tau_s;
        let sigma = self.params.wander.sigma;
        for i in 0..N_JOINTS {
            let jp = &self.joints[i];
            let neighbours = if i > 0 { dp[i - 1] } else { 0.0 }
                + if i + 1 < N_JOINTS { dp[i + 1] } else { 0.0 };
            let sum = self.pressures[i][0] + self.pressures[i][1];
            let net = dp[i] + coupling * neighbours
                - jp.passive_stiffness_kpa_per_pct * sum / NOMINAL_PRESSURE_SUM_KPA
                    * (self.q[i] - 50.0)
                - gravity[i];
            let cold = self.cold[i];
            let friction_scale = 1.0 + warm.friction_gain * cold;
            if self.stuck[i] {
                if net.abs() > jp.static_friction_kpa * friction_scale {
                    self.breakaway[i] += 1;
                } else {
                    self.breakaway[i] = 0;
                }
                if self.breakaway[i] > self.breakaway_steps {
                    self.stuck[i] = false;
                    self.breakaway[i] = 0;
                } else {
                    self.v[i] = 0.0;
                    self.cold[i] += (1.0 - cold) * cool_k;
                    continue;
                }
            }
            let v = self.v[i];
            let dir = if v != 0.0 { v.signum() } else { net.signum() };
            let gain = jp.drive_gain * (1.0 + sigma * self.wander[i]).max(0.2);
            let damping = jp.damping_per_s * (1.0 + warm.damping_gain * cold);
            let force = net - dir * jp.sliding_friction_kpa * friction_scale;
            let mut v_new = (v + gain * force * dt) / (1.0 + damping * dt);
            if v_new * dir <= 0.0 {
                // velocity reversed or vanished: friction holds the joint
                v_new = 0.0;
                self.stuck[i] = true;
            }
            v_new = v_new.clamp(-jp.max_speed_pct_s, jp.max_speed_pct_s);
            let mut q = self.q[i] + v_new * dt;
            if !(0.0..=100.0).contains(&q) {
                q = q.clamp(0.0, 100.0);
                v_new = 0.0;
                self.stuck[i] = true;
            }
            let travel = (q - self.q[i]).abs();
            // first order of exp(−travel/D): travel per fine step is tiny
            self.cold[i] =
                ((cold + (1.0 - cold) * cool_k) * (1.0 - travel / warm.warm_travel_pct)).max(0.0);
            self.q[i] = q;
            self.v[i] = v_new;
        }
    }

    /// Gravity load per joint, in kPa (see the module documentation).
    fn gravity_kpa(&self) -> [f64; N_JOINTS] {
        let g = &self.params.geometry;
        let [a, b, c, d] = kinematics::joint_angles_rad(g, &Joints(self.q));
        let (sd, cd) = d.sin_cos();
        let lever = (g.upper_arm_m + g.forearm_m * cd) / (g.upper_arm_m + g.forearm_m);
        let (sa, ca) = a.sin_cos();
        let j = &self.joints;
        [
            j[0].gravity_kpa * sa * lever,
            j[1].gravity_kpa * b.sin() * ca * lever,
            j[2].gravity_kpa * c.sin() * sd,
            j[3].gravity_kpa * (d + b).sin(),
        ]
    }
}

impl Robot for SimArm {
    fn step(&mut self, command: Joints) -> Result<Observation, RobotError> {
        let cmd = command.clamped_command();
        let q = self.last_sensed;
        let mut dq = Joints::splat(0.0);
        for i in 0..N_JOINTS {
            dq[i] = (q[i] - self.prev_sensed[i]) / TICK_S;
        }
        let valves = self.pid.update(&cmd, &Joints::splat(0.0), &q, &dq);
        self.advance_with_valves(valves, self.params.substeps_per_tick);
        self.prev_sensed = self.last_sensed;
        self.last_sensed = self.sense_joints_pct();
        let (pixel, depth_mm) = self.observe_camera();
        self.tick += 1;
        self.last_command = cmd;
        Ok(Observation { tick: self.tick, joints_pct: self.last_sensed, pixel, depth_mm })
    }

    fn tick(&self) -> u64 {
        self.tick
    }

    fn last_command(&self) -> Joints {
        self.last_command
    }

    fn name(&self) -> &str {
        "sim"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_at_home_and_at_rest() {
        let mut arm = SimArm::default_with_seed(1);
        assert_eq!(arm.true_joints_pct(), Joints::home());
        let obs = arm.hold(Joints::home(), 30).unwrap();
        assert!(obs.joints_pct.max_abs_diff(&Joints::home()) < 5.0);
        assert!((arm.sim_time_s() - 1.0).abs() < 1e-9);
        assert_eq!(arm.tick(), 30);
    }

    #[test]
    fn commands_are_clamped() {
        let mut arm = SimArm::default_with_seed(1);
        arm.step(Joints([f64::NAN, -10.0, 200.0, 50.0])).unwrap();
        assert_eq!(arm.last_command(), Joints([50.0, 5.0, 95.0, 50.0]));
    }

    #[test]
    fn plant_advances_by_whole_fine_steps() {
        let mut arm = SimArm::default_with_seed(1);
        let dt = arm.plant_dt_s();
        arm.advance_with_valves([[600.0, 0.0]; 4], 12);
        assert!((arm.sim_time_s() - 12.0 * dt).abs() < 1e-12);
        // dead time: nothing reached the chambers yet
        assert_eq!(arm.chamber_pressures_kpa(), [[400.0, 400.0]; 4]);
        arm.advance_with_valves([[600.0, 0.0]; 4], 200);
        assert!(arm.chamber_pressures_kpa()[0][0] > 450.0);
    }
}
