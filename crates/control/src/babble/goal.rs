//! Goal babbling (Rolf, Steil & Gienger 2010, "Goal babbling permits direct learning of
//! inverse kinematics", IEEE TAMD 2(3)): the babbler tries to reach goals in pixel space with
//! its current inverse estimate, adds exploratory noise, and learns from what it reached.
//!
//! **Inverse estimate** `g: x → q` (pixel → command in %), a local-linear map on a fixed
//! `K × K` grid of prototypes `c_k` over the goal box. With the pixel normalised to the box,
//! `u = ((x − x_min)/(x_max − x_min), (y − y_min)/(y_max − y_min))`, the prototype spacing
//! `σ = 1/(K − 1)` and `z_k(u) = (u − c_k)/σ`,
//!
//! ```text
//! b_k(u) = exp(−‖z_k(u)‖² / 2),   φ_k(u) = b_k(u) / Σ_j b_j(u),
//! g(u)   = Σ_k φ_k(u) · (o_k + M_k z_k(u))          (o_k ∈ R⁴, M_k ∈ R⁴ˣ²)
//! ```
//!
//! Every `o_k` starts at the home posture (50 %) and every `M_k` at zero, so at first every
//! goal is answered with home.
//!
//! **Goals** move along straight paths: a path of `L = goal_path_samples` samples from the
//! previous goal `x*_s` to a new goal point `x*_e` drawn uniformly in the goal box has goals
//! `x*_i = x*_s + (i/L)(x*_e − x*_s)`, `i = 1 … L`.
//!
//! **Exploration**: the command is `q = clamp(g(u*) + E(u*), min_pct, max_pct)` with the
//! slowly varying random linear perturbation `E(u*) = e₀ + A (2u* − 1)` (`e₀ ∈ R⁴`,
//! `A ∈ R⁴ˣ²`). Every entry `a` of `e₀` and `A` follows, once per sample,
//! `a ← √(1 − d) a + √d σ_E ξ` with `ξ ~ N(0, 1)`, `σ_E = goal_noise_pct` and
//! `d = goal_noise_drift`: a random walk whose stationary standard deviation is `σ_E` and
//! which renews the fraction `d` of its variance per sample (`d = 1`: independent Gaussian
//! noise per sample).
//!
//! **Weights**: with the reached pixel `x^t`, the previous seen sample's pixel `x^{t−1}`,
//! their goals `x*^t`, `x*^{t−1}` and commands `q^t`, `q^{t−1}`,
//!
//! ```text
//! w_dir = ½ (1 + cos ∠(x*^t − x*^{t−1}, x^t − x^{t−1}))
//! r     = ‖x^t − x^{t−1}‖ / ‖q^t − q^{t−1}‖          (px per %)
//! w_eff = r / (r + r̄)                (r̄: the mean of r over the moves so far, this one too)
//! w     = w_dir · w_eff
//! ```
//!
//! so samples that moved the hand the intended way, and far for little joint movement, count
//! most (the paper's efficiency `r`, divided by its running scale so that `w ∈ [0, 1]`).
//!
//! **Learning**, one normalised gradient step on `½ w ‖q^t − g(u^t)‖²` at the *reached*
//! pixel `u^t`: with `e = q^t − g(u^t)` and `η = goal_learning_rate`,
//!
//! ```text
//! o_k += α φ_k e,   M_k += α φ_k e z_kᵀ,   α = η w / Σ_j φ_j² (1 + ‖z_j‖²),
//! ```
//!
//! which moves `g(u^t)` exactly `η w e` towards the command that reached it.
//!
//! **Home**: the first sample and one after every `goal_home_every` paths command the home
//! posture itself (no noise); it is learned with `w = 1` (the anchor `g(x_home) = q_home`),
//! and the next path starts from the home pixel it reached.
//!
//! Every sample is held and read as Algorithm 1 (`hold_and_read`, home and rest every
//! `rest_every` samples), so `points` samples take the robot time of as many uniform ones.

use rand::RngExt as _;

use purkinje_core::seed::ChaCha8Rng;
use purkinje_core::{Joints, N_JOINTS, Pixel, Robot, RobotError};

use super::config::BabbleConfig;
use super::{hold_sample, rest_if_due};
use crate::dataset::Sample;

/// A standard normal variate (Box–Muller, one of the pair).
fn normal(r: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - r.random::<f64>(); // (0, 1]
    let u2: f64 = r.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The goal box: pixels ↔ the unit square.
#[derive(Debug, Clone, Copy)]
struct GoalBox {
    min: [f64; 2],
    size: [f64; 2],
}

impl GoalBox {
    fn of(config: &BabbleConfig) -> Self {
        Self {
            min: [config.goal_min_x_px, config.goal_min_y_px],
            size: [
                config.goal_max_x_px - config.goal_min_x_px,
                config.goal_max_y_px - config.goal_min_y_px,
            ],
        }
    }

    fn unit(&self, p: Pixel) -> [f64; 2] {
        [(p.x - self.min[0]) / self.size[0], (p.y - self.min[1]) / self.size[1]]
    }

    fn pixel(&self, u: [f64; 2]) -> Pixel {
        Pixel::new(self.min[0] + u[0] * self.size[0], self.min[1] + u[1] * self.size[1])
    }
}

/// The inverse estimate `g`: a local-linear map on a grid of prototypes (module docs).
#[derive(Debug, Clone)]
pub(crate) struct InverseEstimate {
    centres: Vec<[f64; 2]>,
    sigma: f64,
    offsets: Vec<[f64; N_JOINTS]>,
    slopes: Vec<[[f64; 2]; N_JOINTS]>,
}

impl InverseEstimate {
    /// `grid × grid` prototypes over the unit square (`grid >= 2`), every one answering home.
    pub(crate) fn new(grid: usize) -> Self {
        let grid = grid.max(2);
        let sigma = 1.0 / (grid - 1) as f64;
        let centres: Vec<[f64; 2]> = (0..grid * grid)
            .map(|k| [(k % grid) as f64 * sigma, (k / grid) as f64 * sigma])
            .collect();
        let n = centres.len();
        Self {
            centres,
            sigma,
            offsets: vec![Joints::home().0; n],
            slopes: vec![[[0.0; 2]; N_JOINTS]; n],
        }
    }

    /// The normalised activations `φ_k(u)` and offsets `z_k(u)` (the exponentials are taken
    /// relative to the largest, so a pixel far outside the box still gets finite weights).
    fn features(&self, u: [f64; 2]) -> (Vec<f64>, Vec<[f64; 2]>) {
        let z: Vec<[f64; 2]> = self
            .centres
            .iter()
            .map(|c| [(u[0] - c[0]) / self.sigma, (u[1] - c[1]) / self.sigma])
            .collect();
        let log_b: Vec<f64> = z.iter().map(|z| -0.5 * (z[0] * z[0] + z[1] * z[1])).collect();
        let top = log_b.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let b: Vec<f64> = log_b.iter().map(|l| (l - top).exp()).collect();
        let sum: f64 = b.iter().sum();
        (b.iter().map(|v| v / sum).collect(), z)
    }

    /// `g(u)` in %, unclamped.
    pub(crate) fn predict(&self, u: [f64; 2]) -> Joints {
        let (phi, z) = self.features(u);
        let mut q = [0.0; N_JOINTS];
        for (k, p) in phi.iter().enumerate() {
            for (j, qj) in q.iter_mut().enumerate() {
                let m = self.slopes[k][j];
                *qj += p * (self.offsets[k][j] + m[0] * z[k][0] + m[1] * z[k][1]);
            }
        }
        Joints(q)
    }

    /// One normalised gradient step moving `g(u)` by `rate · (target − g(u))`.
    pub(crate) fn learn(&mut self, u: [f64; 2], target: Joints, rate: f64) {
        let (phi, z) = self.features(u);
        let g = self.predict(u);
        let norm: f64 =
            phi.iter().zip(&z).map(|(p, z)| p * p * (1.0 + z[0] * z[0] + z[1] * z[1])).sum();
        if !(norm > 0.0 && rate > 0.0) {
            return;
        }
        let alpha = rate / norm;
        for (k, p) in phi.iter().enumerate() {
            for j in 0..N_JOINTS {
                let step = alpha * p * (target[j] - g[j]);
                self.offsets[k][j] += step;
                self.slopes[k][j][0] += step * z[k][0];
                self.slopes[k][j][1] += step * z[k][1];
            }
        }
    }
}

/// The exploratory perturbation `E(u*) = e₀ + A (2u* − 1)`, entries random walks.
#[derive(Debug, Clone)]
struct Perturbation {
    offset: [f64; N_JOINTS],
    slope: [[f64; 2]; N_JOINTS],
}

impl Perturbation {
    /// Entries drawn from their stationary law `N(0, σ²)`.
    fn new(r: &mut ChaCha8Rng, sigma: f64) -> Self {
        let mut e = Self { offset: [0.0; N_JOINTS], slope: [[0.0; 2]; N_JOINTS] };
        e.drift(r, sigma, 1.0);
        e
    }

    /// `a ← √(1 − d) a + √d σ ξ` for every entry.
    fn drift(&mut self, r: &mut ChaCha8Rng, sigma: f64, d: f64) {
        let (keep, renew) = ((1.0 - d).max(0.0).sqrt(), d.sqrt() * sigma);
        for j in 0..N_JOINTS {
            self.offset[j] = keep * self.offset[j] + renew * normal(r);
            for s in &mut self.slope[j] {
                *s = keep * *s + renew * normal(r);
            }
        }
    }

    fn at(&self, u: [f64; 2]) -> [f64; N_JOINTS] {
        let (a, b) = (2.0 * u[0] - 1.0, 2.0 * u[1] - 1.0);
        std::array::from_fn(|j| self.offset[j] + self.slope[j][0] * a + self.slope[j][1] * b)
    }
}

/// The last seen sample: its pixel, goal and command.
#[derive(Debug, Clone, Copy)]
struct Seen {
    pixel: Pixel,
    goal: Pixel,
    command: Joints,
}

/// The weight `w_dir · w_eff` of a move from `prev` to (`pixel`, `goal`, `command`);
/// `ratios` is the running sum and count of `r` (module docs). `None` when the move is too
/// small to say anything (no joint or no hand movement).
fn weight(
    prev: &Seen,
    pixel: Pixel,
    goal: Pixel,
    command: Joints,
    ratios: &mut (f64, u64),
) -> Option<f64> {
    let (dx, dy) = (pixel.x - prev.pixel.x, pixel.y - prev.pixel.y);
    let (gx, gy) = (goal.x - prev.goal.x, goal.y - prev.goal.y);
    let moved = dx.hypot(dy);
    let intended = gx.hypot(gy);
    let dq = command.0.iter().zip(prev.command.0.iter()).map(|(a, b)| (a - b).powi(2)).sum::<f64>();
    let dq = dq.sqrt();
    if !(moved > 1e-9 && intended > 1e-9 && dq > 1e-9) {
        return None;
    }
    let cos = (dx * gx + dy * gy) / (moved * intended);
    let w_dir = 0.5 * (1.0 + cos);
    let ratio = moved / dq;
    ratios.0 += ratio;
    ratios.1 += 1;
    let mean = ratios.0 / ratios.1 as f64;
    Some(w_dir * ratio / (ratio + mean))
}

/// Goal babbling (module docs): `config.points` samples, each held and read as Algorithm 1.
pub(crate) fn goal<R: Robot + ?Sized>(
    robot: &mut R,
    config: &BabbleConfig,
    r: &mut ChaCha8Rng,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Vec<Sample>, RobotError> {
    let (total, timing) = (config.points, config.timing);
    let (lo, hi) = (config.min_pct, config.max_pct);
    let goals = GoalBox::of(config);
    let mut g = InverseEstimate::new(config.goal_rbf_grid);
    let mut noise = Perturbation::new(r, config.goal_noise_pct);
    let path_len = config.goal_path_samples.max(1);
    let home_every = config.goal_home_every.max(1);

    let mut samples = Vec::with_capacity(total);
    // the box centre until the home pixel has been seen
    let mut home_pixel = goals.pixel([0.5, 0.5]);
    let mut last: Option<Seen> = None;
    let mut ratios = (0.0, 0u64);
    // the path being followed: start, end, samples taken; `None`: go home next
    let mut path: Option<(Pixel, Pixel, usize)> = None;
    let mut paths_since_home = 0usize;
    for i in 0..total {
        rest_if_due(robot, &timing, i)?;
        let (command, goal, is_home) = match path {
            None => (Joints::home(), home_pixel, true),
            Some((from, to, done)) => {
                let s = (done + 1) as f64 / path_len as f64;
                let goal = Pixel::new(from.x + s * (to.x - from.x), from.y + s * (to.y - from.y));
                let u = goals.unit(goal);
                let q = g.predict(u);
                let e = noise.at(u);
                noise.drift(r, config.goal_noise_pct, config.goal_noise_drift);
                (Joints(std::array::from_fn(|j| (q[j] + e[j]).clamp(lo, hi))), goal, false)
            }
        };
        let command = command.clamped_command();
        let (sample, seen) = hold_sample(robot, command, &timing)?;
        let seen = seen.and_then(|o| o.pixel);
        samples.push(sample);

        if let Some(pixel) = seen {
            let w = if is_home {
                home_pixel = pixel;
                Some(1.0)
            } else {
                last.as_ref().and_then(|prev| weight(prev, pixel, goal, command, &mut ratios))
            };
            if let Some(w) = w {
                g.learn(goals.unit(pixel), command, config.goal_learning_rate * w);
            }
            last = Some(Seen { pixel, goal, command });
        }

        // the next goal
        path = match path {
            None => {
                paths_since_home = 0;
                Some((home_pixel, goals.pixel([r.random::<f64>(), r.random::<f64>()]), 0))
            }
            Some((from, to, done)) if done + 1 < path_len => Some((from, to, done + 1)),
            Some((_, to, _)) => {
                paths_since_home += 1;
                (paths_since_home < home_every)
                    .then(|| (to, goals.pixel([r.random::<f64>(), r.random::<f64>()]), 0))
            }
        };
        progress(i + 1, total);
    }
    Ok(samples)
}

#[cfg(test)]
mod tests {
    use super::*;
    use purkinje_core::seed::rng;

    #[test]
    fn a_fresh_estimate_answers_home_everywhere() {
        let g = InverseEstimate::new(5);
        for u in [[0.0, 0.0], [0.3, 0.7], [1.0, 1.0], [-40.0, 90.0]] {
            assert!(g.predict(u).max_abs_diff(&Joints::home()) < 1e-9, "{u:?}");
        }
    }

    #[test]
    fn a_learning_step_moves_the_estimate_by_the_rate_times_the_error() {
        let mut g = InverseEstimate::new(4);
        let target = Joints([20.0, 80.0, 50.0, 35.0]);
        let u = [0.37, 0.81];
        g.learn(u, target, 0.25);
        let q = g.predict(u);
        for j in 0..N_JOINTS {
            let expected = 50.0 + 0.25 * (target[j] - 50.0);
            assert!((q[j] - expected).abs() < 1e-9, "J{}: {} vs {expected}", j + 1, q[j]);
        }
        // a full step fits the sample, and the estimate stays finite far outside the box
        g.learn(u, target, 1.0);
        assert!(g.predict(u).max_abs_diff(&target) < 1e-9);
        g.learn([50.0, -80.0], target, 1.0);
        assert!(g.predict([50.0, -80.0]).is_finite() && g.predict(u).is_finite());
    }

    #[test]
    fn the_perturbation_keeps_its_spread() {
        let mut r = rng(3);
        let mut e = Perturbation::new(&mut r, 4.0);
        let mut sq = 0.0;
        let n = 4000;
        for _ in 0..n {
            e.drift(&mut r, 4.0, 0.2);
            sq += e.offset[0].powi(2);
        }
        let std = (sq / n as f64).sqrt();
        assert!((std - 4.0).abs() < 0.8, "{std}");
    }

    #[test]
    fn weights_favour_moves_in_the_intended_direction() {
        let prev = Seen {
            pixel: Pixel::new(0.0, 0.0),
            goal: Pixel::new(0.0, 0.0),
            command: Joints::home(),
        };
        let q = Joints([60.0, 50.0, 50.0, 50.0]);
        let mut ratios = (0.0, 0);
        let along = weight(&prev, Pixel::new(10.0, 0.0), Pixel::new(5.0, 0.0), q, &mut ratios);
        let against = weight(&prev, Pixel::new(-10.0, 0.0), Pixel::new(5.0, 0.0), q, &mut ratios);
        let (along, against) = (along.unwrap(), against.unwrap());
        // the first move sets the scale: w_eff = ½
        assert!((along - 0.5).abs() < 1e-12, "{along}");
        assert!(against.abs() < 1e-12, "{against}");
        assert!(
            weight(&prev, Pixel::new(3.0, 0.0), Pixel::new(5.0, 0.0), Joints::home(), &mut ratios)
                .is_none()
        );
    }

    // ---- on the default simulated arm ----

    use crate::babble::{BabbleConfig, BabbleConfigError, BabbleMode, babble};
    use crate::dataset::Dataset;
    use crate::workspace::Extent;
    use purkinje_arm::SimArm;
    use std::collections::BTreeSet;

    fn goal_config(points: usize) -> BabbleConfig {
        BabbleConfig { mode: BabbleMode::Goal, points, ..BabbleConfig::default() }
    }

    fn on_sim(config: &BabbleConfig, seed: u64) -> (Dataset, u64) {
        let mut arm = SimArm::default_with_seed(1);
        let ds = babble(&mut arm, config, seed, &mut |_, _| {}).unwrap();
        (ds, arm.tick())
    }

    /// The cells of an `n × n` grid over `extent` that hold a pixel of `ds`.
    fn cells(ds: &Dataset, extent: &Extent, n: usize) -> BTreeSet<(usize, usize)> {
        let cell = |v: f64, lo: f64, w: f64| ((v - lo) / w * n as f64).floor().min(n as f64 - 1.0);
        ds.valid_pixels()
            .iter()
            .filter(|p| {
                (extent.min_x_px..=extent.max_x_px).contains(&p.x)
                    && (extent.min_y_px..=extent.max_y_px).contains(&p.y)
            })
            .map(|p| {
                let cx = cell(p.x, extent.min_x_px, extent.width_px);
                let cy = cell(p.y, extent.min_y_px, extent.height_px);
                (cx as usize, cy as usize)
            })
            .collect()
    }

    #[test]
    fn same_seed_same_goal_dataset() {
        let config = goal_config(120);
        let (a, _) = on_sim(&config, 4);
        let (b, _) = on_sim(&config, 4);
        let (c, _) = on_sim(&config, 5);
        assert_eq!(a, b);
        assert_eq!(a.provenance.as_ref().unwrap().config.mode, BabbleMode::Goal);
        assert_ne!(a.samples, c.samples);
    }

    #[test]
    fn goal_commands_stay_in_range_with_algorithm_1_timing() {
        // a narrow range and large noise, so that the clamping is exercised
        let config =
            BabbleConfig { min_pct: 20.0, max_pct: 80.0, goal_noise_pct: 40.0, ..goal_config(120) };
        let (ds, ticks) = on_sim(&config, 2);
        assert_eq!(ds.len(), 120);
        // 120 holds of 60 ticks, rests before samples 50 and 100: uniform babbling's time
        assert_eq!(ticks, 120 * 60 + 2 * 150);
        let mut at_limit = 0;
        for s in &ds.samples {
            for &v in &s.commanded.0 {
                assert!((20.0..=80.0).contains(&v), "{v}");
                at_limit += usize::from(v == 20.0 || v == 80.0);
            }
        }
        assert!(at_limit > 0, "the clamp was never needed");
        // the first sample is home, the anchor
        assert_eq!(ds.samples[0].commanded, Joints::home());
        // home again after every 5 paths of 10 samples: samples 0, 51, 102
        for i in [51, 102] {
            assert_eq!(ds.samples[i].commanded, Joints::home(), "sample {i}");
        }
    }

    /// Over 8 × 8 cells of the box that 500 uniform samples reach on the default arm, goal
    /// babbling with as many samples (so as much robot time) reaches at least 3/4 of the cells
    /// uniform babbling reaches (measured 0.91–0.98 over seeds 1–3). Without noise the
    /// babbler never leaves home (nothing moves, so nothing is learned): one or two cells.
    #[test]
    fn goal_babbling_covers_the_workspace_uniform_babbling_reaches() {
        let (uniform, _) = on_sim(&BabbleConfig { points: 500, ..BabbleConfig::default() }, 1);
        let extent = Extent::of(uniform.valid_pixels()).unwrap();
        let reached = cells(&uniform, &extent, 8);
        let coverage = |ds: &Dataset| {
            cells(ds, &extent, 8).intersection(&reached).count() as f64 / reached.len() as f64
        };
        for seed in [1, 2] {
            let (goal, _) = on_sim(&goal_config(500), seed);
            let c = coverage(&goal);
            eprintln!("seed {seed}: goal babbling reaches {c:.2} of {} cells", reached.len());
            assert!(c >= 0.75, "seed {seed}: {c:.2} of the cells");
        }
        let (still, _) = on_sim(&BabbleConfig { goal_noise_pct: 0.0, ..goal_config(500) }, 1);
        assert!(still.samples.iter().all(|s| s.commanded.max_abs_diff(&Joints::home()) < 1e-9));
        assert!(coverage(&still) < 0.1, "{}", coverage(&still));
    }

    #[test]
    fn rules_of_the_goal_settings_name_the_key() {
        let d = goal_config(10);
        assert!(d.check().is_ok());
        let cases = [
            ("goal_min_x_px", BabbleConfig { goal_min_x_px: f64::NAN, ..d.clone() }),
            ("goal_max_x_px", BabbleConfig { goal_max_x_px: 100.0, ..d.clone() }),
            ("goal_max_y_px", BabbleConfig { goal_max_y_px: 130.0, ..d.clone() }),
            ("goal_max_y_px", BabbleConfig { goal_max_y_px: f64::INFINITY, ..d.clone() }),
            ("goal_path_samples", BabbleConfig { goal_path_samples: 0, ..d.clone() }),
            ("goal_home_every", BabbleConfig { goal_home_every: 0, ..d.clone() }),
            ("goal_noise_pct", BabbleConfig { goal_noise_pct: -1.0, ..d.clone() }),
            ("goal_noise_pct", BabbleConfig { goal_noise_pct: 91.0, ..d.clone() }),
            ("goal_noise_drift", BabbleConfig { goal_noise_drift: 0.0, ..d.clone() }),
            ("goal_noise_drift", BabbleConfig { goal_noise_drift: 1.5, ..d.clone() }),
            ("goal_learning_rate", BabbleConfig { goal_learning_rate: 0.0, ..d.clone() }),
            ("goal_learning_rate", BabbleConfig { goal_learning_rate: f64::NAN, ..d.clone() }),
            ("goal_rbf_grid", BabbleConfig { goal_rbf_grid: 1, ..d.clone() }),
            ("goal_rbf_grid", BabbleConfig { goal_rbf_grid: 51, ..d.clone() }),
        ];
        for (key, config) in cases {
            let err = config.check().unwrap_err();
            assert!(
                matches!(err, BabbleConfigError::Goal { key: k, .. } if k == key),
                "{key}: {err:?}"
            );
            assert!(err.to_string().starts_with(key), "{err}");
        }
        // the goal rules hold in every mode, and a bad config stops babbling before it starts
        let bad = BabbleConfig { mode: BabbleMode::Uniform, goal_rbf_grid: 0, ..d.clone() };
        assert!(bad.check().is_err());
        let mut arm = SimArm::default_with_seed(1);
        assert!(babble(&mut arm, &bad, 1, &mut |_, _| {}).is_err());
        assert_eq!(arm.tick(), 0);
    }

    #[test]
    fn goal_mode_reads_from_toml_and_the_command_line() {
        let config: BabbleConfig =
            toml::from_str("mode = \"goal\"\npoints = 30\ngoal_noise_pct = 8.0").unwrap();
        assert_eq!(config.mode, BabbleMode::Goal);
        assert_eq!((config.goal_noise_pct, config.goal_path_samples), (8.0, 10));
        assert_eq!("Goal".parse::<BabbleMode>().unwrap(), BabbleMode::Goal);
        assert_eq!(BabbleMode::Goal.to_string(), "goal");
        let err = "goals".parse::<BabbleMode>().unwrap_err().to_string();
        assert!(err.contains("goal"), "{err}");
    }
}
