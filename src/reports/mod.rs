//! Reports of a finished run: JUnit XML and a Markdown summary for CI systems, and the HTML
//! page people look at (`report.html`).

pub mod html;
mod junit;
mod summary;

pub use junit::junit;
pub use summary::summary;
