//! Writing camera images: PNG colour, `.npy` depth (f32, numpy-readable), 16-bit PNG depth
//! previews.

use std::path::Path;

use anyhow::{Context, Result};
use playtable_render::Frame;

use crate::files::write_atomically;

/// Writes the RGB image as an 8-bit PNG.
pub fn write_rgb_png(path: &Path, f: &Frame) -> Result<()> {
    let img = image::RgbImage::from_raw(f.width, f.height, f.rgb.clone())
        .context("image size mismatch")?;
    write_atomically(path, |w| {
        let mut buf = std::io::Cursor::new(Vec::new());
        img.write_to(&mut buf, image::ImageFormat::Png)?;
        w.write_all(buf.get_ref())?;
        Ok(())
    })
}

/// Writes depth in millimetres as a 16-bit grey PNG (saturating at 65.535 m).
pub fn write_depth_png(path: &Path, f: &Frame) -> Result<()> {
    let mm: Vec<u16> = f
        .depth
        .iter()
        .map(|d| (d * 1000.0).round().clamp(0.0, 65535.0) as u16)
        .collect();
    let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(f.width, f.height, mm)
        .context("image size mismatch")?;
    write_atomically(path, |w| {
        let mut buf = std::io::Cursor::new(Vec::new());
        img.write_to(&mut buf, image::ImageFormat::Png)?;
        w.write_all(buf.get_ref())?;
        Ok(())
    })
}

/// The bytes of a version-1.0 `.npy` file holding a little-endian f32 array of `shape`.
pub fn npy_f32(shape: &[usize], data: &[f32]) -> Vec<u8> {
    let dims = match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {dims}, }}");
    // Magic (6) + version (2) + length (2) + header + newline, padded to 64 bytes.
    let total = 10 + header.len() + 1;
    header.push_str(&" ".repeat(total.next_multiple_of(64) - total));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len() * 4);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Writes depth (H x W, metres) as `.npy`.
pub fn write_depth_npy(path: &Path, f: &Frame) -> Result<()> {
    let bytes = npy_f32(&[f.height as usize, f.width as usize], &f.depth);
    write_atomically(path, |w| Ok(w.write_all(&bytes)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_header_is_aligned_and_parsable() {
        let b = npy_f32(&[2, 3], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(&b[..8], b"\x93NUMPY\x01\x00");
        let hlen = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        let header = std::str::from_utf8(&b[10..10 + hlen]).unwrap();
        assert!(
            header.contains("'shape': (2, 3)") && header.ends_with('\n'),
            "{header}"
        );
        assert_eq!(b.len(), 10 + hlen + 24);
        assert_eq!(
            f32::from_le_bytes([
                b[10 + hlen + 4],
                b[11 + hlen + 4],
                b[12 + hlen + 4],
                b[13 + hlen + 4]
            ]),
            2.0
        );
    }
}
