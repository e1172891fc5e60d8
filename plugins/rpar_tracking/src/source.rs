//! Frame sources behind one trait: a V4L2 camera, a video file, a folder of images, and the
//! synthetic camera (`crate::synthetic`).

use std::path::{Path, PathBuf};

use opencv::core::Mat;
use opencv::imgcodecs;
use opencv::prelude::*;
use opencv::videoio::{self, VideoCapture};
use rpar_core::pose::Pose;

use crate::TrackingError;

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

/// A V4L2 camera or a video file through `videoio`.
pub struct CaptureSource {
    cap: VideoCapture,
    size: (u32, u32),
    fps: f64,
    index: usize,
    name: String,
}

impl CaptureSource {
    /// A camera by index or device path, asking for a resolution and frame rate.
    pub fn camera(device: &str, width: u32, height: u32, fps: f64) -> Result<Self, TrackingError> {
        let mut cap = match device.parse::<i32>() {
            Ok(i) => VideoCapture::new(i, videoio::CAP_V4L2)?,
            Err(_) => VideoCapture::from_file(device, videoio::CAP_V4L2)?,
        };
        if !cap.is_opened()? {
            return Err(TrackingError::File {
                path: device.to_string(),
                message: "cannot open the camera (is it connected, and readable by this user?)"
                    .into(),
            });
        }
        cap.set(videoio::CAP_PROP_FRAME_WIDTH, f64::from(width))?;
        cap.set(videoio::CAP_PROP_FRAME_HEIGHT, f64::from(height))?;
        cap.set(videoio::CAP_PROP_FPS, fps)?;
        Self::finish(cap, device)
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
        let cap = VideoCapture::from_file(&name, videoio::CAP_ANY)?;
        if !cap.is_opened()? {
            return Err(TrackingError::File {
                path: name,
                message: "cannot decode this video".into(),
            });
        }
        Self::finish(cap, &name)
    }

    fn finish(cap: VideoCapture, name: &str) -> Result<Self, TrackingError> {
        let w = cap.get(videoio::CAP_PROP_FRAME_WIDTH)? as u32;
        let h = cap.get(videoio::CAP_PROP_FRAME_HEIGHT)? as u32;
        let fps = cap.get(videoio::CAP_PROP_FPS)?;
        Ok(Self {
            cap,
            size: (w, h),
            fps: if fps > 0.0 { fps } else { 30.0 },
            index: 0,
            name: name.to_string(),
        })
    }
}

impl FrameSource for CaptureSource {
    fn next_frame(&mut self) -> Result<Option<Frame>, TrackingError> {
        let mut m = Mat::default();
        if !self.cap.read(&mut m)? || m.empty() {
            return Ok(None);
        }
        let f = Frame {
            image: m,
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
        let img = imgcodecs::imread(first.display().to_string(), imgcodecs::IMREAD_UNCHANGED)?;
        if img.empty() {
            return Err(TrackingError::File {
                path: first.display().to_string(),
                message: "cannot decode this image".into(),
            });
        }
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
        let image = imgcodecs::imread(&name, imgcodecs::IMREAD_UNCHANGED)?;
        if image.empty() {
            return Err(TrackingError::File {
                path: name,
                message: "cannot decode this image".into(),
            });
        }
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

/// Writes an image atomically (temporary file, then rename); the format follows the extension.
pub fn save_image(path: &Path, image: &Mat) -> Result<(), TrackingError> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("png");
    let tmp = path.with_extension(format!("tmp.{ext}"));
    let err = |m: String| TrackingError::File {
        path: path.display().to_string(),
        message: m,
    };
    if !imgcodecs::imwrite(
        tmp.display().to_string(),
        image,
        &opencv::core::Vector::new(),
    )? {
        return Err(err("cannot encode the image".into()));
    }
    std::fs::rename(&tmp, path).map_err(|e| err(e.to_string()))
}

/// Reads every image of a folder (name order) as grey.
pub fn read_folder_grey(dir: &Path) -> Result<Vec<(String, Mat)>, TrackingError> {
    let mut src = ImageFolder::new(dir, 30.0)?;
    let mut out = Vec::new();
    while let Some(f) = src.next_frame()? {
        let grey = if f.image.channels() == 1 {
            f.image
        } else {
            let mut g = Mat::default();
            opencv::imgproc::cvt_color(&f.image, &mut g, opencv::imgproc::COLOR_BGR2GRAY, 0)?;
            g
        };
        out.push((f.name, grey));
    }
    Ok(out)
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
