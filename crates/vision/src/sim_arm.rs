//! The simulated arm as a [`BallSource`]: [`CameraRobot<SimArm>`] runs the arm with the
//! synthetic camera in the loop.

use purkinje_arm::{CameraParams, SimArm};

use crate::camera_robot::{BallSource, CameraRobot};
use crate::depth::DepthConfig;
use crate::error::ConfigError;
use crate::synth::{BallView, SceneConfig};
use crate::tracker::TrackerConfig;

impl BallSource for SimArm {
    /// The arm's noise-free projection of the ball (rendered even when its centre is just
    /// outside the image: the visible part may still be tracked).
    fn ball_view(&self) -> Option<BallView> {
        let v = SimArm::ball_view(self);
        (v.depth_mm.is_finite() && v.depth_mm > 0.0).then_some(BallView {
            pixel: v.pixel,
            radius_px: v.radius_px,
            depth_mm: v.depth_mm,
        })
    }
}

/// The default scene with the arm camera's image size and focal length.
pub fn scene_for_camera(camera: &CameraParams) -> SceneConfig {
    SceneConfig {
        width: camera.width_px,
        height: camera.height_px,
        focal_px: camera.focal_px,
        ..SceneConfig::default()
    }
}

impl CameraRobot<SimArm> {
    /// The simulated arm observed through the synthetic camera with the thesis's tracker and
    /// depth reading; the scene matches the arm's camera, `seed` draws the room and the noise.
    pub fn sim(arm: SimArm, seed: u64) -> Result<Self, ConfigError> {
        let scene = scene_for_camera(&arm.params().camera);
        CameraRobot::new(arm, scene, &TrackerConfig::default(), &DepthConfig::default(), seed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use purkinje_core::{Joints, Robot};

    /// With the camera in the loop, the tracked pixel follows the arm's true projection.
    #[test]
    fn camera_in_the_loop_follows_the_arm() {
        let mut robot = CameraRobot::sim(SimArm::default_with_seed(3), 4).unwrap();
        let mut seen = 0;
        let commands =
            [Joints::home(), Joints([30.0, 60.0, 40.0, 70.0]), Joints([70.0, 40.0, 60.0, 30.0])];
        for command in commands {
            for _ in 0..20 {
                let obs = robot.step(command).unwrap();
                let truth = robot.last_view().unwrap();
                let inside = truth.pixel.x > truth.radius_px
                    && truth.pixel.y > truth.radius_px
                    && truth.pixel.x < 640.0 - truth.radius_px
                    && truth.pixel.y < 480.0 - truth.radius_px;
                if let (Some(p), true) = (obs.pixel, inside) {
                    assert!(p.distance(&truth.pixel) < 3.0, "{p:?} vs {truth:?}");
                    seen += 1;
                }
            }
        }
        assert!(seen >= 50, "seen in {seen} of 60 ticks");
        assert_eq!(robot.tick(), 60);
    }
}
