//! Frame sources behind one trait: a V4L2 camera, a video file, a folder of images, and the
//! synthetic camera (`crate::synthetic`).

use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};

use opencv::core::Mat;
use opencv::prelude::*;
use rpar_core::pose::Pose;

use crate::TrackingError;
use crate::capture::{CaptureRequest, Message};

/// One frame.
pub struct Frame {
    /// The image (8-bit grey or BGR).
    pub image: Mat,
    /// A name for reports (file name or frame number).
    pub name: String,
    /// Capture time (s) from the first frame.
    pub time: f64,
    /// For synthetic frames: every marker's true `camera_T_marker`.
    pub truth: Option<Vec<(u32, Pose)>>,
}

/// Something that yields frames.
pub trait FrameSource {
    /// The next frame, or `None` at the end.
    fn next_frame(&mut self) -> Result<Option<Frame>, TrackingError>;
    /// Frame size `(width, height)` (px).
    fn size(&self) -> (u32, u32);
}

/// A V4L2 camera or a video file, read through the capture helper `rpar-capture`
/// ([`crate::capture`]: `videoio` is loaded by the helper, not by `rpar`).
pub struct CaptureSource {
    child: Child,
    stream: CaptureStream<BufReader<ChildStdout>>,
}

impl CaptureSource {
    /// A camera by index or device path, asking for a resolution and frame rate.
    pub fn camera(device: &str, width: u32, height: u32, fps: f64) -> Result<Self, TrackingError> {
        let request = CaptureRequest::Camera {
            device: device.to_string(),
            width,
            height,
            fps,
        };
        Self::open(&request, device)
    }

    /// A video file.
    pub fn video(path: &Path) -> Result<Self, TrackingError> {
        let name = path.display().to_string();
        if !path.is_file() {
            return Err(TrackingError::File {
                path: name,
                message: "no such video file".into(),
            });
        }
        Self::open(&CaptureRequest::Video(name.clone()), &name)
    }

    /// Starts the helper on `request` and reads its header.
    fn open(request: &CaptureRequest, name: &str) -> Result<Self, TrackingError> {
        let helper = capture_helper()?;
        let mut child = Command::new(&helper)
            .args(request.args())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| TrackingError::File {
                path: helper.display().to_string(),
                message: format!("cannot start the capture helper: {e}"),
            })?;
        let Some(stdout) = child.stdout.take() else {
            return Err(TrackingError::Invalid(
                "the capture helper has no output".into(),
            ));
        };
        match CaptureStream::open(BufReader::with_capacity(1 << 20, stdout), name) {
            Ok(stream) => Ok(Self { child, stream }),
            Err(e) => Err(with_status(e, &mut child)),
        }
    }
}

/// A broken stream's error with how the helper ended, when it has.
fn with_status(e: TrackingError, child: &mut Child) -> TrackingError {
    match (e, child.try_wait()) {
        (TrackingError::File { path, message }, Ok(Some(status))) if !status.success() => {
            TrackingError::File {
                path,
                message: format!("{message} (the capture helper {status})"),
            }
        }
        (e, _) => e,
    }
}

impl Drop for CaptureSource {
    fn drop(&mut self) {
        // The helper may be blocked writing a frame nobody will read.
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl FrameSource for CaptureSource {
    fn next_frame(&mut self) -> Result<Option<Frame>, TrackingError> {
        let next = self.stream.next_frame();
        next.map_err(|e| with_status(e, &mut self.child))
    }
    fn size(&self) -> (u32, u32) {
        self.stream.size()
    }
}

/// The frames of a capture stream ([`crate::capture`]'s messages), from any reader: the
/// helper's output in [`CaptureSource`], or a recorded stream.
pub struct CaptureStream<R: Read> {
    input: R,
    size: (u32, u32),
    fps: f64,
    index: usize,
    name: String,
    ended: bool,
}

impl<R: Read> CaptureStream<R> {
    /// Reads the stream's header; a source the helper could not open is its error, under `name`.
    pub fn open(input: R, name: &str) -> Result<Self, TrackingError> {
        let mut stream = Self {
            input,
            size: (0, 0),
            fps: 30.0,
            index: 0,
            name: name.to_string(),
            ended: false,
        };
        match stream.message()? {
            Message::Header { width, height, fps } => {
                stream.size = (width, height);
                if fps > 0.0 && fps.is_finite() {
                    stream.fps = fps;
                }
                Ok(stream)
            }
            Message::Error(message) => Err(TrackingError::File {
                path: name.to_string(),
                message,
            }),
            other => Err(stream.broken(&format!("a {} before the header", other.kind()))),
        }
    }

    /// The next message; the stream's end before the `Z` message is an error.
    fn message(&mut self) -> Result<Message, TrackingError> {
        match Message::read_from(&mut self.input) {
            Ok(Some(m)) => Ok(m),
            Ok(None) => Err(self.broken("it stopped without a word")),
            Err(e) => Err(self.broken(&e.to_string())),
        }
    }

    fn broken(&self, what: &str) -> TrackingError {
        TrackingError::File {
            path: self.name.clone(),
            message: format!("the capture stream broke: {what}"),
        }
    }
}

impl<R: Read> FrameSource for CaptureStream<R> {
    fn next_frame(&mut self) -> Result<Option<Frame>, TrackingError> {
        if self.ended {
            return Ok(None);
        }
        let image = match self.message()? {
            Message::Frame {
                rows,
                cols,
                channels,
                data,
            } => mat_from_pixels(rows, cols, channels, &data)?,
            Message::End => {
                self.ended = true;
                return Ok(None);
            }
            Message::Error(message) => {
                self.ended = true;
                return Err(TrackingError::File {
                    path: self.name.clone(),
                    message,
                });
            }
            Message::Header { .. } => return Err(self.broken("a second header")),
        };
        let f = Frame {
            image,
            name: format!("{}#{}", self.name, self.index),
            time: self.index as f64 / self.fps,
            truth: None,
        };
        self.index += 1;
        Ok(Some(f))
    }
    fn size(&self) -> (u32, u32) {
        self.size
    }
}

/// Where the capture helper is: `$RPAR_CAPTURE`, else beside the running program (or one folder
/// up, for a test binary in cargo's `deps`), else on the `PATH`.
pub fn capture_helper() -> Result<PathBuf, TrackingError> {
    const NAME: &str = "rpar-capture";
    if let Some(p) = std::env::var_os("RPAR_CAPTURE") {
        return Ok(PathBuf::from(p));
    }
    let exe_dir = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf));
    let beside = exe_dir
        .iter()
        .flat_map(|d| [d.join(NAME), d.join("..").join(NAME)]);
    let on_path = std::env::var_os("PATH").into_iter().flat_map(|p| {
        std::env::split_paths(&p)
            .map(|d| d.join(NAME))
            .collect::<Vec<_>>()
    });
    beside
        .chain(on_path)
        .find(|p| p.is_file())
        .ok_or_else(|| TrackingError::File {
            path: NAME.into(),
            message: "the capture helper for cameras and videos is not installed beside rpar \
                      nor on the PATH (cargo builds it with `cargo build --bins`; \
                      RPAR_CAPTURE may name it)"
                .into(),
        })
}

/// A `Mat` of 8-bit pixels (1, 3 or 4 channels), copied from `data` (row by row).
pub fn mat_from_pixels(
    rows: u32,
    cols: u32,
    channels: u32,
    data: &[u8],
) -> Result<Mat, TrackingError> {
    let typ = match channels {
        1 => opencv::core::CV_8UC1,
        3 => opencv::core::CV_8UC3,
        4 => opencv::core::CV_8UC4,
        c => {
            return Err(TrackingError::Invalid(format!(
                "an image of {c} channels (expected 1, 3 or 4)"
            )));
        }
    };
    let want = rows as usize * cols as usize * channels as usize;
    if data.len() != want {
        return Err(TrackingError::Invalid(format!(
            "an image of {rows} × {cols} × {channels} with {} bytes (expected {want})",
            data.len()
        )));
    }
    let mut m = Mat::new_rows_cols_with_default(
        rows as i32,
        cols as i32,
        typ,
        opencv::core::Scalar::all(0.0),
    )?;
    m.data_bytes_mut()?.copy_from_slice(data);
    Ok(m)
}

/// A folder of images (`.png`, `.jpg`, `.jpeg`, `.bmp`), in name order, at a nominal rate.
pub struct ImageFolder {
    files: Vec<PathBuf>,
    next: usize,
    fps: f64,
    size: (u32, u32),
}

impl ImageFolder {
    /// The images of `dir`.
    pub fn new(dir: &Path, fps: f64) -> Result<Self, TrackingError> {
        let err = |m: String| TrackingError::File {
            path: dir.display().to_string(),
            message: m,
        };
        let rd = std::fs::read_dir(dir).map_err(|e| err(e.to_string()))?;
        let mut files: Vec<PathBuf> = rd
            .filter_map(Result::ok)
            .map(|e| e.path())
            .filter(|p| {
                matches!(
                    p.extension()
                        .and_then(|e| e.to_str())
                        .map(str::to_ascii_lowercase)
                        .as_deref(),
                    Some("png" | "jpg" | "jpeg" | "bmp")
                )
            })
            .collect();
        files.sort();
        let first = files
            .first()
            .ok_or_else(|| err("no .png, .jpg or .bmp images in this folder".into()))?;
        let img = read_image(first)?;
        Ok(Self {
            size: (img.cols() as u32, img.rows() as u32),
            files,
            next: 0,
            fps: if fps > 0.0 { fps } else { 30.0 },
        })
    }
}

impl FrameSource for ImageFolder {
    fn next_frame(&mut self) -> Result<Option<Frame>, TrackingError> {
        let Some(p) = self.files.get(self.next) else {
            return Ok(None);
        };
        let name = p.display().to_string();
        let image = read_image(p)?;
        let file = p
            .file_name()
            .map_or(name.clone(), |f| f.to_string_lossy().to_string());
        let f = Frame {
            image,
            name: file,
            time: self.next as f64 / self.fps,
            truth: None,
        };
        self.next += 1;
        Ok(Some(f))
    }
    fn size(&self) -> (u32, u32) {
        self.size
    }
}

/// Reads a PNG, JPEG or BMP image (by its content) as 8-bit grey or BGR: a grey image (or one
/// whose every pixel is grey) is one channel, a colour one loses any alpha (tracking has no use
/// for it), 16-bit samples are rounded to 8 bits. Through the `image` crate: OpenCV's
/// `imgcodecs` is not loaded.
pub fn read_image(path: &Path) -> Result<Mat, TrackingError> {
    let err = |m: String| TrackingError::File {
        path: path.display().to_string(),
        message: m,
    };
    let img = image::ImageReader::open(path)
        .map_err(|e| err(e.to_string()))?
        .with_guessed_format()
        .map_err(|e| err(e.to_string()))?
        .decode()
        .map_err(|e| err(format!("cannot decode this image: {e}")))?;
    let (w, h) = (img.width(), img.height());
    if !img.color().has_color() {
        return mat_from_pixels(h, w, 1, img.into_luma8().as_raw());
    }
    let rgb = img.into_rgb8();
    // A grey palette (a grey BMP, say) decodes as colour; OpenCV reads it as grey, and so here.
    if rgb.pixels().all(|p| p[0] == p[1] && p[1] == p[2]) {
        let grey: Vec<u8> = rgb.pixels().map(|p| p[0]).collect();
        return mat_from_pixels(h, w, 1, &grey);
    }
    let bgr: Vec<u8> = rgb.pixels().flat_map(|p| [p[2], p[1], p[0]]).collect();
    mat_from_pixels(h, w, 3, &bgr)
}

/// [`read_image`] as 8-bit grey (colour through OpenCV's `BGR2GRAY`, as detection converts).
pub fn read_image_grey(path: &Path) -> Result<Mat, TrackingError> {
    let image = read_image(path)?;
    if image.channels() == 1 {
        return Ok(image);
    }
    let mut g = Mat::default();
    opencv::imgproc::cvt_color(&image, &mut g, opencv::imgproc::COLOR_BGR2GRAY, 0)?;
    Ok(g)
}

/// Writes an 8-bit grey, BGR or BGRA image atomically (temporary file, then rename) as PNG,
/// JPEG (quality 95, no alpha) or BMP, after the extension.
pub fn save_image(path: &Path, image: &Mat) -> Result<(), TrackingError> {
    use image::ImageEncoder;
    let err = |m: String| TrackingError::File {
        path: path.display().to_string(),
        message: m,
    };
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let format = match ext.as_str() {
        "png" => image::ImageFormat::Png,
        "jpg" | "jpeg" => image::ImageFormat::Jpeg,
        "bmp" => image::ImageFormat::Bmp,
        _ => return Err(err("expected a .png, .jpg or .bmp file name".into())),
    };
    if image.depth() != opencv::core::CV_8U || image.empty() {
        return Err(err("expected an 8-bit image to write".into()));
    }
    let copy = crate::detect::contiguous(image)?;
    let image = copy.as_ref().unwrap_or(image);
    let (w, h) = (image.cols() as u32, image.rows() as u32);
    let bytes = image.data_bytes()?;
    let jpeg = format == image::ImageFormat::Jpeg;
    let (data, color): (Vec<u8>, image::ExtendedColorType) = match image.channels() {
        1 => (bytes.to_vec(), image::ExtendedColorType::L8),
        // BGR to RGB (for JPEG, BGRA too: it has no alpha).
        c @ 3 | c @ 4 if c == 3 || jpeg => (
            bytes
                .chunks_exact(c as usize)
                .flat_map(|p| [p[2], p[1], p[0]])
                .collect(),
            image::ExtendedColorType::Rgb8,
        ),
        4 => (
            bytes
                .chunks_exact(4)
                .flat_map(|p| [p[2], p[1], p[0], p[3]])
                .collect(),
            image::ExtendedColorType::Rgba8,
        ),
        c => {
            return Err(err(format!(
                "an image of {c} channels (expected 1, 3 or 4)"
            )));
        }
    };
    let tmp = path.with_extension(format!("tmp.{ext}"));
    let written = std::fs::File::create(&tmp)
        .map_err(|e| e.to_string())
        .and_then(|f| {
            let mut out = std::io::BufWriter::new(f);
            let encoded = if jpeg {
                image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 95)
                    .write_image(&data, w, h, color)
            } else {
                image::write_buffer_with_format(&mut out, &data, w, h, color, format)
            };
            encoded.map_err(|e| format!("cannot encode the image: {e}"))?;
            std::io::Write::flush(&mut out).map_err(|e| e.to_string())
        });
    if let Err(m) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(err(m));
    }
    std::fs::rename(&tmp, path).map_err(|e| err(e.to_string()))
}

/// Reads every image of a folder (name order) as grey.
pub fn read_folder_grey(dir: &Path) -> Result<Vec<(String, Mat)>, TrackingError> {
    let src = ImageFolder::new(dir, 30.0)?;
    src.files
        .iter()
        .map(|p| {
            let name = p
                .file_name()
                .map_or(p.display().to_string(), |f| f.to_string_lossy().to_string());
            Ok((name, read_image_grey(p)?))
        })
        .collect()
}

/// Printable images: one marker of `dictionary` (with a one-cell white quiet zone) at
/// `pixels` per side, or a ChArUco board.
pub fn marker_image(dictionary: &str, id: u32, pixels: i32) -> Result<Mat, TrackingError> {
    let dict = crate::detect::dictionary(dictionary)?;
    let cells = dict.marker_size() + 2;
    let inner = (pixels * cells) / (cells + 2);
    let mut m = Mat::default();
    opencv::aruco::draw_marker(&dict, id as i32, inner, &mut m, 1)?;
    let pad = (pixels - inner) / 2;
    let mut out = Mat::default();
    opencv::core::copy_make_border(
        &m,
        &mut out,
        pad,
        pixels - inner - pad,
        pad,
        pixels - inner - pad,
        opencv::core::BORDER_CONSTANT,
        opencv::core::Scalar::all(255.0),
    )?;
    Ok(out)
}

/// A ChArUco board image of `squares_x × squares_y` squares, `pixels_per_square` each, with a
/// white margin of half a square.
pub fn charuco_image(
    dictionary: &str,
    squares_x: u32,
    squares_y: u32,
    square: f64,
    marker: f64,
    pixels_per_square: i32,
) -> Result<Mat, TrackingError> {
    let dict = crate::detect::dictionary(dictionary)?;
    let mut board = opencv::aruco::CharucoBoard::create(
        squares_x as i32,
        squares_y as i32,
        square as f32,
        marker as f32,
        &dict,
    )?;
    let margin = pixels_per_square / 2;
    let size = opencv::core::Size::new(
        squares_x as i32 * pixels_per_square + 2 * margin,
        squares_y as i32 * pixels_per_square + 2 * margin,
    );
    let mut img = Mat::default();
    board.draw(size, &mut img, margin, 1)?;
    Ok(img)
}

/// A printable image of a board (any layout of markers in one plane; a ChArUco board with its
/// chessboard squares) at `pixels_per_m`, with a white margin of a tenth of its larger side.
pub fn board_image(
    dictionary: &str,
    spec: &rpar_core::tracking::BoardSpec,
    pixels_per_m: f64,
) -> Result<Mat, TrackingError> {
    use rpar_core::tracking::BoardLayout;
    if let BoardLayout::Charuco {
        squares_x,
        squares_y,
        square,
        marker,
        first_id: 0,
    } = &spec.layout
    {
        let px = (square * pixels_per_m).round() as i32;
        return charuco_image(dictionary, *squares_x, *squares_y, *square, *marker, px);
    }
    let g = spec
        .geometry("board")
        .map_err(|e| TrackingError::Invalid(e.to_string()))?;
    if g.markers
        .iter()
        .flat_map(|m| m.corners)
        .any(|c| c[2].abs() > 1e-9)
    {
        return Err(TrackingError::Invalid(format!(
            "board {}: only a board whose markers lie in its z = 0 plane can be printed",
            spec.id
        )));
    }
    let dict = crate::detect::dictionary(dictionary)?;
    let obj: opencv::core::Vector<opencv::core::Vector<opencv::core::Point3f>> = g
        .markers
        .iter()
        .map(|m| {
            m.corners
                .iter()
                .map(|c| opencv::core::Point3f::new(c[0] as f32, c[1] as f32, 0.0))
                .collect()
        })
        .collect();
    let ids: opencv::core::Vector<i32> = g.markers.iter().map(|m| m.id as i32).collect();
    let board = opencv::aruco::Board::create(&obj, &dict, &ids)?;
    let [a, _, c, _] = g.outline();
    let (w, h) = ((c[0] - a[0]).abs(), (c[1] - a[1]).abs());
    let margin = (0.1 * w.max(h) * pixels_per_m).round() as i32;
    let size = opencv::core::Size::new(
        (w * pixels_per_m).round() as i32 + 2 * margin,
        (h * pixels_per_m).round() as i32 + 2 * margin,
    );
    let mut img = Mat::default();
    opencv::aruco::draw_planar_board(&board, size, &mut img, margin, 1)?;
    Ok(img)
}
