//! "Measure tracking error" (eq. (3)'s `b`): the user holds the probe still for a few seconds;
//! each frame's tip in B, `camera_T_base` and the two pose fits are collected, and
//! `rpar_core::tracking::tracking_margin` sums the tip's spread, the base's jitter and what the
//! fits' residuals imply. The UI offers the result as the brush's tracking error.

use bevy::prelude::*;
use rpar_camera::{Intrinsics, MarkerObservations};
use rpar_core::tracking::{MarginError, StillFrame, TrackingMargin, still_frame, tracking_margin};

use crate::{MarkerTracker, TrackingConfig};

/// How long the probe is held still (s of camera time).
pub const MEASURE_SECONDS: f64 = 3.0;

/// Start or stop a measurement.
#[derive(Message, Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeasureTrackingError {
    /// Start collecting frames now (a running measurement starts again).
    Start,
    /// Stop without a result.
    Cancel,
}

/// The measurement's state, written by this plugin.
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct TrackingErrorMeasurement {
    /// Camera time when collecting started, while it runs.
    pub started: Option<f64>,
    /// Frames collected so far.
    pub frames: usize,
    /// Camera time of the last frame seen.
    pub now: f64,
    /// The last result.
    pub result: Option<Result<TrackingMargin, MarginError>>,
    collected: Vec<StillFrame>,
}

impl TrackingErrorMeasurement {
    /// The fraction of the stretch done, while measuring.
    pub fn progress(&self) -> Option<f64> {
        self.started
            .map(|t0| ((self.now - t0) / MEASURE_SECONDS).clamp(0.0, 1.0))
    }
}

/// Collects frames while measuring, and computes the margin at the end of the stretch.
pub(crate) fn measure(
    mut commands: MessageReader<MeasureTrackingError>,
    mut frames: MessageReader<MarkerObservations>,
    tracker: Option<Res<MarkerTracker>>,
    config: Option<Res<TrackingConfig>>,
    intrinsics: Option<Res<Intrinsics>>,
    probe: Res<crate::ProbeState>,
    mut m: ResMut<TrackingErrorMeasurement>,
) {
    for c in commands.read() {
        match c {
            MeasureTrackingError::Start => {
                m.started = Some(m.now);
                m.collected.clear();
                m.frames = 0;
                m.result = None;
            }
            MeasureTrackingError::Cancel => {
                m.started = None;
                m.collected.clear();
                m.frames = 0;
            }
        }
    }
    let (Some(tracker), Some(config)) = (tracker, config) else {
        frames.clear();
        return;
    };
    for f in frames.read() {
        m.now = f.time;
        let Some(t0) = m.started else { continue };
        if probe.status == rpar_core::tracking::MarkerStatus::Seen
            && let (Some(tip), Some(camera_t_base)) = (probe.tip, tracker.0.camera_t_base())
        {
            let focal = intrinsics.as_deref().map(|k| (k.fx, k.fy));
            let s = still_frame(&config.map, &f.observations, tip, camera_t_base, focal);
            m.collected.push(s);
            m.frames = m.collected.len();
        }
        if f.time - t0 >= MEASURE_SECONDS {
            let result = tracking_margin(&m.collected, f.time - t0, config.map.pivot_rms());
            m.result = Some(result);
            m.started = None;
            m.collected.clear();
        }
    }
}
