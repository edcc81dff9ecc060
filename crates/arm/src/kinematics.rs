//! Forward kinematics of the 4-DoF arm and the pinhole camera.
//!
//! With J1 = α (abduction, about z), J2 = β (flexion, about x), J3 = γ (upper-arm rotation,
//! about the upper arm's axis), J4 = δ (elbow flexion), the ball sits at
//!
//! ```text
//! p = shoulder + Rz(α) · Rx(−β) · Ry(γ) · [0, −L1 − L2·cos δ, L2·sin δ]ᵀ
//! ```
//!
//! and projects to `x = cx + f·X/Z`, `y = cy − f·Y/Z` with `Z = distance − p_z` the depth.
//! Two joints (J3, J4) reach the same pixel in several ways: the arm is redundant for a
//! 2-D target.

use purkinje_core::{Joints, N_JOINTS, Pixel};

use crate::params::{ArmGeometry, CameraParams};

/// What the camera would see of the ball, without noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallView {
    /// True (noise-free) projection of the ball centre, in px.
    pub pixel: Pixel,
    /// Apparent radius of the ball, in px.
    pub radius_px: f64,
    /// Distance from the camera to the ball centre along the optical axis, in mm.
    pub depth_mm: f64,
    /// Whether the centre lies inside the image.
    pub in_image: bool,
}

/// Joint angles in radians for joint angles in %.
pub fn joint_angles_rad(geometry: &ArmGeometry, q_pct: &Joints) -> [f64; N_JOINTS] {
    let mut out = [0.0; N_JOINTS];
    for (k, a) in out.iter_mut().enumerate() {
        let lo = geometry.angle_at_0_deg[k];
        let hi = geometry.angle_at_100_deg[k];
        *a = (lo + (hi - lo) * q_pct[k] / 100.0).to_radians();
    }
    out
}

/// Ball centre in the camera's frame (x right, y up, z toward the camera), in m.
pub fn ball_position_m(geometry: &ArmGeometry, q_pct: &Joints) -> [f64; 3] {
    let [a, b, g, d] = joint_angles_rad(geometry, q_pct);
    let (l1, l2) = (geometry.upper_arm_m, geometry.forearm_m);
    // local vector below the shoulder
    let (wy, wz) = (-(l1 + l2 * d.cos()), l2 * d.sin());
    // Ry(γ)
    let (x1, y1, z1) = (wz * g.sin(), wy, wz * g.cos());
    // Rx(−β)
    let (sb, cb) = b.sin_cos();
    let (x2, y2, z2) = (x1, y1 * cb + z1 * sb, -y1 * sb + z1 * cb);
    // Rz(α)
    let (sa, ca) = a.sin_cos();
    let (x3, y3, z3) = (x2 * ca - y2 * sa, x2 * sa + y2 * ca, z2);
    let s = geometry.shoulder_m;
    [s[0] + x3, s[1] + y3, s[2] + z3]
}

/// Projects the ball at joint angles `q_pct` into the camera (noise-free).
pub fn ball_view(geometry: &ArmGeometry, camera: &CameraParams, q_pct: &Joints) -> BallView {
    let p = ball_position_m(geometry, q_pct);
    let depth_m = (camera.distance_m - p[2]).max(0.05);
    let pixel = Pixel::new(
        camera.cx_px + camera.focal_px * p[0] / depth_m,
        camera.cy_px - camera.focal_px * p[1] / depth_m,
    );
    let in_image = in_image(camera, pixel);
    BallView {
        pixel,
        radius_px: camera.focal_px * camera.ball_radius_mm / 1000.0 / depth_m,
        depth_mm: depth_m * 1000.0,
        in_image,
    }
}

/// Whether `pixel` lies inside the camera's image.
pub fn in_image(camera: &CameraParams, pixel: Pixel) -> bool {
    pixel.x >= 0.0
        && pixel.y >= 0.0
        && pixel.x < f64::from(camera.width_px)
        && pixel.y < f64::from(camera.height_px)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hanging_arm_points_down() {
        let g = ArmGeometry {
            angle_at_0_deg: [0.0; 4],
            angle_at_100_deg: [90.0; 4],
            shoulder_m: [0.0; 3],
            ..ArmGeometry::default()
        };
        let p = ball_position_m(&g, &Joints::splat(0.0));
        assert!((p[1] + g.upper_arm_m + g.forearm_m).abs() < 1e-12);
        // full abduction: the arm points to +x
        let p = ball_position_m(&g, &Joints([100.0, 0.0, 0.0, 0.0]));
        assert!((p[0] - g.upper_arm_m - g.forearm_m).abs() < 1e-12);
        // full flexion: the arm points to the camera (+z)
        let p = ball_position_m(&g, &Joints([0.0, 100.0, 0.0, 0.0]));
        assert!((p[2] - g.upper_arm_m - g.forearm_m).abs() < 1e-12);
    }

    #[test]
    fn scale_is_about_0_087_cm_per_px_at_1_5_m() {
        let c = CameraParams::default();
        let cm_per_px = 150.0 / c.focal_px;
        assert!((cm_per_px - 0.087).abs() < 0.001, "{cm_per_px}");
    }
}
