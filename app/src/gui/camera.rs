//! The 3D viewport's camera: an orbit camera (target, yaw, pitch, distance) and the
//! projection of world points onto the viewport rectangle. Pure math, unit-tested.

use glam::{Mat4, Vec3, Vec4};
use serde::{Deserialize, Serialize};

/// An orbit camera around a target point (Y up).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OrbitCamera {
    /// Point looked at, world metres.
    pub target: [f32; 3],
    /// Rotation about +Y, radians (0 looks along -Z from +Z, i.e. at the character's front).
    pub yaw: f32,
    /// Elevation, radians (positive looks down).
    pub pitch: f32,
    /// Distance from the target, metres.
    pub distance: f32,
    /// Vertical field of view, radians.
    pub fov_y: f32,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        Self {
            target: [0.0, 1.0, 0.0],
            yaw: 0.6,
            pitch: 0.25,
            distance: 4.5,
            fov_y: 0.8,
        }
    }
}

impl OrbitCamera {
    /// Camera position in world space.
    #[must_use]
    pub fn eye(&self) -> Vec3 {
        let dir = Vec3::new(
            self.yaw.sin() * self.pitch.cos(),
            self.pitch.sin(),
            self.yaw.cos() * self.pitch.cos(),
        );
        Vec3::from(self.target) + dir * self.distance
    }

    /// Orbits by mouse deltas (radians).
    pub fn orbit(&mut self, d_yaw: f32, d_pitch: f32) {
        self.yaw -= d_yaw;
        self.pitch = (self.pitch + d_pitch).clamp(-1.5, 1.5);
    }

    /// Pans the target in the view plane by a fraction of the distance.
    pub fn pan(&mut self, dx: f32, dy: f32) {
        let forward = (Vec3::from(self.target) - self.eye()).normalize_or(Vec3::NEG_Z);
        let right = forward.cross(Vec3::Y).normalize_or(Vec3::X);
        let up = right.cross(forward);
        let t = Vec3::from(self.target) + (-right * dx + up * dy) * self.distance;
        self.target = t.to_array();
    }

    /// Zooms (factor > 1 moves closer).
    pub fn zoom(&mut self, factor: f32) {
        self.distance = (self.distance / factor).clamp(0.3, 60.0);
    }

    /// The projection for a viewport of `width` x `height` points at (`left`, `top`).
    #[must_use]
    pub fn projection(&self, left: f32, top: f32, width: f32, height: f32) -> Projection {
        let aspect = (width / height.max(1.0)).max(1e-3);
        let view =
            glam::camera::rh::view::look_at_mat4(self.eye(), Vec3::from(self.target), Vec3::Y);
        let proj = glam::camera::rh::proj::opengl::perspective(self.fov_y, aspect, 0.05, 500.0);
        Projection {
            clip_from_world: proj * view,
            left,
            top,
            width,
            height,
        }
    }
}

/// World -> screen mapping of one frame of the viewport.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    /// Perspective times view.
    pub clip_from_world: Mat4,
    /// Viewport left, points.
    pub left: f32,
    /// Viewport top, points.
    pub top: f32,
    /// Viewport width, points.
    pub width: f32,
    /// Viewport height, points.
    pub height: f32,
}

impl Projection {
    /// Distance of a world point in front of the camera (clip w; larger is farther).
    #[must_use]
    pub fn depth(&self, p: Vec3) -> f32 {
        (self.clip_from_world * p.extend(1.0)).w
    }

    /// Points per metre at world point `p` (how thick a bone of a given radius looks
    /// there): the longest of the three axes' 10 cm projected, over 10 cm.
    #[must_use]
    pub fn points_per_metre(&self, p: Vec3) -> f32 {
        let Some(at) = self.project(p) else {
            return 0.0;
        };
        [Vec3::X, Vec3::Y, Vec3::Z]
            .iter()
            .filter_map(|d| self.project(p + *d * 0.1))
            .map(|q| (q[0] - at[0]).hypot(q[1] - at[1]) / 0.1)
            .fold(0.0, f32::max)
    }

    /// Screen position (points) of a world point, or `None` behind the camera.
    #[must_use]
    pub fn project(&self, p: Vec3) -> Option<[f32; 2]> {
        let c: Vec4 = self.clip_from_world * p.extend(1.0);
        if c.w <= 1e-4 {
            return None;
        }
        let ndc = c.truncate() / c.w;
        Some([
            self.left + (ndc.x + 1.0) * 0.5 * self.width,
            self.top + (1.0 - ndc.y) * 0.5 * self.height,
        ])
    }
}

impl Projection {
    /// Where the ray through screen point `p` (points) meets the horizontal plane at
    /// `height`, or `None` when it runs parallel to it or meets it behind the camera.
    #[must_use]
    pub fn on_plane(&self, p: [f32; 2], height: f32) -> Option<Vec3> {
        let ndc_x = (p[0] - self.left) / self.width.max(1e-3) * 2.0 - 1.0;
        let ndc_y = 1.0 - (p[1] - self.top) / self.height.max(1e-3) * 2.0;
        let world_from_clip = self.clip_from_world.inverse();
        let unproject = |z: f32| {
            let w = world_from_clip * Vec4::new(ndc_x, ndc_y, z, 1.0);
            w.truncate() / w.w
        };
        let (near, far) = (unproject(-1.0), unproject(1.0));
        let dir = far - near;
        if dir.y.abs() < 1e-9 {
            return None;
        }
        let t = (height - near.y) / dir.y;
        (t >= 0.0).then(|| near + dir * t)
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::OrbitCamera;

    #[test]
    fn a_screen_point_goes_back_to_the_world_point_on_its_plane() {
        let camera = OrbitCamera::default();
        let proj = camera.projection(10.0, 20.0, 800.0, 600.0);
        for p in [Vec3::new(0.3, 1.5, -0.2), Vec3::new(-1.0, 0.0, 2.0)] {
            let screen = proj.project(p).expect("in front");
            let back = proj.on_plane(screen, p.y).expect("meets the plane");
            assert!((back - p).length() < 1e-3, "{p} -> {back}");
        }
        // Looking down, a point above the eye is never hit.
        assert!(proj.on_plane([410.0, 320.0], 100.0).is_none());
    }

    #[test]
    fn the_target_projects_to_the_centre_and_up_is_up() {
        let cam = OrbitCamera::default();
        let p = cam.projection(10.0, 20.0, 800.0, 600.0);
        let c = p.project(Vec3::from(cam.target)).unwrap();
        assert!(
            (c[0] - 410.0).abs() < 1e-3 && (c[1] - 320.0).abs() < 1e-3,
            "{c:?}"
        );
        let above = p.project(Vec3::from(cam.target) + Vec3::Y * 0.5).unwrap();
        assert!(above[1] < c[1], "a higher point is drawn higher");
        assert!((above[0] - c[0]).abs() < 1e-3);
        // Behind the camera: nothing.
        let behind = cam.eye() + (cam.eye() - Vec3::from(cam.target));
        assert!(p.project(behind).is_none());
    }

    #[test]
    fn looking_from_the_front_puts_the_characters_left_on_screen_right() {
        // yaw 0: the camera sits on +Z looking at a character that faces +Z.
        let cam = OrbitCamera {
            yaw: 0.0,
            pitch: 0.0,
            ..OrbitCamera::default()
        };
        let p = cam.projection(0.0, 0.0, 100.0, 100.0);
        let left_hand = p.project(Vec3::new(0.5, 1.0, 0.0)).unwrap();
        assert!(left_hand[0] > 50.0);
        // The apparent size halves when the distance doubles.
        let near = p.project(Vec3::new(0.1, 1.0, 0.0)).unwrap()[0] - 50.0;
        let far_cam = OrbitCamera {
            distance: cam.distance * 2.0,
            ..cam
        };
        let far = far_cam
            .projection(0.0, 0.0, 100.0, 100.0)
            .project(Vec3::new(0.1, 1.0, 0.0))
            .unwrap()[0]
            - 50.0;
        assert!((near / far - 2.0).abs() < 0.01, "{near} {far}");
    }

    #[test]
    fn zoom_and_pitch_are_limited() {
        let mut cam = OrbitCamera::default();
        for _ in 0..100 {
            cam.zoom(2.0);
            cam.orbit(0.0, 1.0);
        }
        assert!((cam.distance - 0.3).abs() < 1e-6);
        assert!((cam.pitch - 1.5).abs() < 1e-6);
    }
}
