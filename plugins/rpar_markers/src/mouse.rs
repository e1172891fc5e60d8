//! The mouse and keyboard as the probe, for the synthetic camera: left-drag (from where the
//! button went down in the view) moves the probe tip in the view plane under the cursor, the wheel (or PageUp/PageDown) moves it along the view ray, and keys turn
//! it about its tip (Q/E roll about the view axis, W/S tilt, A/D turn about the base z axis;
//! Shift for fine steps; Home resets). The new pose goes to the synthetic camera, which renders
//! the probe marker there; it then comes back through detection and tracking like a real probe.

use crate::PointerCaptured;
use bevy::input::mouse::{AccumulatedMouseScroll, MouseScrollUnit};
use bevy::prelude::*;
use bevy::window::PrimaryWindow;
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use rpar_camera::{ArViewRect, CameraStatus, Intrinsics, PlaceProbe};
use rpar_core::pose::Pose;

use crate::{ProbeState, WorldState};

/// The commanded probe pose when the mouse drives it.
#[derive(Resource, Debug, Clone, Default)]
pub struct MouseProbe {
    /// The camera is synthetic, so the mouse drives the probe.
    pub enabled: bool,
    /// Commanded `base_T_probe`.
    pub base_t_probe: Pose,
    /// Where it started (Home resets to it).
    pub home: Pose,
    /// The cursor where the drag has got to: set where the left button went down in the view,
    /// then moved with each step; `None` when not dragging.
    drag_from: Option<Vec2>,
    started: bool,
}

impl MouseProbe {
    /// Sets the commanded pose (also from scripts and tests).
    pub fn set(&mut self, base_t_probe: Pose) {
        self.base_t_probe = base_t_probe;
    }
}

/// One step of user input, in view terms.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ProbeInput {
    /// Drag in image pixels (right, down).
    pub drag_px: [f64; 2],
    /// Motion along the view ray (m, away from the camera).
    pub depth: f64,
    /// Rotation about the view axis (rad).
    pub roll: f64,
    /// Rotation about the camera's x axis (rad).
    pub tilt: f64,
    /// Rotation about the base z axis (rad).
    pub turn: f64,
}

/// The probe pose after `input`: the tip moves in the view plane by the dragged pixels at its
/// own depth, then along the view ray, and the probe turns about its tip.
pub fn apply_input(
    base_t_probe: &Pose,
    tip_offset: &Vector3<f64>,
    camera_t_base: &Pose,
    k: &Intrinsics,
    input: &ProbeInput,
) -> Pose {
    let tip = base_t_probe * nalgebra::Point3::from(*tip_offset);
    let tip_cam = camera_t_base * tip;
    let z = tip_cam.z.max(0.05);
    let base_r_cam = camera_t_base.rotation.inverse();
    let d_cam = Vector3::new(
        input.drag_px[0] * z / k.fx,
        input.drag_px[1] * z / k.fy,
        0.0,
    ) + tip_cam.coords.normalize() * input.depth;
    let new_tip = tip.coords + base_r_cam * d_cam;
    let view_axis = base_r_cam * Vector3::z_axis();
    let cam_x = base_r_cam * Vector3::x_axis();
    let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), input.turn)
        * UnitQuaternion::from_axis_angle(&cam_x, input.tilt)
        * UnitQuaternion::from_axis_angle(&view_axis, input.roll);
    let new_rot = rot * base_t_probe.rotation;
    // Keep the tip where it moved to: p + R·offset = new_tip.
    let p = new_tip - new_rot * tip_offset;
    Pose::from_parts(Translation3::from(p), new_rot)
}

/// Reads the mouse and keyboard and sends the commanded probe pose to the synthetic camera.
pub fn drive_probe(
    mut mp: ResMut<MouseProbe>,
    status: Option<Res<CameraStatus>>,
    mut place: MessageWriter<PlaceProbe>,
    intrinsics: Option<Res<Intrinsics>>,
    view: Option<Res<ArViewRect>>,
    world: Res<WorldState>,
    probe: Res<ProbeState>,
    captured: Res<PointerCaptured>,
    buttons: Option<Res<ButtonInput<MouseButton>>>,
    keys: Option<Res<ButtonInput<KeyCode>>>,
    scroll: Option<Res<AccumulatedMouseScroll>>,
    windows: Query<&Window, With<PrimaryWindow>>,
    time: Res<Time>,
) {
    let mut moved = false;
    if !mp.started {
        mp.started = true;
        moved = true;
        if let Some(home) = status.as_ref().and_then(|s| s.synthetic_probe) {
            mp.enabled = true;
            mp.home = home;
            mp.base_t_probe = mp.home;
        }
    }
    if !mp.enabled {
        return;
    }
    let (Some(k), Some(c_t_b)) = (intrinsics, world.camera_t_base) else {
        return;
    };
    let mut input = ProbeInput::default();
    let window = windows.single().ok();
    let cursor = window.and_then(Window::cursor_position);
    // The drag starts where the button went down (not where the cursor was a frame before,
    // which at a low frame rate can be anywhere), and only in the view.
    let pressed = buttons
        .as_ref()
        .is_some_and(|b| b.pressed(MouseButton::Left));
    let just_pressed = buttons
        .as_ref()
        .is_some_and(|b| b.just_pressed(MouseButton::Left));
    if just_pressed {
        mp.drag_from = cursor.filter(|_| !captured.pointer);
    } else if !pressed {
        mp.drag_from = None;
    }
    if let (false, Some(c), Some(from)) = (just_pressed, cursor, mp.drag_from) {
        // Image pixels per logical pixel of the view's own rectangle, so the tip stays under the
        // cursor in the view plane.
        let view_width = view
            .and_then(|v| v.0)
            .map(|r| r.width())
            .or_else(|| window.map(Window::width))
            .unwrap_or(1.0)
            .max(1.0);
        let scale = f64::from(k.width) / f64::from(view_width);
        let d = c - from;
        input.drag_px = [f64::from(d.x) * scale, f64::from(d.y) * scale];
        mp.drag_from = Some(c);
    }
    if let Some(s) = scroll
        && !captured.pointer
    {
        let notches = match s.unit {
            MouseScrollUnit::Line => f64::from(s.delta.y),
            MouseScrollUnit::Pixel => f64::from(s.delta.y) / 40.0,
        };
        input.depth -= 0.02 * notches;
    }
    if let Some(keys) = keys
        && !captured.keyboard
    {
        let fine = keys.pressed(KeyCode::ShiftLeft) || keys.pressed(KeyCode::ShiftRight);
        let dt = time.delta_secs_f64();
        let w = if fine { 0.2 } else { 1.0 } * dt;
        let axis = |a: KeyCode, b: KeyCode| {
            f64::from(u8::from(keys.pressed(a))) - f64::from(u8::from(keys.pressed(b)))
        };
        input.roll += axis(KeyCode::KeyE, KeyCode::KeyQ) * w;
        input.tilt += axis(KeyCode::KeyW, KeyCode::KeyS) * w;
        input.turn += axis(KeyCode::KeyA, KeyCode::KeyD) * w;
        input.depth += axis(KeyCode::PageDown, KeyCode::PageUp) * 0.2 * w;
        if keys.just_pressed(KeyCode::Home) {
            mp.base_t_probe = mp.home;
            moved = true;
        }
    }
    if input != ProbeInput::default() {
        let pose = apply_input(&mp.base_t_probe, &probe.tip_offset, &c_t_b, &k, &input);
        mp.base_t_probe = pose;
        moved = true;
    }
    if moved {
        place.write(PlaceProbe(mp.base_t_probe));
    }
}
