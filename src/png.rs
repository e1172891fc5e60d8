//! PNG encoding of RGBA pixels (through Bevy's image support), for screenshots and plots.

use bevy::asset::RenderAssetUsages;
use bevy::image::Image;
use bevy::render::render_resource::{Extent3d, TextureDimension, TextureFormat};

/// Encodes an image as PNG bytes.
pub fn encode_image(image: Image) -> Result<Vec<u8>, crate::ImageError> {
    let rgba = image
        .try_into_dynamic()
        .map_err(|e| crate::ImageError::Encode(e.to_string()))?
        .to_rgba8();
    let mut png = Vec::new();
    let format = bevy::image::ImageFormat::Png
        .as_image_crate_format()
        .ok_or_else(|| crate::ImageError::Encode("no PNG encoder".into()))?;
    rgba.write_to(&mut std::io::Cursor::new(&mut png), format)
        .map_err(|e| crate::ImageError::Encode(e.to_string()))?;
    Ok(png)
}

/// Encodes 8-bit RGB pixels (row-major) as PNG bytes.
pub fn encode_rgb(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>, crate::ImageError> {
    let rgba: Vec<u8> = rgb
        .chunks_exact(3)
        .flat_map(|p| [p[0], p[1], p[2], 255])
        .collect();
    let image = Image::new(
        Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        rgba,
        TextureFormat::Rgba8UnormSrgb,
        RenderAssetUsages::MAIN_WORLD,
    );
    encode_image(image)
}
