//! The frames of a dataset folder in the layout `regolith dataset` writes: `rgb/NNNN.png`,
//! `semantic/NNNN.png`, `roughness/NNNN.png` (8-bit grey ids, 255 = no label) and
//! `splits.json` (`train` / `val` / `test` lists of frame ids).

use crate::Task;
use regolith_io::png_io::{read_rgb_png_limited, ReadLimits, RgbImage};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Which frames to evaluate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split {
    Train,
    Val,
    Test,
    /// Every `rgb/*.png`.
    All,
}

impl Split {
    /// Its name (`splits.json` key).
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
            Split::All => "all",
        }
    }

    /// From a name.
    pub fn from_name(s: &str) -> Option<Split> {
        [Split::Train, Split::Val, Split::Test, Split::All]
            .into_iter()
            .find(|x| x.name() == s)
    }
}

/// Largest `splits.json` read.
const MAX_SPLITS_BYTES: u64 = 16 << 20;
/// Most frames listed.
pub const MAX_FRAMES: usize = 1_000_000;

/// The frame file stems (`NNNN`) of `split` in `data`, sorted, and the split actually used.
/// `None` picks `test` when `splits.json` exists, else every frame in `rgb/`.
pub fn list_frames(data: &Path, split: Option<Split>) -> Result<(Vec<String>, Split), String> {
    let rgb = data.join("rgb");
    if !rgb.is_dir() {
        return Err(format!(
            "--data {}: no rgb/ folder (expected the layout regolith dataset writes)",
            data.display()
        ));
    }
    let splits = data.join("splits.json");
    let split = split.unwrap_or(if splits.is_file() {
        Split::Test
    } else {
        Split::All
    });
    let names = if split == Split::All {
        let mut names = Vec::new();
        let entries =
            std::fs::read_dir(&rgb).map_err(|e| format!("{}: cannot list: {e}", rgb.display()))?;
        for e in entries {
            let e = e.map_err(|e| format!("{}: cannot list: {e}", rgb.display()))?;
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(stem) = name.strip_suffix(".png") {
                if !stem.starts_with('.') {
                    names.push(stem.to_string());
                }
            }
            if names.len() > MAX_FRAMES {
                return Err(format!("{}: more than {MAX_FRAMES} frames", rgb.display()));
            }
        }
        names.sort();
        names
    } else {
        let v = regolith_io::json::read_json(&splits, MAX_SPLITS_BYTES).map_err(|e| {
            if splits.exists() {
                e.to_string()
            } else {
                format!(
                    "--split {}: {} does not exist (use --split all)",
                    split.name(),
                    splits.display()
                )
            }
        })?;
        let ids = v
            .get(split.name())
            .and_then(Value::as_array)
            .ok_or_else(|| {
                format!(
                    "{}: no \"{}\" list of frame ids",
                    splits.display(),
                    split.name()
                )
            })?;
        let mut names = Vec::with_capacity(ids.len().min(MAX_FRAMES));
        for id in ids.iter().take(MAX_FRAMES + 1) {
            let n = id.as_u64().filter(|&n| n < 1 << 32).ok_or_else(|| {
                format!(
                    "{}: \"{}\" holds {id}, not a frame id",
                    splits.display(),
                    split.name()
                )
            })?;
            names.push(format!("{n:04}"));
        }
        if names.len() > MAX_FRAMES {
            return Err(format!(
                "{}: more than {MAX_FRAMES} frames",
                splits.display()
            ));
        }
        names
    };
    if names.is_empty() {
        return Err(format!(
            "--data {}: the {} split has no frames",
            data.display(),
            split.name()
        ));
    }
    Ok((names, split))
}

/// Path of frame `name`'s RGB image.
pub fn rgb_path(data: &Path, name: &str) -> PathBuf {
    data.join("rgb").join(format!("{name}.png"))
}

/// Path of frame `name`'s label image for `task`.
pub fn label_path(data: &Path, task: Task, name: &str) -> PathBuf {
    data.join(task.name()).join(format!("{name}.png"))
}

/// Reads frame `name`'s RGB image, which must be `width x height`.
pub fn read_rgb(data: &Path, name: &str, width: usize, height: usize) -> Result<RgbImage, String> {
    let p = rgb_path(data, name);
    read_rgb_png_limited(&p, &ReadLimits::expecting(width, height)).map_err(|e| e.to_string())
}

/// Checks the headers of every frame's RGB and label images (without decoding pixels): each
/// must exist (labels may be missing) and be `width x height`, so a bad frame is reported
/// before anything is evaluated or written.
pub fn check_frames(
    data: &Path,
    names: &[String],
    tasks: &[Task],
    width: usize,
    height: usize,
) -> Result<(), String> {
    for name in names {
        let p = rgb_path(data, name);
        let (w, h) = png_size(&p)?.ok_or_else(|| format!("{}: does not exist", p.display()))?;
        if (w, h) != (width, height) {
            return Err(format!(
                "{}: RGB image is {w}x{h}, the first frame is {width}x{height}",
                p.display()
            ));
        }
        for &t in tasks {
            let p = label_path(data, t, name);
            if let Some((w, h)) = png_size(&p)? {
                if (w, h) != (width, height) {
                    return Err(format!(
                        "{}: label image is {w}x{h}, the frame is {width}x{height}",
                        p.display()
                    ));
                }
            }
        }
    }
    Ok(())
}

/// A PNG's width and height from its header; `None` if the file does not exist.
fn png_size(path: &Path) -> Result<Option<(usize, usize)>, String> {
    if !path.exists() {
        return Ok(None);
    }
    regolith_io::png_io::read_png_size(path, &ReadLimits::default())
        .map(Some)
        .map_err(|e| e.to_string())
}

/// Reads an 8-bit grey label PNG of exactly `width x height`; `Ok(None)` if the file does
/// not exist. The header is checked before the pixels are decoded.
pub fn read_labels(path: &Path, width: usize, height: usize) -> Result<Option<Vec<u8>>, String> {
    if !path.exists() {
        return Ok(None);
    }
    regolith_io::png_io::read_gray8_png_limited(path, &ReadLimits::expecting(width, height))
        .map(Some)
        .map_err(|e| e.to_string())
}
