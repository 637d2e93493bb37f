//! The success@1..5 chart as inline SVG: one bar per number of tasks in a row, its value
//! written on it, the baseline's as an outline beside it when there is one.

use std::fmt::Write as _;

/// Okabe-Ito blue: distinguishable for every common colour-vision deficiency.
const BAR: &str = "#0072B2";
/// Okabe-Ito orange, for the baseline.
const BASELINE: &str = "#E69F00";

/// The chart of `rates` (success@1..5, 0-1), with `baseline`'s beside each bar.
pub fn success_chart(rates: &[f64; 5], baseline: Option<&[f64; 5]>) -> String {
    let (w, h) = (360.0, 200.0);
    let (left, bottom, top) = (36.0, 28.0, 20.0);
    let plot_h = h - bottom - top;
    let slot = (w - left - 8.0) / 5.0;
    let bar_w = if baseline.is_some() {
        slot * 0.36
    } else {
        slot * 0.6
    };
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg class="chart" viewBox="0 0 {w} {h}" role="img" aria-labelledby="chart-title" xmlns="http://www.w3.org/2000/svg"><title id="chart-title">Chains with at least k tasks done in a row, k = 1 to 5</title>"#
    );
    // Grid lines at 0, 25, 50, 75 and 100 %.
    for q in 0..=4 {
        let y = top + plot_h * (1.0 - q as f64 / 4.0);
        let _ = write!(
            s,
            r##"<line x1="{left}" x2="{}" y1="{y:.1}" y2="{y:.1}" stroke="#ccc" stroke-width="0.5"/><text x="{}" y="{:.1}" font-size="9" text-anchor="end" fill="#444">{}%</text>"##,
            w - 4.0,
            left - 4.0,
            y + 3.0,
            q * 25
        );
    }
    for (k, rate) in rates.iter().enumerate() {
        let x0 = left
            + slot * k as f64
            + (slot - bar_w * if baseline.is_some() { 2.1 } else { 1.0 }) / 2.0;
        let bh = plot_h * rate.clamp(0.0, 1.0);
        let y = top + plot_h - bh;
        let _ = write!(
            s,
            r#"<rect class="bar" data-k="{}" data-rate="{rate}" x="{x0:.1}" y="{y:.1}" width="{bar_w:.1}" height="{bh:.1}" fill="{BAR}"><title>{} in a row: {:.1}%</title></rect>"#,
            k + 1,
            k + 1,
            rate * 100.0
        );
        let _ = write!(
            s,
            r##"<text x="{:.1}" y="{:.1}" font-size="9" text-anchor="middle" fill="#111">{:.1}</text>"##,
            x0 + bar_w / 2.0,
            (y - 3.0).max(9.0),
            rate * 100.0
        );
        if let Some(b) = baseline {
            let brate = b[k];
            let bx = x0 + bar_w * 1.1;
            let bbh = plot_h * brate.clamp(0.0, 1.0);
            let by = top + plot_h - bbh;
            let _ = write!(
                s,
                r#"<rect class="baseline-bar" data-k="{}" data-rate="{brate}" x="{bx:.1}" y="{by:.1}" width="{bar_w:.1}" height="{bbh:.1}" fill="none" stroke="{BASELINE}" stroke-width="2"><title>baseline, {} in a row: {:.1}%</title></rect>"#,
                k + 1,
                k + 1,
                brate * 100.0
            );
        }
        let _ = write!(
            s,
            r##"<text x="{:.1}" y="{:.1}" font-size="10" text-anchor="middle" fill="#111">{}</text>"##,
            left + slot * k as f64 + slot / 2.0,
            h - bottom + 14.0,
            k + 1
        );
    }
    let _ = write!(
        s,
        r##"<text x="{:.1}" y="{:.1}" font-size="9" text-anchor="middle" fill="#444">tasks in a row</text></svg>"##,
        left + (w - left) / 2.0,
        h - 4.0
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_bar_per_k_with_its_rate() {
        let svg = success_chart(&[1.0, 0.9, 0.5, 0.25, 0.0], None);
        assert_eq!(svg.matches(r#"class="bar""#).count(), 5);
        assert!(svg.contains(r#"data-k="3" data-rate="0.5""#));
        assert!(!svg.contains("baseline-bar"));
        let svg = success_chart(&[1.0; 5], Some(&[0.5; 5]));
        assert_eq!(svg.matches(r#"class="baseline-bar""#).count(), 5);
    }
}
