//! Cameras and video files through OpenCV's `videoio`, in a helper process.
//!
//! `videoio` links Debian's whole media stack (`GStreamer`, `FFmpeg`, `GDAL`…: 244 libraries), and
//! loading it cost every start of `rpar` 0.15 s and 0.24 s of CPU, whether or not a camera was
//! used: the verbs that never open one (`kin`, `plan`, `run`, most of the test suite's 150
//! starts) paid it all. So `rpar` does not link it. A camera or a video is opened by the helper
//! `rpar-capture` (installed beside `rpar`), which [`serve`]s its frames over a pipe to a
//! [`CaptureSource`](crate::source::CaptureSource) in `rpar`.
//!
//! The stream is a sequence of messages, each a tag byte, a little-endian `u32` length and that
//! many bytes:
//! - `H`: the source opened — width and height (`u32`), frame rate (`f64`);
//! - `F`: a frame — rows, columns and channels (`u32`), then the 8-bit pixels row by row;
//! - `E`: the source failed — the reason, in UTF-8;
//! - `Z`: the source ended.

use std::io::{Read, Write};

use opencv::core::Mat;
use opencv::prelude::*;
use opencv::videoio::{self, VideoCapture};

use crate::TrackingError;

/// What the helper is asked to open (its command line).
#[derive(Clone, Debug, PartialEq)]
pub enum CaptureRequest {
    /// A camera by index or device path, at a resolution and frame rate.
    Camera {
        /// Index (`0`) or device path (`/dev/video2`).
        device: String,
        /// Width asked for (px).
        width: u32,
        /// Height asked for (px).
        height: u32,
        /// Frame rate asked for.
        fps: f64,
    },
    /// A video file.
    Video(String),
}

impl CaptureRequest {
    /// The helper's arguments for this request.
    pub fn args(&self) -> Vec<String> {
        match self {
            Self::Camera {
                device,
                width,
                height,
                fps,
            } => vec![
                "camera".into(),
                device.clone(),
                width.to_string(),
                height.to_string(),
                fps.to_string(),
            ],
            Self::Video(path) => vec!["video".into(), path.clone()],
        }
    }

    /// The request the helper's arguments make.
    pub fn parse(args: &[String]) -> Result<Self, RequestError> {
        match args {
            [kind, device, w, h, fps] if kind == "camera" => {
                let num = |s: &str, what: &'static str| {
                    s.parse::<f64>()
                        .ok()
                        .filter(|v| v.is_finite() && *v > 0.0)
                        .ok_or_else(|| RequestError::NotPositive {
                            what,
                            found: s.to_string(),
                        })
                };
                Ok(Self::Camera {
                    device: device.clone(),
                    width: num(w, "width")? as u32,
                    height: num(h, "height")? as u32,
                    fps: num(fps, "frame rate")?,
                })
            }
            [kind, path] if kind == "video" => Ok(Self::Video(path.clone())),
            _ => Err(RequestError::Usage),
        }
    }
}

/// Why the helper's arguments make no request.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RequestError {
    /// Neither form.
    #[error("rpar-capture: expected `camera DEVICE WIDTH HEIGHT FPS` or `video PATH`")]
    Usage,
    /// A size or rate that is not a positive number.
    #[error("{what} `{found}`: expected a positive number")]
    NotPositive {
        /// Which argument.
        what: &'static str,
        /// What it was.
        found: String,
    },
}

/// Why the frame stream cannot be read on.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StreamError {
    /// Reading failed.
    #[error("{0}")]
    Read(String),
    /// The stream ended inside a message.
    #[error("a message cut short: {0}")]
    CutShort(String),
    /// A message longer than any frame.
    #[error("a message of {0} bytes (at most {MAX_MESSAGE})")]
    TooLong(usize),
    /// A frame whose pixels do not fill its size.
    #[error("a frame of {rows} × {cols} × {channels} with {bytes} bytes of pixels")]
    BadFrame {
        /// Rows.
        rows: u32,
        /// Columns.
        cols: u32,
        /// Channels.
        channels: u32,
        /// Bytes of pixels.
        bytes: usize,
    },
    /// A message of no kind the stream has.
    #[error("a message tagged {tag:?} of {len} bytes (expected H, F, E or Z)")]
    BadTag {
        /// The tag.
        tag: char,
        /// Its length.
        len: usize,
    },
}

/// Why the source cannot be opened, in words for the user.
#[derive(Debug, thiserror::Error)]
enum OpenError {
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
    #[error("cannot open the camera (is it connected, and readable by this user?)")]
    Camera,
    #[error("cannot decode this video")]
    Video,
}

/// One message of the stream.
#[derive(Clone, Debug, PartialEq)]
pub enum Message {
    /// The source opened: its frame size and rate.
    Header {
        /// Width (px).
        width: u32,
        /// Height (px).
        height: u32,
        /// Frames per second (0 when the source does not say).
        fps: f64,
    },
    /// A frame of 8-bit pixels, `channels` per pixel, row by row.
    Frame {
        /// Rows.
        rows: u32,
        /// Columns.
        cols: u32,
        /// Channels (1 grey, 3 BGR, 4 BGRA).
        channels: u32,
        /// `rows × cols × channels` bytes.
        data: Vec<u8>,
    },
    /// The source failed.
    Error(String),
    /// The source ended.
    End,
}

/// Largest message accepted (an 8K BGRA frame is 133 MB).
const MAX_MESSAGE: usize = 1 << 28;

impl Message {
    /// What the message is, for errors.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Header { .. } => "header",
            Self::Frame { .. } => "frame",
            Self::Error(_) => "error",
            Self::End => "end",
        }
    }

    /// Writes the message.
    pub fn write_to(&self, out: &mut dyn Write) -> std::io::Result<()> {
        // The fixed fields before the message's bytes (if any).
        let mut fields = [0u8; 16];
        let (tag, parts): (u8, Vec<&[u8]>) = match self {
            Self::Header { width, height, fps } => {
                fields[..4].copy_from_slice(&width.to_le_bytes());
                fields[4..8].copy_from_slice(&height.to_le_bytes());
                fields[8..].copy_from_slice(&fps.to_le_bytes());
                (b'H', vec![&fields[..]])
            }
            Self::Frame {
                rows,
                cols,
                channels,
                data,
            } => {
                for (i, v) in [rows, cols, channels].into_iter().enumerate() {
                    fields[4 * i..4 * i + 4].copy_from_slice(&v.to_le_bytes());
                }
                (b'F', vec![&fields[..12], data])
            }
            Self::Error(m) => (b'E', vec![m.as_bytes()]),
            Self::End => (b'Z', Vec::new()),
        };
        let len: usize = parts.iter().map(|p| p.len()).sum();
        let len = u32::try_from(len)
            .map_err(|_| std::io::Error::other("a frame too large for the capture stream"))?;
        out.write_all(&[tag])?;
        out.write_all(&len.to_le_bytes())?;
        for p in parts {
            out.write_all(p)?;
        }
        Ok(())
    }

    /// Reads the next message; `Ok(None)` when the stream ends before one begins.
    pub fn read_from(input: &mut dyn Read) -> Result<Option<Self>, StreamError> {
        let mut head = [0u8; 5];
        match input.read_exact(&mut head[..1]) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(None),
            Err(e) => return Err(StreamError::Read(e.to_string())),
        }
        input
            .read_exact(&mut head[1..])
            .map_err(|e| StreamError::CutShort(e.to_string()))?;
        let len = u32::from_le_bytes([head[1], head[2], head[3], head[4]]) as usize;
        if len > MAX_MESSAGE {
            return Err(StreamError::TooLong(len));
        }
        let mut body = vec![0u8; len];
        input
            .read_exact(&mut body)
            .map_err(|e| StreamError::CutShort(e.to_string()))?;
        let u32_at = |b: &[u8], i: usize| u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        match head[0] {
            b'H' if len == 16 => Ok(Some(Self::Header {
                width: u32_at(&body, 0),
                height: u32_at(&body, 4),
                fps: f64::from_le_bytes([
                    body[8], body[9], body[10], body[11], body[12], body[13], body[14], body[15],
                ]),
            })),
            b'F' if len >= 12 => {
                let (rows, cols, channels) = (u32_at(&body, 0), u32_at(&body, 4), u32_at(&body, 8));
                let want = rows as usize * cols as usize * channels as usize;
                if want != len - 12 || !matches!(channels, 1 | 3 | 4) {
                    return Err(StreamError::BadFrame {
                        rows,
                        cols,
                        channels,
                        bytes: len - 12,
                    });
                }
                body.drain(..12);
                Ok(Some(Self::Frame {
                    rows,
                    cols,
                    channels,
                    data: body,
                }))
            }
            b'E' => Ok(Some(Self::Error(
                String::from_utf8_lossy(&body).into_owned(),
            ))),
            b'Z' if len == 0 => Ok(Some(Self::End)),
            t => Err(StreamError::BadTag {
                tag: char::from(t),
                len,
            }),
        }
    }

    /// The frame message of an 8-bit image (other depths are scaled to 8 bits).
    pub fn frame(image: &Mat) -> Result<Self, TrackingError> {
        let converted;
        let eight = if image.depth() == opencv::core::CV_8U {
            image
        } else {
            let scale = match image.depth() {
                opencv::core::CV_16U => 1.0 / 257.0,
                opencv::core::CV_32F | opencv::core::CV_64F => 255.0,
                _ => 1.0,
            };
            let mut m = Mat::default();
            image.convert_to(&mut m, opencv::core::CV_8U, scale, 0.0)?;
            converted = m;
            &converted
        };
        let data = if eight.is_continuous() {
            eight.data_bytes()?.to_vec()
        } else {
            eight.try_clone()?.data_bytes()?.to_vec()
        };
        Ok(Self::Frame {
            rows: eight.rows() as u32,
            cols: eight.cols() as u32,
            channels: eight.channels() as u32,
            data,
        })
    }
}

/// Opens the request's source and writes its frames to `out` until it ends or fails. What
/// goes wrong with the source (it cannot be opened, a frame cannot be read) is an `E` message
/// for the reader; the error returned is the stream's own (the reader has gone: `BrokenPipe`).
pub fn serve(request: &CaptureRequest, out: &mut dyn Write) -> std::io::Result<()> {
    let mut cap = match open(request) {
        Ok(cap) => cap,
        Err(e) => return finish(out, Message::Error(e.to_string())),
    };
    let size = |cap: &VideoCapture| -> opencv::Result<Message> {
        Ok(Message::Header {
            width: cap.get(videoio::CAP_PROP_FRAME_WIDTH)? as u32,
            height: cap.get(videoio::CAP_PROP_FRAME_HEIGHT)? as u32,
            fps: cap.get(videoio::CAP_PROP_FPS)?,
        })
    };
    match size(&cap) {
        Ok(header) => header.write_to(out)?,
        Err(e) => return finish(out, Message::Error(format!("OpenCV: {e}"))),
    }
    out.flush()?;
    let mut m = Mat::default();
    loop {
        let frame = match cap.read(&mut m) {
            Ok(true) if !m.empty() => Message::frame(&m),
            Ok(_) => return finish(out, Message::End),
            Err(e) => Err(e.into()),
        };
        match frame {
            Ok(f) => f.write_to(out)?,
            Err(e) => return finish(out, Message::Error(format!("cannot read a frame: {e}"))),
        }
        out.flush()?;
    }
}

fn finish(out: &mut dyn Write, last: Message) -> std::io::Result<()> {
    last.write_to(out)?;
    out.flush()
}

/// The opened capture, or why it cannot be opened (in words for the user).
fn open(request: &CaptureRequest) -> Result<VideoCapture, OpenError> {
    match request {
        CaptureRequest::Camera {
            device,
            width,
            height,
            fps,
        } => {
            let mut cap = match device.parse::<i32>() {
                Ok(i) => VideoCapture::new(i, videoio::CAP_V4L2),
                Err(_) => VideoCapture::from_file(device, videoio::CAP_V4L2),
            }?;
            if !cap.is_opened()? {
                return Err(OpenError::Camera);
            }
            cap.set(videoio::CAP_PROP_FRAME_WIDTH, f64::from(*width))?;
            cap.set(videoio::CAP_PROP_FRAME_HEIGHT, f64::from(*height))?;
            cap.set(videoio::CAP_PROP_FPS, *fps)?;
            Ok(cap)
        }
        CaptureRequest::Video(path) => {
            let cap = VideoCapture::from_file(path, videoio::CAP_ANY)?;
            if !cap.is_opened()? {
                return Err(OpenError::Video);
            }
            Ok(cap)
        }
    }
}

/// The helper's `main`: serves the request its arguments make on standard output. Exit 0 when
/// the source ended or the reader went away, 2 for bad arguments, 1 when the stream failed.
pub fn helper_main(args: &[String]) -> std::process::ExitCode {
    let request = match CaptureRequest::parse(args) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("{e}");
            return std::process::ExitCode::from(2);
        }
    };
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::with_capacity(1 << 20, stdout.lock());
    match serve(&request, &mut out) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        // The reader has gone (the app closed the camera): not a failure.
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rpar-capture: the frame stream failed: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip(m: &Message) -> Message {
        let mut bytes = Vec::new();
        m.write_to(&mut bytes).expect("write");
        let mut input = bytes.as_slice();
        let back = Message::read_from(&mut input)
            .expect("read")
            .expect("a message");
        assert!(input.is_empty(), "the whole message is read, no more");
        back
    }

    /// Every message comes back as written, and a stream of them in order, then the end.
    #[test]
    fn messages_come_back_as_written() {
        let frame = Message::Frame {
            rows: 3,
            cols: 5,
            channels: 3,
            data: (0..45).map(|i| (i * 37 % 256) as u8).collect(),
        };
        let all = [
            Message::Header {
                width: 640,
                height: 480,
                fps: 29.97,
            },
            frame,
            Message::Error("cannot read a frame: é".into()),
            Message::End,
        ];
        for m in &all {
            assert_eq!(&round_trip(m), m);
        }
        let mut bytes = Vec::new();
        for m in &all {
            m.write_to(&mut bytes).expect("write");
        }
        let mut input = bytes.as_slice();
        for m in &all {
            assert_eq!(
                Message::read_from(&mut input).expect("read").as_ref(),
                Some(m)
            );
        }
        assert_eq!(Message::read_from(&mut input).expect("end"), None);
    }

    /// A frame whose pixels do not fill its size, an unknown tag, an oversized length and a
    /// message cut short are refused, saying what was found.
    #[test]
    fn malformed_streams_are_refused() {
        let mut bad_frame = vec![b'F'];
        bad_frame.extend_from_slice(&(12u32 + 5).to_le_bytes());
        for v in [2u32, 2, 1] {
            bad_frame.extend_from_slice(&v.to_le_bytes());
        }
        bad_frame.extend_from_slice(&[0; 5]);
        let e = Message::read_from(&mut bad_frame.as_slice()).expect_err("4 pixels, 5 bytes");
        assert!(e.to_string().contains("2 × 2 × 1 with 5 bytes"), "{e}");
        let e = Message::read_from(&mut [b'Q', 0, 0, 0, 0].as_slice()).expect_err("tag");
        assert!(e.to_string().contains("'Q'"), "{e}");
        let e = Message::read_from(&mut [b'F', 255, 255, 255, 255].as_slice()).expect_err("len");
        assert!(e.to_string().contains("at most"), "{e}");
        let mut cut = Vec::new();
        Message::Error("a long reason".into())
            .write_to(&mut cut)
            .expect("write");
        cut.truncate(8);
        let e = Message::read_from(&mut cut.as_slice()).expect_err("cut");
        assert!(e.to_string().contains("cut short"), "{e}");
    }

    /// The helper's arguments make the request they came from; bad ones name what is expected.
    #[test]
    fn requests_round_trip_through_the_command_line() {
        for r in [
            CaptureRequest::Camera {
                device: "/dev/video2".into(),
                width: 1280,
                height: 720,
                fps: 29.97,
            },
            CaptureRequest::Video("/tmp/a b.avi".into()),
        ] {
            assert_eq!(CaptureRequest::parse(&r.args()), Ok(r));
        }
        let args = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let e = CaptureRequest::parse(&args(&["camera", "0", "640", "x", "30"])).expect_err("x");
        assert!(e.to_string().contains("height `x`"), "{e}");
        let e = CaptureRequest::parse(&args(&["tape", "a"])).expect_err("tape");
        assert!(
            e.to_string().contains("camera DEVICE WIDTH HEIGHT FPS"),
            "{e}"
        );
    }

    /// A frame message holds the image's pixels; a 16-bit image is scaled to 8 bits.
    #[test]
    fn frames_carry_the_pixels() {
        let grey: Vec<u16> = (0..12).map(|i| i * 5000).collect();
        let m = Mat::new_rows_cols_with_data(3, 4, &grey).expect("mat");
        let Message::Frame {
            rows,
            cols,
            channels,
            data,
        } = Message::frame(&m.try_clone().expect("mat")).expect("frame")
        else {
            panic!("a frame");
        };
        assert_eq!((rows, cols, channels), (3, 4, 1));
        let want: Vec<u8> = grey
            .iter()
            .map(|&v| (f64::from(v) / 257.0).round() as u8)
            .collect();
        assert_eq!(data, want);
    }
}
