//! Perturbations of the simulated arm: changes made in the middle of a run, to test whether a
//! learned correction re-adapts.
//!
//! A [`Change`] describes one change; [`SimArm::set_changes`](crate::SimArm::set_changes)
//! applies a list of `(change, amount)` pairs, each at an amount `a ∈ [0, 1]` (0: nominal,
//! 1: the full change), to the **nominal** arm (as built, after its per-robot jitter),
//! replacing whatever it applied before; `&[]` restores the nominal arm. The robot's state
//! (angles, velocities, pressures, the PID's sums, the random streams, the coldness) is not
//! touched: the change happens under a running arm. A change at amount 0 is skipped, so the
//! arm runs bit for bit as the nominal one.
//!
//! # The changes, at amount a
//!
//! ```text
//! Load    m' = a·m at the hand. Extra gravity on joint i, in kPa, subtracted from `net`
//!         like the arm's own gravity (it resists lifting the hand):
//!             G_load,i = k_i · m' · g · ∂h_y/∂θ_i · s_i
//!         h: the hand (the ball with the forearm's own length, not moved by a tool),
//!         y up, θ_i in rad, s_i = sign(θ_i(100 %) − θ_i(0 %)) (+1 on the default arm).
//!         k_i (kPa per N·m) reads the joint's own gravity coefficient G_i (jittered) as the
//!         arm's own largest gravity torque at that joint (masses m_u, m_f of the Load):
//!             J1, J2: k = G / ((m_u·L1/2 + m_f·(L1 + L2/2))·g)
//!             J3, J4: k = G / (m_f·g·L2/2)
//!         evaluated with the arm's own gravity (every GRAVITY_EVERY fine steps), analytically:
//!             h_y = y_s + w_z sin γ sin α + (w_y cos β + w_z cos γ sin β) cos α,
//!             w_y = −(L1 + L2 cos δ), w_z = L2 sin δ.
//! Tool    the tracked ball sits at forearm length L2 + a·d (d = offset_cm/100): moved by
//!         a·d along the forearm's axis. The camera sees the moved ball; gravity's lever
//!         (and the load's hand) keep L2.
//! Camera  pixel' = c + R(a·roll)·(pixel − c) + a·shift,  c = (cx, cy) the principal point,
//!         R(φ) = [[cos φ, −sin φ], [sin φ, cos φ]] in image coordinates (x right, y down:
//!         a positive roll turns the picture clockwise on screen). `in_image` is judged on
//!         pixel'; the pixel noise is added after. Depth and apparent radius are unchanged.
//! Joint   on joint j: F_s, F_c × (1 + a(f − 1));  τ, T_d × (1 + a(l − 1)).
//!         A changed dead time changes the length of the joint's valve delay ring
//!         (round(T_d/dt) fine steps): the ring is rebuilt filled with the last valve
//!         commands sent (as if they had been held for the whole new dead time).
//! Drift   per joint j: bias += a·σ_b·b_j,  F_s, F_c × exp(a·σ_f·f_j),
//!         b_j, f_j ~ N(0, 1) drawn once from `seed` (derive_seed(seed, "perturb.drift", 0),
//!         in the order b_1, f_1, …, b_4, f_4): the same seed gives the same end points.
//! Arm     (a ∈ {0, 1}) the other description's joints (with this arm's per-robot jitter
//!         factors re-applied), PID gains, stiffness, coupling, geometry, camera, depth
//!         channel, warm-up, wander and sensor noise. Its substeps_per_tick and sensor.rate_hz
//!         must equal this arm's; the host's filter (sensor.filter_points) and the
//!         param_jitter stay this arm's (the host's software, the robot's own spread).
//! ```
//!
//! Several changes compose, applied in the order given: joint and drift factors multiply
//! (two frictions × 2 give × 4), loads add, tool offsets add, camera maps compose
//! (the later one acts on the earlier one's image). An arm swap sets the description the
//! other changes act on, wherever it stands in the list (at most one per list). All of a
//! list is checked before anything changes: on an error the arm is left as it was.

use std::path::{Path, PathBuf};

use purkinje_core::seed::{derive_seed, rng};
use purkinje_core::{N_JOINTS, Pixel};
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::file::{ArmFile, ArmFileError};
use crate::params::{CameraParams, JointParams, ParamError, SimArmParams};
use rand::RngExt as _;

/// Standard gravity, in m/s².
pub const G_M_S2: f64 = 9.81;

/// Largest load at the hand, in kg.
pub const MAX_LOAD_KG: f64 = 2.0;
/// Largest mass of an arm segment in a load's torque conversion, in kg.
pub const MAX_SEGMENT_KG: f64 = 10.0;
/// Tool offsets allowed, in cm.
pub const TOOL_RANGE_CM: [f64; 2] = [-10.0, 15.0];
/// Largest camera shift per axis, in px.
pub const MAX_SHIFT_PX: f64 = 200.0;
/// Largest camera roll, in degrees.
pub const MAX_ROLL_DEG: f64 = 30.0;
/// Friction and lag factors allowed.
pub const FACTOR_RANGE: [f64; 2] = [0.25, 4.0];
/// Largest drift bias spread, in kPa.
pub const MAX_DRIFT_BIAS_KPA: f64 = 50.0;
/// Largest drift spread of the log friction factor.
pub const MAX_DRIFT_LOG_SIGMA: f64 = 1.0;

fn default_upper_arm_kg() -> f64 {
    0.5
}
fn default_forearm_kg() -> f64 {
    0.4
}
fn one() -> f64 {
    1.0
}

/// One change to the simulated arm (see the module documentation for what each does).
///
/// TOML: internally tagged by `kind`, e.g. `change = { kind = "load", mass_kg = 0.3 }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Change {
    /// Extra mass at the hand: a posture-dependent gravity torque on every joint.
    Load {
        /// The mass, in kg (0 < m ≤ 2).
        mass_kg: f64,
        /// Mass of the upper arm in the torque conversion of J1, J2, in kg (default 0.5).
        #[serde(default = "default_upper_arm_kg")]
        upper_arm_kg: f64,
        /// Mass of the forearm in the torque conversion of every joint, in kg (default 0.4).
        #[serde(default = "default_forearm_kg")]
        forearm_kg: f64,
    },
    /// A tool: the tracked ball moved along the forearm's axis by `offset_cm` (positive: away
    /// from the elbow; −10 to 15 cm).
    Tool {
        /// The offset, in cm.
        offset_cm: f64,
    },
    /// The camera moved: the image shifted by `shift_px` = [dx, dy] and rotated by
    /// `roll_deg` about the principal point.
    Camera {
        /// The shift, in px (|dx|, |dy| ≤ 200; default [0, 0]).
        #[serde(default)]
        shift_px: [f64; 2],
        /// The roll, in degrees (|roll| ≤ 30; default 0).
        #[serde(default)]
        roll_deg: f64,
    },
    /// One joint stickier and/or slower: static and sliding friction × `friction`, pressure
    /// lag τ and dead time × `lag`.
    Joint {
        /// The joint, 1–4 (J1–J4).
        joint: usize,
        /// Friction factor (0.25–4, default 1).
        #[serde(default = "one")]
        friction: f64,
        /// Lag factor (0.25–4, default 1).
        #[serde(default = "one")]
        lag: f64,
    },
    /// Slow drift: each joint's bias and friction wander to random end points, reached at
    /// amount 1 (ramp it over many steps for a drift over a session).
    Drift {
        /// Spread of the bias end points, in kPa (0–50).
        bias_kpa: f64,
        /// Spread of the log friction factor's end points (0–1).
        friction_log_sigma: f64,
        /// Seed of the end points (default 0).
        #[serde(default)]
        seed: u64,
    },
    /// Another arm description (e.g. one fitted to another robot). `file` (an arm file, see
    /// [`ArmFile`]) is read by [`Change::resolve`], which fills `sim` and clears `file`.
    Arm {
        /// The arm file, relative to the base directory given to [`Change::resolve`].
        #[serde(default, skip_serializing_if = "Option::is_none")]
        file: Option<PathBuf>,
        /// The arm's parameters.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        sim: Option<Box<SimArmParams>>,
    },
}

/// A change, or a list of changes, that cannot be applied.
#[derive(Debug, thiserror::Error)]
pub enum PerturbError {
    /// A value outside its range.
    #[error("{key} must be {expected}, got {value}")]
    OutOfRange {
        /// The key (`mass_kg`).
        key: &'static str,
        /// The value given.
        value: f64,
        /// The range, in words (`within (0, 2] kg`).
        expected: &'static str,
    },
    /// An amount that is not a finite number in [0, 1].
    #[error("amount of change {index} ({label}) must be finite and within 0..=1, got {value}")]
    Amount {
        /// Position in the list, from 0.
        index: usize,
        /// The change's label.
        label: String,
        /// The amount given.
        value: f64,
    },
    /// A fractional amount for a change that cannot be ramped.
    #[error("amount of change {index} ({label}) must be 0 or 1 (it cannot be ramped), got {value}")]
    NotRampable {
        /// Position in the list, from 0.
        index: usize,
        /// The change's label.
        label: String,
        /// The amount given.
        value: f64,
    },
    /// An arm change with neither `file` nor `sim`.
    #[error("an arm change needs `file` (an arm file) or `sim` (its parameters)")]
    ArmMissing,
    /// An arm change whose file has not been read.
    #[error("arm change: `file` {0} has not been read (call resolve first)")]
    Unresolved(PathBuf),
    /// The other arm's file cannot be used.
    #[error("arm change: {0}")]
    ArmFile(#[source] ArmFileError),
    /// The other arm's parameters are invalid.
    #[error("arm change: sim.{0}")]
    ArmParams(#[source] ParamError),
    /// The other arm runs at another rate than this one.
    #[error("arm change: sim.{key} must equal this arm's {this}, got {other}")]
    ArmMismatch {
        /// `substeps_per_tick` or `sensor.rate_hz`.
        key: &'static str,
        /// This arm's value.
        this: f64,
        /// The other arm's value.
        other: f64,
    },
    /// More than one arm change in one list.
    #[error("at most one arm change per list, got another at position {index}")]
    TwoArms {
        /// Position of the second one, from 0.
        index: usize,
    },
    /// A tool offset that puts the ball behind the elbow.
    #[error(
        "offset_cm {offset_cm} (at amount {amount}) puts the ball behind the elbow of a \
         {forearm_m} m forearm"
    )]
    BallBehindElbow {
        /// The offset given, in cm.
        offset_cm: f64,
        /// Its amount.
        amount: f64,
        /// The forearm's length, in m.
        forearm_m: f64,
    },
}

fn check(
    key: &'static str,
    value: f64,
    ok: bool,
    expected: &'static str,
) -> Result<(), PerturbError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(PerturbError::OutOfRange { key, value, expected })
    }
}

/// A number as a label shows it (a true minus sign).
fn num(x: f64) -> String {
    format!("{x}").replace('-', "−")
}

impl Change {
    /// Checks every value; the error names the key, the value and the expected range.
    /// An arm change is checked on its `sim` when given (its `file` when read).
    pub fn validate(&self) -> Result<(), PerturbError> {
        match self {
            Change::Load { mass_kg, upper_arm_kg, forearm_kg } => {
                let m = *mass_kg;
                check("mass_kg", m, m > 0.0 && m <= MAX_LOAD_KG, "within (0, 2] kg")?;
                let u = *upper_arm_kg;
                check("upper_arm_kg", u, u > 0.0 && u <= MAX_SEGMENT_KG, "within (0, 10] kg")?;
                let f = *forearm_kg;
                check("forearm_kg", f, f > 0.0 && f <= MAX_SEGMENT_KG, "within (0, 10] kg")
            }
            Change::Tool { offset_cm } => {
                let [lo, hi] = TOOL_RANGE_CM;
                check("offset_cm", *offset_cm, (lo..=hi).contains(offset_cm), "within -10..=15 cm")
            }
            Change::Camera { shift_px, roll_deg } => {
                for (key, v) in [("shift_px[0]", shift_px[0]), ("shift_px[1]", shift_px[1])] {
                    check(key, v, v.abs() <= MAX_SHIFT_PX, "within -200..=200 px")?;
                }
                check("roll_deg", *roll_deg, roll_deg.abs() <= MAX_ROLL_DEG, "within -30..=30 deg")
            }
            Change::Joint { joint, friction, lag } => {
                let j = *joint;
                check("joint", j as f64, (1..=N_JOINTS).contains(&j), "1..=4 (J1-J4)")?;
                let [lo, hi] = FACTOR_RANGE;
                check("friction", *friction, (lo..=hi).contains(friction), "within 0.25..=4")?;
                check("lag", *lag, (lo..=hi).contains(lag), "within 0.25..=4")
            }
            Change::Drift { bias_kpa, friction_log_sigma, .. } => {
                let b = *bias_kpa;
                check("bias_kpa", b, (0.0..=MAX_DRIFT_BIAS_KPA).contains(&b), "within 0..=50 kPa")?;
                let s = *friction_log_sigma;
                check(
                    "friction_log_sigma",
                    s,
                    (0.0..=MAX_DRIFT_LOG_SIGMA).contains(&s),
                    "within 0..=1",
                )
            }
            Change::Arm { file, sim } => match (file, sim) {
                (_, Some(sim)) => sim.validate().map_err(PerturbError::ArmParams),
                (Some(_), None) => Ok(()),
                (None, None) => Err(PerturbError::ArmMissing),
            },
        }
    }

    /// Reads an arm change's `file` (relative to `base_dir`; an absolute path is used as is)
    /// into `sim` and clears `file`. Other changes are left as they are.
    pub fn resolve(&mut self, base_dir: &Path) -> Result<(), PerturbError> {
        if let Change::Arm { file, sim } = self
            && let Some(path) = file.take()
        {
            match ArmFile::read(&base_dir.join(&path)) {
                Ok(read) => *sim = Some(Box::new(read.arm)),
                Err(e) => {
                    *file = Some(path);
                    return Err(PerturbError::ArmFile(e));
                }
            }
        }
        Ok(())
    }

    /// A short text for reports: `load 0.3 kg`, `tool +5 cm`, `camera (10, −5) px, 2°`,
    /// `J4 friction ×2, lag ×1.5`, `drift 5 kPa, friction σ 0.2`, `arm other.toml`.
    pub fn label(&self) -> String {
        match self {
            Change::Load { mass_kg, .. } => format!("load {} kg", num(*mass_kg)),
            Change::Tool { offset_cm } => {
                let sign = if *offset_cm >= 0.0 { "+" } else { "" };
                format!("tool {sign}{} cm", num(*offset_cm))
            }
            Change::Camera { shift_px, roll_deg } => {
                let mut s = format!("camera ({}, {}) px", num(shift_px[0]), num(shift_px[1]));
                if *roll_deg != 0.0 {
                    s.push_str(&format!(", {}°", num(*roll_deg)));
                }
                s
            }
            Change::Joint { joint, friction, lag } => {
                let mut parts = Vec::new();
                if *friction != 1.0 {
                    parts.push(format!("friction ×{}", num(*friction)));
                }
                if *lag != 1.0 {
                    parts.push(format!("lag ×{}", num(*lag)));
                }
                if parts.is_empty() {
                    parts.push("unchanged".into());
                }
                format!("J{joint} {}", parts.join(", "))
            }
            Change::Drift { bias_kpa, friction_log_sigma, .. } => {
                format!("drift {} kPa, friction σ {}", num(*bias_kpa), num(*friction_log_sigma))
            }
            Change::Arm { file, .. } => match file {
                Some(path) => format!("arm {}", path.display()),
                None => "arm swap".into(),
            },
        }
    }

    /// Whether the change can be applied at a fractional amount (false for an arm swap).
    pub fn is_rampable(&self) -> bool {
        !matches!(self, Change::Arm { .. })
    }
}

/// The arm as built: the parameters, the jittered joints and the jitter factors
/// (`[drive_gain, friction, gravity, pressure_tau]` per joint) that made them.
#[derive(Debug, Clone)]
pub(crate) struct Nominal {
    pub params: SimArmParams,
    pub joints: [JointParams; N_JOINTS],
    pub jitter: [[f64; 4]; N_JOINTS],
}

/// Applies one joint's per-robot jitter factors.
pub(crate) fn apply_jitter(j: &mut JointParams, f: &[f64; 4]) {
    j.drive_gain *= f[0];
    j.static_friction_kpa *= f[1];
    j.sliding_friction_kpa *= f[1];
    j.gravity_kpa *= f[2];
    j.pressure_tau_s *= f[3];
}

/// `pixel' = c + M·(pixel − c) + t`: the camera changes, composed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ImageMap {
    m: [[f64; 2]; 2],
    t: [f64; 2],
}

impl ImageMap {
    const IDENTITY: ImageMap = ImageMap { m: [[1.0, 0.0], [0.0, 1.0]], t: [0.0, 0.0] };

    /// This map followed by a roll `phi` (rad) and a shift.
    fn then(self, phi: f64, shift: [f64; 2]) -> ImageMap {
        let (s, c) = phi.sin_cos();
        let r = [[c, -s], [s, c]];
        let mul = |a: [f64; 2]| [r[0][0] * a[0] + r[0][1] * a[1], r[1][0] * a[0] + r[1][1] * a[1]];
        let (c0, c1) = (mul([self.m[0][0], self.m[1][0]]), mul([self.m[0][1], self.m[1][1]]));
        let t = mul(self.t);
        ImageMap { m: [[c0[0], c1[0]], [c0[1], c1[1]]], t: [t[0] + shift[0], t[1] + shift[1]] }
    }

    pub fn apply(&self, p: Pixel, camera: &CameraParams) -> Pixel {
        let (dx, dy) = (p.x - camera.cx_px, p.y - camera.cy_px);
        Pixel::new(
            camera.cx_px + self.m[0][0] * dx + self.m[0][1] * dy + self.t[0],
            camera.cy_px + self.m[1][0] * dx + self.m[1][1] * dy + self.t[1],
        )
    }
}

/// What a list of changes makes of the nominal arm.
#[derive(Debug, Clone)]
pub(crate) struct Effective {
    pub params: SimArmParams,
    pub joints: [JointParams; N_JOINTS],
    /// Per joint, `k_i·m'·g·s_i` summed over the loads, in kPa per m of `∂h_y/∂θ_i`
    /// (`None`: no load).
    pub load: Option<[f64; N_JOINTS]>,
    /// Tool offset, in m.
    pub tool_m: f64,
    /// The camera changes (`None`: none).
    pub image: Option<ImageMap>,
}

/// Checks `changes` against `nominal` and computes the arm they make.
pub(crate) fn effective(
    nominal: &Nominal,
    changes: &[(Change, f64)],
) -> Result<Effective, PerturbError> {
    let mut arm: Option<&SimArmParams> = None;
    for (index, (change, amount)) in changes.iter().enumerate() {
        change.validate()?;
        let a = *amount;
        if !(a.is_finite() && (0.0..=1.0).contains(&a)) {
            return Err(PerturbError::Amount { index, label: change.label(), value: a });
        }
        if !change.is_rampable() && a != 0.0 && a != 1.0 {
            return Err(PerturbError::NotRampable { index, label: change.label(), value: a });
        }
        if let Change::Arm { file, sim } = change {
            let Some(sim) = sim else {
                return Err(PerturbError::Unresolved(file.clone().unwrap_or_default()));
            };
            let this = &nominal.params;
            if sim.substeps_per_tick != this.substeps_per_tick {
                return Err(PerturbError::ArmMismatch {
                    key: "substeps_per_tick",
                    this: f64::from(this.substeps_per_tick),
                    other: f64::from(sim.substeps_per_tick),
                });
            }
            if sim.sensor.rate_hz != this.sensor.rate_hz {
                return Err(PerturbError::ArmMismatch {
                    key: "sensor.rate_hz",
                    this: this.sensor.rate_hz,
                    other: sim.sensor.rate_hz,
                });
            }
            if a == 1.0 {
                if arm.is_some() {
                    return Err(PerturbError::TwoArms { index });
                }
                arm = Some(sim);
            }
        }
    }

    let (params, mut joints) = match arm {
        None => (nominal.params.clone(), nominal.joints),
        Some(other) => {
            let mut params = other.clone();
            params.substeps_per_tick = nominal.params.substeps_per_tick;
            params.sensor = nominal.params.sensor;
            params.param_jitter = nominal.params.param_jitter;
            let mut joints = other.joints;
            for (j, f) in joints.iter_mut().zip(&nominal.jitter) {
                apply_jitter(j, f);
            }
            (params, joints)
        }
    };
    let mut loads = Vec::new();
    let mut tool_m = 0.0;
    let mut image: Option<ImageMap> = None;
    for (change, amount) in changes {
        let a = *amount;
        if a == 0.0 {
            continue;
        }
        match change {
            Change::Load { mass_kg, upper_arm_kg, forearm_kg } => {
                loads.push((a * mass_kg, *upper_arm_kg, *forearm_kg));
            }
            Change::Tool { offset_cm } => {
                tool_m += a * offset_cm / 100.0;
                if params.geometry.forearm_m + tool_m <= 0.0 {
                    return Err(PerturbError::BallBehindElbow {
                        offset_cm: *offset_cm,
                        amount: a,
                        forearm_m: params.geometry.forearm_m,
                    });
                }
            }
            Change::Camera { shift_px, roll_deg } => {
                let map = image.unwrap_or(ImageMap::IDENTITY);
                image = Some(map.then((a * roll_deg).to_radians(), shift_px.map(|s| a * s)));
            }
            Change::Joint { joint, friction, lag } => {
                let j = &mut joints[joint - 1];
                let (ff, lf) = (1.0 + a * (friction - 1.0), 1.0 + a * (lag - 1.0));
                j.static_friction_kpa *= ff;
                j.sliding_friction_kpa *= ff;
                j.pressure_tau_s *= lf;
                j.dead_time_s *= lf;
            }
            Change::Drift { bias_kpa, friction_log_sigma, seed } => {
                let mut r = rng(derive_seed(*seed, "perturb.drift", 0));
                for j in &mut joints {
                    let b: f64 = r.sample(StandardNormal);
                    let f: f64 = r.sample(StandardNormal);
                    j.bias_kpa += a * bias_kpa * b;
                    let factor = (a * friction_log_sigma * f).exp();
                    j.static_friction_kpa *= factor;
                    j.sliding_friction_kpa *= factor;
                }
            }
            // the swap is the base above
            Change::Arm { .. } => {}
        }
    }
    let load = (!loads.is_empty()).then(|| load_coefficients(&params, &joints, &loads));
    Ok(Effective { params, joints, load, tool_m, image })
}

/// `k_i·m·g·s_i` per joint summed over `loads` (`(m, m_u, m_f)`), in kPa per m.
fn load_coefficients(
    params: &SimArmParams,
    joints: &[JointParams; N_JOINTS],
    loads: &[(f64, f64, f64)],
) -> [f64; N_JOINTS] {
    let g = &params.geometry;
    let (l1, l2) = (g.upper_arm_m, g.forearm_m);
    let mut out = [0.0; N_JOINTS];
    for (i, c) in out.iter_mut().enumerate() {
        let span = g.angle_at_100_deg[i] - g.angle_at_0_deg[i];
        let sign = if span > 0.0 {
            1.0
        } else if span < 0.0 {
            -1.0
        } else {
            0.0
        };
        for &(m, m_u, m_f) in loads {
            // k·m·g with k = G / (torque of the arm's own masses); g cancels
            let own = if i < 2 { m_u * l1 / 2.0 + m_f * (l1 + l2 / 2.0) } else { m_f * l2 / 2.0 };
            *c += joints[i].gravity_kpa * m / own * sign;
        }
    }
    out
}

/// `∂h_y/∂θ_i` (m/rad) of the hand at joint angles `[α, β, γ, δ]` (rad), with upper arm `l1`
/// and forearm `l2` (see the module documentation).
pub(crate) fn hand_height_gradient(angles: [f64; N_JOINTS], l1: f64, l2: f64) -> [f64; N_JOINTS] {
    let [a, b, c, d] = angles;
    let (sa, ca) = a.sin_cos();
    let (sb, cb) = b.sin_cos();
    let (sc, cc) = c.sin_cos();
    let (sd, cd) = d.sin_cos();
    let (wy, wz) = (-(l1 + l2 * cd), l2 * sd);
    let inner = wy * cb + wz * cc * sb;
    [
        wz * sc * ca - inner * sa,
        (-wy * sb + wz * cc * cb) * ca,
        wz * (cc * sa - sc * sb * ca),
        l2 * (cd * sc * sa + (sd * cb + cd * cc * sb) * ca),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{ball_position_m, joint_angles_rad};
    use crate::params::ArmGeometry;
    use purkinje_core::Joints;

    #[test]
    fn the_hand_height_gradient_matches_a_finite_difference() {
        let g = ArmGeometry::default();
        for q in [Joints::home(), Joints([10.0, 80.0, 30.0, 90.0]), Joints([95.0, 5.0, 70.0, 20.0])]
        {
            let grad = hand_height_gradient(joint_angles_rad(&g, &q), g.upper_arm_m, g.forearm_m);
            for i in 0..N_JOINTS {
                // 1e-4 % of range in rad
                let span = (g.angle_at_100_deg[i] - g.angle_at_0_deg[i]).to_radians();
                let h = 1e-3;
                let (mut up, mut down) = (q, q);
                up[i] += h;
                down[i] -= h;
                let fd = (ball_position_m(&g, &up)[1] - ball_position_m(&g, &down)[1])
                    / (2.0 * h / 100.0 * span);
                assert!((fd - grad[i]).abs() < 1e-6, "J{}: {fd} vs {}", i + 1, grad[i]);
            }
        }
    }

    fn all_kinds() -> Vec<Change> {
        vec![
            Change::Load { mass_kg: 0.3, upper_arm_kg: 0.5, forearm_kg: 0.4 },
            Change::Tool { offset_cm: 5.0 },
            Change::Camera { shift_px: [10.0, -5.0], roll_deg: 2.0 },
            Change::Joint { joint: 4, friction: 2.0, lag: 1.5 },
            Change::Drift { bias_kpa: 5.0, friction_log_sigma: 0.2, seed: 7 },
            Change::Arm { file: Some("other.toml".into()), sim: None },
            Change::Arm { file: None, sim: Some(Box::default()) },
        ]
    }

    #[test]
    fn labels() {
        let labels: Vec<String> = all_kinds().iter().map(Change::label).collect();
        assert_eq!(
            labels,
            [
                "load 0.3 kg",
                "tool +5 cm",
                "camera (10, −5) px, 2°",
                "J4 friction ×2, lag ×1.5",
                "drift 5 kPa, friction σ 0.2",
                "arm other.toml",
                "arm swap",
            ]
        );
        assert_eq!(Change::Tool { offset_cm: -2.5 }.label(), "tool −2.5 cm");
        assert_eq!(Change::Joint { joint: 1, friction: 1.0, lag: 3.0 }.label(), "J1 lag ×3");
    }

    #[test]
    fn every_kind_round_trips_through_toml() {
        #[derive(Debug, PartialEq, Serialize, Deserialize)]
        struct Wrapper {
            change: Change,
        }
        for change in all_kinds() {
            let w = Wrapper { change };
            let text = toml::to_string(&w).unwrap();
            let back: Wrapper = toml::from_str(&text).unwrap_or_else(|e| panic!("{text}\n{e}"));
            assert_eq!(back, w, "{text}");
        }
        // the documented short forms and defaults
        let w: Wrapper = toml::from_str("change = { kind = \"load\", mass_kg = 0.3 }").unwrap();
        assert_eq!(w.change, Change::Load { mass_kg: 0.3, upper_arm_kg: 0.5, forearm_kg: 0.4 });
        let w: Wrapper =
            toml::from_str("change = { kind = \"joint\", joint = 4, lag = 2.0 }").unwrap();
        assert_eq!(w.change, Change::Joint { joint: 4, friction: 1.0, lag: 2.0 });
        let err = toml::from_str::<Wrapper>("change = { kind = \"tool\", offset = 1.0 }")
            .unwrap_err()
            .to_string();
        assert!(err.contains("offset"), "{err}");
        let err =
            toml::from_str::<Wrapper>("change = { kind = \"wind\" }").unwrap_err().to_string();
        assert!(err.contains("wind"), "{err}");
    }

    fn key_of(change: Change) -> &'static str {
        match change.validate() {
            Err(PerturbError::OutOfRange { key, .. }) => key,
            other => panic!("{change:?}: {other:?}"),
        }
    }

    #[test]
    fn each_rule_names_its_key() {
        let load = |m, u, f| Change::Load { mass_kg: m, upper_arm_kg: u, forearm_kg: f };
        assert_eq!(key_of(load(0.0, 0.5, 0.4)), "mass_kg");
        assert_eq!(key_of(load(2.5, 0.5, 0.4)), "mass_kg");
        assert_eq!(key_of(load(f64::NAN, 0.5, 0.4)), "mass_kg");
        assert_eq!(key_of(load(0.3, 0.0, 0.4)), "upper_arm_kg");
        assert_eq!(key_of(load(0.3, 0.5, -1.0)), "forearm_kg");
        assert_eq!(key_of(Change::Tool { offset_cm: 16.0 }), "offset_cm");
        assert_eq!(key_of(Change::Tool { offset_cm: -10.5 }), "offset_cm");
        let cam = |dx, dy, r| Change::Camera { shift_px: [dx, dy], roll_deg: r };
        assert_eq!(key_of(cam(201.0, 0.0, 0.0)), "shift_px[0]");
        assert_eq!(key_of(cam(0.0, -201.0, 0.0)), "shift_px[1]");
        assert_eq!(key_of(cam(0.0, 0.0, 31.0)), "roll_deg");
        let joint = |j, f, l| Change::Joint { joint: j, friction: f, lag: l };
        assert_eq!(key_of(joint(0, 1.0, 1.0)), "joint");
        assert_eq!(key_of(joint(5, 1.0, 1.0)), "joint");
        assert_eq!(key_of(joint(1, 0.2, 1.0)), "friction");
        assert_eq!(key_of(joint(1, 1.0, 4.5)), "lag");
        let drift = |b, s| Change::Drift { bias_kpa: b, friction_log_sigma: s, seed: 0 };
        assert_eq!(key_of(drift(-1.0, 0.0)), "bias_kpa");
        assert_eq!(key_of(drift(1.0, 1.5)), "friction_log_sigma");
        let msg = load(3.0, 0.5, 0.4).validate().unwrap_err().to_string();
        assert_eq!(msg, "mass_kg must be within (0, 2] kg, got 3");
        assert!(matches!(
            Change::Arm { file: None, sim: None }.validate(),
            Err(PerturbError::ArmMissing)
        ));
        let mut bad = SimArmParams::default();
        bad.geometry.forearm_m = 0.0;
        let err = Change::Arm { file: None, sim: Some(Box::new(bad)) }.validate().unwrap_err();
        assert!(err.to_string().contains("sim.geometry.forearm_m"), "{err}");
        for change in all_kinds() {
            change.validate().unwrap();
        }
    }

    #[test]
    fn resolve_reads_the_file_relative_to_the_base_dir() {
        let dir = std::env::temp_dir().join(format!("purkinje-perturb-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut other = ArmFile::default_arm();
        other.arm.geometry.forearm_m = 0.25;
        other.write(&dir.join("other.toml")).unwrap();
        let mut change = Change::Arm { file: Some("other.toml".into()), sim: None };
        change.resolve(&dir).unwrap();
        assert_eq!(change, Change::Arm { file: None, sim: Some(Box::new(other.arm)) });
        let mut missing = Change::Arm { file: Some("missing.toml".into()), sim: None };
        let err = missing.resolve(&dir).unwrap_err().to_string();
        assert!(err.contains("missing.toml"), "{err}");
        let mut load = Change::Tool { offset_cm: 1.0 };
        load.resolve(&dir).unwrap();
        assert_eq!(load, Change::Tool { offset_cm: 1.0 });
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn camera_maps_compose_and_rotate_about_the_principal_point() {
        let cam = CameraParams::default();
        let map = ImageMap::IDENTITY.then(90f64.to_radians(), [0.0, 0.0]);
        let p = map.apply(Pixel::new(cam.cx_px + 10.0, cam.cy_px), &cam);
        assert!((p.x - cam.cx_px).abs() < 1e-9 && (p.y - (cam.cy_px + 10.0)).abs() < 1e-9);
        // roll then shift, then another roll: c + R2·(R1·d + s1) + s2
        let two = ImageMap::IDENTITY.then(0.3, [5.0, -2.0]).then(-0.1, [1.0, 1.0]);
        let d = [7.0, 3.0];
        let r = |phi: f64, v: [f64; 2]| {
            [phi.cos() * v[0] - phi.sin() * v[1], phi.sin() * v[0] + phi.cos() * v[1]]
        };
        let inner = r(0.3, d);
        let want = r(-0.1, [inner[0] + 5.0, inner[1] - 2.0]);
        let got = two.apply(Pixel::new(cam.cx_px + d[0], cam.cy_px + d[1]), &cam);
        assert!((got.x - cam.cx_px - want[0] - 1.0).abs() < 1e-9);
        assert!((got.y - cam.cy_px - want[1] - 1.0).abs() < 1e-9);
    }
}
