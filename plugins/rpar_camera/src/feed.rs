//! The feed's worker thread: it opens the frame source the app handed over (a
//! `rpar_core::camera::FrameFeed`, the OpenCV one from `rpar_tracking`), takes frames from it
//! at the source's pace, places the synthetic probe when told, and sends the newest frame to
//! the app without ever making the app wait.

use std::sync::mpsc::{self, Receiver, Sender, SyncSender, TrySendError};
use std::time::{Duration, Instant};

use rpar_core::camera::{CameraFrame, FeedError, FrameFeed};
use rpar_core::pose::Pose;

/// Opens the frame source; runs on the worker thread.
pub type OpenFeed = Box<dyn FnOnce() -> Result<Box<dyn FrameFeed>, FeedError> + Send>;

/// What the worker reports.
pub enum FeedEvent {
    /// A new frame.
    Frame(Box<CameraFrame>),
    /// The source has no more frames (end of a video or folder).
    Ended,
    /// The source failed.
    Failed(FeedError),
}

/// What the app can tell the worker.
#[derive(Clone, Debug)]
pub enum FeedCommand {
    /// Synthetic camera only: place the probe marker at `base_T_probe`.
    PlaceProbe(Pose),
    /// Synthetic camera only: place marker `id` of the bench at `base_T_marker`.
    PlaceMarker(u32, Pose),
    /// Stop the thread.
    Stop,
}

/// The app's end of a running feed.
pub struct FeedHandle {
    /// Frames and status.
    pub events: Receiver<FeedEvent>,
    /// Commands.
    pub commands: Sender<FeedCommand>,
}

/// How many events the channel from the worker holds.
pub const QUEUED: usize = 2;

/// Starts the worker thread: it opens the source with `open`, then runs it.
pub fn start(open: OpenFeed) -> std::io::Result<FeedHandle> {
    let (ev_tx, ev_rx) = mpsc::sync_channel::<FeedEvent>(QUEUED);
    let (cmd_tx, cmd_rx) = mpsc::channel::<FeedCommand>();
    std::thread::Builder::new()
        .name("rpar-camera".into())
        .spawn(move || {
            let result = open().and_then(|mut feed| run(feed.as_mut(), &ev_tx, &cmd_rx));
            if let Err(e) = result {
                let _ = ev_tx.send(FeedEvent::Failed(e));
            }
        })?;
    Ok(FeedHandle {
        events: ev_rx,
        commands: cmd_tx,
    })
}

fn run(
    feed: &mut dyn FrameFeed,
    events: &SyncSender<FeedEvent>,
    commands: &Receiver<FeedCommand>,
) -> Result<(), FeedError> {
    let pace = feed.pace();
    let start = Instant::now();
    let mut sent = 0u64;
    let mut ended = false;
    loop {
        for cmd in commands.try_iter() {
            match cmd {
                FeedCommand::Stop => return Ok(()),
                FeedCommand::PlaceProbe(base_t_probe) => feed.place_probe(&base_t_probe),
                FeedCommand::PlaceMarker(id, base_t_marker) => {
                    feed.place_marker(id, &base_t_marker)
                }
            }
        }
        if ended {
            std::thread::sleep(Duration::from_millis(50));
            continue;
        }
        let Some(frame) = feed.next_frame()? else {
            ended = true;
            if events.send(FeedEvent::Ended).is_err() {
                return Ok(());
            }
            continue;
        };
        sent += 1;
        if pace.is_some() {
            // A source made on demand (the synthetic camera, an image folder): wait until the app
            // has room, so that no frame is rendered and detected only to be dropped. At a few
            // frames a second on a CPU renderer, dropping took 40 % of the machine.
            if events.send(FeedEvent::Frame(Box::new(frame))).is_err() {
                return Ok(());
            }
        } else {
            // A live camera goes on at its own rate: a frame the app has no room for is dropped.
            match events.try_send(FeedEvent::Frame(Box::new(frame))) {
                Ok(()) | Err(TrySendError::Full(_)) => {}
                Err(TrySendError::Disconnected(_)) => return Ok(()),
            }
        }
        if let Some(fps) = pace {
            let due = start + Duration::from_secs_f64(sent as f64 / fps.max(0.1));
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
    }
}
