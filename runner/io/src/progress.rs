//! The one progress bar style of the long-running commands (`dataset`, `eval`): on stderr,
//! so stdout stays for results, and hidden under `--quiet`.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A bar over `frames` frames, drawn on stderr when `on`, else hidden.
pub fn frame_bar(on: bool, frames: usize) -> ProgressBar {
    let bar = if on {
        ProgressBar::with_draw_target(Some(frames as u64), ProgressDrawTarget::stderr())
    } else {
        ProgressBar::hidden()
    };
    // A constant template: parsing it cannot fail, so the fallback is never taken.
    let style = ProgressStyle::with_template(
        "{elapsed_precise} [{bar:40}] {pos}/{len} frames ({per_sec}, eta {eta})",
    )
    .unwrap_or_else(|_| ProgressStyle::default_bar())
    .progress_chars("=> ");
    bar.set_style(style);
    bar
}
