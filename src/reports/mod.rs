//! Reports of a finished run: JUnit XML and a Markdown summary for CI systems, and the HTML
//! page people look at (`report.html`).

pub mod html;
mod junit;
mod summary;

pub use junit::junit;
pub use summary::summary;

/// Escapes text for XML and HTML, in content and in attribute values. Control characters
/// other than tab and line breaks become spaces: XML 1.0 cannot hold them at all.
fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c if (c as u32) < 0x20 && !matches!(c, '\t' | '\n' | '\r') => out.push(' '),
            c => out.push(c),
        }
    }
    out
}
