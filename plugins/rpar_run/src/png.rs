//! PNG encoding through the `image` crate: plots (RGB pixels) here, and the app's screenshots
//! (RGBA) through [`encode_rgba`].

use crate::ImageError;

/// Encodes 8-bit RGB pixels (row-major) as PNG bytes, as RGBA (opaque), the format the app's
/// screenshots write. Straight to the `image` crate's encoder: through a Bevy `Image`, the
/// conversions and copies were half of a plot's time in the test build.
pub fn encode_rgb(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>, ImageError> {
    let mut rgba = vec![255u8; rgb.len() / 3 * 4];
    for (out, p) in rgba.chunks_exact_mut(4).zip(rgb.chunks_exact(3)) {
        out[..3].copy_from_slice(p);
    }
    let image = image::RgbaImage::from_raw(width, height, rgba).ok_or_else(|| {
        ImageError::Encode(format!(
            "{} bytes of RGB are not a {width} × {height} image",
            rgb.len()
        ))
    })?;
    encode_rgba(&image)
}

/// The PNG file of RGBA pixels.
pub fn encode_rgba(rgba: &image::RgbaImage) -> Result<Vec<u8>, ImageError> {
    let mut png = Vec::new();
    rgba.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| ImageError::Encode(e.to_string()))?;
    Ok(png)
}
