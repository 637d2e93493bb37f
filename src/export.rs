//! What a person looks at: a recording's camera images side by side, labelled with the step,
//! the subtask, its instruction and how it ended, as PNG frames or an animated GIF.

use std::path::Path;

use anyhow::{bail, Context, Result};
use font8x8::UnicodeFonts;
use image::{Rgb, RgbImage};
use serde_json::Value;

use crate::replay::Recording;

const MARGIN: u32 = 4;
const LINE: u32 = 10;
const TEXT_LINES: u32 = 3;

/// Draws `text` with the 8x8 bitmap font at (x, y), clipped to the image.
pub(crate) fn draw_text(img: &mut RgbImage, x: u32, y: u32, text: &str, color: Rgb<u8>) {
    for (i, c) in text.chars().enumerate() {
        let glyph = font8x8::BASIC_FONTS
            .get(c)
            .or_else(|| font8x8::BASIC_FONTS.get('?'))
            .unwrap_or([0; 8]);
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8 {
                if bits & (1 << col) != 0 {
                    let (px, py) = (x + i as u32 * 8 + col, y + row as u32);
                    if px < img.width() && py < img.height() {
                        img.put_pixel(px, py, color);
                    }
                }
            }
        }
    }
}

/// What the labels say at one step.
struct Label {
    subtask: String,
    instruction: String,
    outcome: String,
}

fn label_at(events: &[Value], instructions: &[Value], step: u64, total: usize) -> Label {
    let at = |v: &Value| v["step"].as_u64().unwrap_or(0);
    let current = instructions.iter().rev().find(|v| at(v) <= step);
    let (subtask, instruction) = match current {
        Some(v) => (
            format!(
                "subtask {}/{} {}",
                v["subtask"].as_u64().unwrap_or(0) + 1,
                total,
                v["task"].as_str().unwrap_or("")
            ),
            v["instruction"].as_str().unwrap_or("").to_string(),
        ),
        None => (String::new(), String::new()),
    };
    let ended = events.iter().rev().find(|v| {
        at(v) <= step && matches!(v["event"].as_str(), Some("succeeded") | Some("failed"))
    });
    let outcome = match ended {
        Some(v) => format!(
            "{} {}{}",
            v["task"].as_str().unwrap_or(""),
            v["event"].as_str().unwrap_or(""),
            v["reason"]
                .as_str()
                .map(|r| format!(": {r}"))
                .unwrap_or_default()
        ),
        None => "running".to_string(),
    };
    Label {
        subtask,
        instruction,
        outcome,
    }
}

/// The labelled frames of a recording, every `every`-th step: the first camera (static) at full
/// size, the others scaled to its height beside it, three lines of text below.
pub fn frames(rec: &Recording, every: usize) -> Result<Vec<RgbImage>> {
    let names = rec.cameras();
    let mut cams: Vec<Vec<(u32, u32, Vec<u8>)>> = Vec::new();
    // The scene's fixed camera first, as the renderer orders them.
    let mut order = names.clone();
    order.sort_by_key(|n| (n != "static", n.clone()));
    for n in &order {
        cams.push(rec.images(n)?);
    }
    let Some(first) = cams.first() else {
        bail!(
            "{}: the recording holds no camera images",
            rec.path.display()
        );
    };
    let n = first.len();
    let height = first.first().map(|f| f.1).unwrap_or(0);
    let widths: Vec<u32> = cams
        .iter()
        .map(|c| {
            c.first()
                .map(|(w, h, _)| (w * height).div_ceil((*h).max(1)))
                .unwrap_or(0)
        })
        .collect();
    let width = widths.iter().sum::<u32>() + MARGIN * (widths.len() as u32 + 1);
    let total = rec.meta.chain.as_ref().map(|c| c.tasks.len()).unwrap_or(0);
    let mut out = Vec::new();
    for step in (0..n).step_by(every.max(1)) {
        let mut img = RgbImage::from_pixel(
            width.max(40 * 8 + 2 * MARGIN),
            height + 2 * MARGIN + TEXT_LINES * LINE + MARGIN,
            Rgb([24, 24, 24]),
        );
        let mut x = MARGIN;
        for (c, w) in cams.iter().zip(&widths) {
            let Some((cw, ch, rgb)) = c.get(step) else {
                continue;
            };
            let src = RgbImage::from_raw(*cw, *ch, rgb.clone())
                .context("a camera image does not match its size")?;
            let scaled = if *ch == height {
                src
            } else {
                image::imageops::resize(&src, *w, height, image::imageops::FilterType::Nearest)
            };
            image::imageops::overlay(&mut img, &scaled, x as i64, MARGIN as i64);
            x += w + MARGIN;
        }
        let l = label_at(&rec.events, &rec.instructions, step as u64, total);
        let y = height + 2 * MARGIN;
        let white = Rgb([240, 240, 240]);
        draw_text(
            &mut img,
            MARGIN,
            y,
            &format!("step {step}  {}", l.subtask),
            white,
        );
        draw_text(
            &mut img,
            MARGIN,
            y + LINE,
            &l.instruction,
            Rgb([200, 220, 255]),
        );
        let color = if l.outcome.contains("failed") {
            Rgb([255, 110, 110])
        } else if l.outcome.contains("succeeded") {
            Rgb([120, 230, 120])
        } else {
            white
        };
        draw_text(&mut img, MARGIN, y + 2 * LINE, &l.outcome, color);
        out.push(img);
    }
    Ok(out)
}

/// Writes the frames as `DIR/frame_00000.png`, ...
pub fn write_frames(frames: &[RgbImage], dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    for (i, f) in frames.iter().enumerate() {
        let path = dir.join(format!("frame_{i:05}.png"));
        crate::files::write_atomically(&path, |w| {
            let mut buf = std::io::Cursor::new(Vec::new());
            f.write_to(&mut buf, image::ImageFormat::Png)?;
            w.write_all(buf.get_ref())?;
            Ok(())
        })?;
    }
    Ok(())
}

/// Writes the frames as an animated GIF playing at `fps`.
pub fn write_gif(frames: &[RgbImage], path: &Path, fps: u32) -> Result<()> {
    crate::files::write_atomically(path, |w| {
        let mut enc = image::codecs::gif::GifEncoder::new_with_speed(w, 20);
        enc.set_repeat(image::codecs::gif::Repeat::Infinite)?;
        let delay = image::Delay::from_numer_denom_ms(1000, fps.max(1));
        for f in frames {
            let rgba = image::DynamicImage::ImageRgb8(f.clone()).to_rgba8();
            enc.encode_frame(image::Frame::from_parts(rgba, 0, 0, delay))?;
        }
        Ok(())
    })
}
