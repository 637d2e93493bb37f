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
    frames_from(rec, 0, every, true)
}

/// Like [`frames`], from control step `from` on (a failed subtask, for the HTML report); with
/// `same_height` false every camera keeps its own size (a small gripper camera scaled up to
/// the static one's height is most of an animation's bytes).
pub fn frames_from(
    rec: &Recording,
    from: usize,
    every: usize,
    same_height: bool,
) -> Result<Vec<RgbImage>> {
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
    let height = if same_height {
        first.first().map(|f| f.1).unwrap_or(0)
    } else {
        cams.iter()
            .filter_map(|c| c.first().map(|f| f.1))
            .max()
            .unwrap_or(0)
    };
    let widths: Vec<u32> = cams
        .iter()
        .map(|c| {
            c.first()
                .map(|(w, h, _)| {
                    if same_height {
                        (w * height).div_ceil((*h).max(1))
                    } else {
                        *w
                    }
                })
                .unwrap_or(0)
        })
        .collect();
    let width = widths.iter().sum::<u32>() + MARGIN * (widths.len() as u32 + 1);
    let total = rec.meta.chain.as_ref().map(|c| c.tasks.len()).unwrap_or(0);
    let steps: Vec<usize> = (from..n).step_by(every.max(1)).collect();
    let labels: Vec<Label> = steps
        .iter()
        .map(|s| label_at(&rec.events, &rec.instructions, *s as u64, total))
        .collect();
    // Wide enough for the longest label line (at most 52 characters, so that frames stay
    // near the cameras' width; the rest is clipped).
    let chars = labels
        .iter()
        .zip(&steps)
        .flat_map(|(l, s)| {
            [
                format!("step {s}  {}", l.subtask).chars().count(),
                l.instruction.chars().count(),
                l.outcome.chars().count(),
            ]
        })
        .max()
        .unwrap_or(0)
        .clamp(40, 52) as u32;
    let mut out = Vec::new();
    for (step, l) in steps.into_iter().zip(labels) {
        let mut img = RgbImage::from_pixel(
            width.max(chars * 8 + 2 * MARGIN),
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
            let scaled = if *ch == height || !same_height {
                src
            } else {
                image::imageops::resize(&src, *w, height, image::imageops::FilterType::Nearest)
            };
            image::imageops::overlay(&mut img, &scaled, x as i64, MARGIN as i64);
            x += w + MARGIN;
        }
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
    let bytes = gif(frames, fps)?;
    crate::files::write_atomically(path, |w| Ok(w.write_all(&bytes)?))
}

/// The frames as an animated GIF playing at `fps`, looping. One palette for the whole
/// animation, learned from up to eight of its frames, so that a pixel that did not change keeps
/// its colour index and can be left transparent over the previous frame: a camera that sees
/// mostly a still desk then costs a few kB per frame instead of tens (a 120-frame failed
/// subtask went from 5.7 MB, one palette per frame, to well under a megabyte).
pub fn gif(frames: &[RgbImage], fps: u32) -> Result<Vec<u8>> {
    let Some(first) = frames.first() else {
        bail!("an animation needs at least one frame");
    };
    let (w, h) = first.dimensions();
    let (Ok(w16), Ok(h16)) = (u16::try_from(w), u16::try_from(h)) else {
        bail!("frames of {w}x{h} pixels are too large for a GIF");
    };
    if frames.iter().any(|f| f.dimensions() != (w, h)) {
        bail!("the frames of an animation must all be {w}x{h}");
    }
    let picks = frames.len().min(8);
    let mut sample = Vec::with_capacity(picks * (w * h * 4) as usize);
    for k in 0..picks {
        for p in frames[k * frames.len() / picks].pixels() {
            sample.extend_from_slice(&[p[0], p[1], p[2], 255]);
        }
    }
    // 255 colours; index 255 is "unchanged", transparent.
    const UNCHANGED: u8 = 255;
    let quant = color_quant::NeuQuant::new(10, UNCHANGED as usize, &sample);
    let mut palette = quant.color_map_rgb();
    palette.resize(256 * 3, 0);
    let mut out = Vec::new();
    {
        let mut enc = gif::Encoder::new(&mut out, w16, h16, &palette)?;
        enc.set_repeat(gif::Repeat::Infinite)?;
        let delay = (100 / fps.max(1)).clamp(1, u16::MAX as u32) as u16;
        let mut prev: Option<Vec<u8>> = None;
        for f in frames {
            let indices: Vec<u8> = f
                .pixels()
                .map(|p| quant.index_of(&[p[0], p[1], p[2], 255]) as u8)
                .collect();
            let (shown, transparent) = match &prev {
                Some(before) => (
                    indices
                        .iter()
                        .zip(before)
                        .map(|(i, b)| if i == b { UNCHANGED } else { *i })
                        .collect(),
                    Some(UNCHANGED),
                ),
                None => (indices.clone(), None),
            };
            let mut frame = gif::Frame::from_indexed_pixels(w16, h16, shown, transparent);
            frame.delay = delay;
            frame.dispose = gif::DisposalMethod::Keep;
            enc.write_frame(&frame)?;
            prev = Some(indices);
        }
    }
    Ok(out)
}
