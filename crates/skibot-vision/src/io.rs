//! Reading camera images: PNG or JPEG, the format told by the content, not the name; the
//! image's size bounded before it is decoded.

use std::io::Cursor;
use std::path::Path;

use crate::render::Image;

/// Largest width or height read, px.
pub const MAX_SIDE: u32 = 8192;

/// Most memory a decoder may take, bytes.
pub const MAX_ALLOC: u64 = 256 << 20;
/// The largest image file read, bytes (an 8192 px square PNG or JPEG is well under it).
pub const MAX_FILE_BYTES: u64 = 256 << 20;

/// Decodes PNG or JPEG bytes into an RGB image.
pub fn decode(bytes: &[u8]) -> Result<Image, String> {
    let mut reader = image::io::Reader::new(Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| e.to_string())?;
    let mut limits = image::io::Limits::default();
    limits.max_image_width = Some(MAX_SIDE);
    limits.max_image_height = Some(MAX_SIDE);
    limits.max_alloc = Some(MAX_ALLOC);
    reader.limits(limits);
    let img = reader.decode().map_err(|e| e.to_string())?.to_rgb8();
    Ok(Image {
        width: img.width() as usize,
        height: img.height() as usize,
        rgb: img.pixels().map(|p| p.0).collect(),
    })
}

/// Reads and decodes an image file.
pub fn read(path: &Path) -> Result<Image, String> {
    let bytes = skibot_check::read_bounded(path, MAX_FILE_BYTES).map_err(|e| e.to_string())?;
    decode(&bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn garbage_and_oversized_headers_are_refused() {
        assert!(decode(b"").is_err());
        assert!(decode(b"\x89PNG\r\n\x1a\n").is_err());
        // a PNG header that claims 100000 x 100000 px
        let mut png = b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR".to_vec();
        png.extend_from_slice(&100_000u32.to_be_bytes());
        png.extend_from_slice(&100_000u32.to_be_bytes());
        png.extend_from_slice(&[8, 2, 0, 0, 0, 0, 0, 0, 0]);
        assert!(decode(&png).is_err());
    }
}
