//! Range checks of the `regolith` command's options, so that every refusal names the option,
//! the value and the real limit (the core's, or what the host code can hold), and happens
//! before anything is read, rendered or created.

use regolith_core::backproject::MAX_COORD_MM;
use regolith_core::camera::MAX_DIMENSION;
use regolith_core::class_veto::ClassVeto;
use regolith_core::cost::Cost;
use regolith_core::downscale::MAX_FACTOR;
use regolith_core::grid::{Aggregation, GridConfig, MAX_CELLS};
use regolith_core::normals::{NormalConfig, MAX_RADIUS};
use regolith_core::slope_cost::SlopeCostParams;
use regolith_core::source_veto::Veto;
use regolith_io::camera_file::CameraFile;
use std::path::{Component, Path, PathBuf};

/// Largest grid cells per side: the core holds at most [`MAX_CELLS`] cells and the grid is
/// square.
pub const MAX_GRID_SIDE_CELLS: usize = 2048;
const _: () = assert!(MAX_GRID_SIDE_CELLS * MAX_GRID_SIDE_CELLS == MAX_CELLS);

/// The core's grid resolution is a `u16` of millimetres.
pub const MAX_RESOLUTION_MM: f64 = u16::MAX as f64;

/// How far `grid_m / resolution_m` (in cells) and `resolution_m` (in mm) may be from a whole
/// number: far below any resolution a user means, far above f64 rounding of decimal input.
const WHOLE_TOLERANCE: f64 = 1e-6;

/// One binary angle unit (`2^32` per turn), degrees.
const ANGLE_LSB_DEG: f64 = 360.0 / 4_294_967_296.0;

/// Parses a finite f64 in `lo..=hi` (a clap value parser; clap adds the option and value).
pub fn f64_in(s: &str, lo: f64, hi: f64) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("not a number; allowed {lo}..={hi}"))?;
    if !v.is_finite() {
        return Err(format!("not a finite number; allowed {lo}..={hi}"));
    }
    if !(lo..=hi).contains(&v) {
        return Err(format!("{v:?} is not in {lo}..={hi}"));
    }
    Ok(v)
}

/// `--w-semantic`: `w_S` of `c_A = w_S c_sem + (1 - w_S) c_rough`, `0..=1`.
pub fn parse_weight(s: &str) -> Result<f64, String> {
    f64_in(s, 0.0, 1.0)
}

/// `--t-soft-deg`, `--t-deg`: `0..=90` here; the order is checked by [`slope_cost`].
pub fn parse_threshold_deg(s: &str) -> Result<f64, String> {
    f64_in(s, 0.0, 90.0)
}

/// `--grid-m`: metres, up to the core's whole span of coordinates.
pub fn parse_grid_m(s: &str) -> Result<f64, String> {
    f64_in(s, 0.001, 2.0 * MAX_COORD_MM as f64 / 1000.0)
}

/// `--resolution-m`: the core's `u16` of millimetres.
pub fn parse_resolution_m(s: &str) -> Result<f64, String> {
    f64_in(s, 0.001, MAX_RESOLUTION_MM / 1000.0)
}

/// Largest `--noise-mm-at-1m`: beyond a metre at 1 m every depth of the sample scene is noise.
pub const MAX_NOISE_MM_AT_1M: f64 = 1000.0;

/// `--noise-mm-at-1m`.
pub fn parse_noise_mm_at_1m(s: &str) -> Result<f64, String> {
    f64_in(s, 0.0, MAX_NOISE_MM_AT_1M)
}

/// The normal-window configuration, with the range of `--min-neighbours` that the smallest
/// radius allows (`radius` is range-checked by clap). `unit_depth_mm` 0 is the fixed window
/// of `radius`; otherwise the depth-adaptive window from `min_radius` (default: the core's,
/// at most `radius`) to `radius`. Unset `min_neighbours`: more than half the smallest window.
pub fn normal_config(
    radius: u8,
    min_neighbours: Option<u16>,
    unit_depth_mm: u16,
    min_radius: Option<u8>,
) -> Result<NormalConfig, String> {
    if !(1..=MAX_RADIUS).contains(&radius) {
        return Err(format!("--radius {radius}: allowed 1..={MAX_RADIUS}"));
    }
    let min_radius = if unit_depth_mm == 0 {
        radius
    } else {
        let r = min_radius.unwrap_or(NormalConfig::DEFAULT.min_radius_px.min(radius));
        if !(1..=radius).contains(&r) {
            return Err(format!(
                "--min-radius {r}: allowed 1..={radius} (at most --radius)"
            ));
        }
        r
    };
    let side = 2 * min_radius as u16 + 1;
    let window = side * side;
    let c = NormalConfig {
        radius_px: radius,
        min_neighbours: min_neighbours.unwrap_or(window / 2 + 1),
        unit_depth_mm,
        min_radius_px: min_radius,
    };
    if !(3..=window).contains(&c.min_neighbours) {
        return Err(format!(
            "--min-neighbours {}: allowed 3..={window} at the smallest radius {min_radius} (a {side}x{side} window)",
            c.min_neighbours
        ));
    }
    c.validate().map_err(|e| {
        format!(
            "--radius {radius} --min-neighbours {}: {e}",
            c.min_neighbours
        )
    })?;
    Ok(c)
}

/// Equation 1 thresholds: `0 < t_soft < t <= 90` degrees, distinct as binary angles.
pub fn slope_cost(t_soft_deg: f64, t_deg: f64) -> Result<SlopeCostParams, String> {
    if !(t_soft_deg.is_finite() && t_deg.is_finite() && t_soft_deg > 0.0) || t_soft_deg >= t_deg {
        return Err(format!(
            "--t-soft-deg {t_soft_deg:?} --t-deg {t_deg:?}: need 0 < t_soft < t <= 90 deg"
        ));
    }
    if t_deg > 90.0 {
        return Err(format!("--t-deg {t_deg:?}: allowed up to 90 deg"));
    }
    SlopeCostParams::from_degrees(t_soft_deg, t_deg).map_err(|_| {
        format!(
            "--t-soft-deg {t_soft_deg:?} --t-deg {t_deg:?}: need 0 < t_soft < t <= 90 deg at least {ANGLE_LSB_DEG:.1e} deg apart (one binary angle)"
        )
    })
}

/// A grid resolution in metres as the core's whole millimetres (`0.001..=65.535` m); the
/// message starts with the value (the caller adds the option's name).
pub fn resolution_mm(resolution_m: f64) -> Result<u16, String> {
    let max_res_m = MAX_RESOLUTION_MM / 1000.0;
    if !(resolution_m.is_finite() && (0.001..=max_res_m).contains(&resolution_m)) {
        return Err(format!("{resolution_m:?}: allowed 0.001..={max_res_m} m"));
    }
    let res_mm = resolution_m * 1000.0;
    if (res_mm - res_mm.round()).abs() > WHOLE_TOLERANCE {
        return Err(format!(
            "{resolution_m:?}: must be a whole number of millimetres (the core's grid resolution is integer mm), 0.001..={max_res_m} m"
        ));
    }
    Ok(res_mm.round() as u16)
}

/// Largest `--slop-ms` (RGB-depth pairing of `regolith bag` and `regolith ros`).
pub const MAX_SLOP_MS: f64 = 10_000.0;

/// `--slop-ms`: `0..=MAX_SLOP_MS` milliseconds.
pub fn parse_slop_ms(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if !(0.0..=MAX_SLOP_MS).contains(&v) {
        return Err(format!("{v} is outside 0..={MAX_SLOP_MS} ms"));
    }
    Ok(v)
}

/// The square grid of `grid_m` per side at `resolution_m`: the resolution must be whole
/// millimetres and the side a whole number of cells, at most [`MAX_GRID_SIDE_CELLS`].
pub fn grid_config(
    grid_m: f64,
    resolution_m: f64,
    aggregation: Aggregation,
) -> Result<GridConfig, String> {
    let res_mm = f64::from(resolution_mm(resolution_m).map_err(|e| format!("--resolution-m {e}"))?);
    if !(grid_m.is_finite() && grid_m > 0.0) {
        return Err(format!(
            "--grid-m {grid_m:?}: must be a positive number of metres"
        ));
    }
    let cells = grid_m * 1000.0 / res_mm;
    if (cells - cells.round()).abs() > WHOLE_TOLERANCE * cells.max(1.0) {
        return Err(format!(
            "--grid-m {grid_m:?}: not a whole number of {res_mm} mm cells ({cells:.3}); the side must be a multiple of --resolution-m"
        ));
    }
    let cells = cells.round();
    if !(1.0..=MAX_GRID_SIDE_CELLS as f64).contains(&cells) {
        return Err(format!(
            "--grid-m {grid_m:?} at --resolution-m {resolution_m:?}: {cells} cells per side; the core allows 1..={MAX_GRID_SIDE_CELLS} ({MAX_CELLS} cells)"
        ));
    }
    let g = GridConfig {
        cells_x: cells as u16,
        cells_y: cells as u16,
        resolution_mm: res_mm as u16,
        aggregation,
    };
    g.validate().map_err(|e| {
        format!("--grid-m {grid_m:?} --resolution-m {resolution_m:?}: rejected by the core: {e}")
    })?;
    Ok(g)
}

/// A downscale factor for a `width x height` frame: `1..=MAX_FACTOR` and dividing both sides.
pub fn downscale_factor(k: usize, width: usize, height: usize) -> Result<usize, String> {
    if !(1..=MAX_FACTOR).contains(&k) {
        return Err(format!("--downscale {k}: allowed 1..={MAX_FACTOR}"));
    }
    if !width.is_multiple_of(k) || !height.is_multiple_of(k) {
        let fits: Vec<String> = (1..=MAX_FACTOR)
            .filter(|&f| width.is_multiple_of(f) && height.is_multiple_of(f))
            .map(|f| f.to_string())
            .collect();
        return Err(format!(
            "--downscale {k}: must divide both sides of the {width}x{height} frame (factors that do: {})",
            fits.join(", ")
        ));
    }
    Ok(k)
}

/// Checks a camera file's values against what the core accepts (image size, focal lengths,
/// principal point, translation), naming the field, the value and the range.
pub fn check_camera_for_core(cam: &CameraFile) -> Result<(), String> {
    let max = MAX_DIMENSION as usize;
    for (name, v) in [("width", cam.width), ("height", cam.height)] {
        if !(1..=max).contains(&v) {
            return Err(format!("field \"{name}\" {v}: allowed 1..={max} pixels"));
        }
    }
    // Q16 pixels in an i32: the core refuses magnitudes above 32000.
    const MAX_PX: f64 = 32_000.0;
    for (name, v) in [("fx", cam.fx), ("fy", cam.fy)] {
        if !(1.0..=MAX_PX).contains(&v) {
            return Err(format!(
                "field \"{name}\" {v:?}: allowed 1..={MAX_PX} pixels"
            ));
        }
    }
    for (name, v, side) in [("cx", cam.cx, cam.width), ("cy", cam.cy, cam.height)] {
        let side = side as f64;
        if !(-side..=2.0 * side).contains(&v) {
            return Err(format!(
                "field \"{name}\" {v:?}: allowed {}..={} pixels (within one image size of the image)",
                -side,
                2.0 * side
            ));
        }
    }
    let max_m = MAX_COORD_MM as f64 / 1000.0;
    for (axis, v) in ["x", "y", "z"].iter().zip(cam.translation_m()) {
        if !(-max_m..=max_m).contains(v) {
            return Err(format!(
                "field \"camera_to_base_link.translation_m\" {axis} {v:?}: allowed -{max_m}..={max_m} m"
            ));
        }
    }
    Ok(())
}

/// `path` made absolute, with `.` and `..` resolved and the longest existing prefix
/// canonicalised (symbolic links followed), so two spellings of one place compare equal even
/// when the place does not exist yet.
fn resolved(path: &Path) -> PathBuf {
    let abs = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir().unwrap_or_default().join(path)
    };
    let mut out = PathBuf::new();
    for c in abs.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            other => out.push(other),
        }
    }
    // Canonicalise the deepest existing ancestor and keep the rest as written.
    let mut rest = Vec::new();
    let mut base = out.clone();
    loop {
        if let Ok(c) = base.canonicalize() {
            let mut p = c;
            for r in rest.iter().rev() {
                p.push(r);
            }
            return p;
        }
        match (base.file_name().map(|n| n.to_os_string()), base.parent()) {
            (Some(name), Some(parent)) => {
                rest.push(name);
                base = parent.to_path_buf();
            }
            _ => return out,
        }
    }
}

/// Refuses an output directory that is an existing file, is one of the inputs, or is the
/// directory holding one of them (the outputs would land beside, or on, the inputs).
pub fn check_out_dir(out: &Path, inputs: &[(&str, &Path)]) -> Result<(), String> {
    if out.exists() && !out.is_dir() {
        return Err(format!(
            "--out {}: is a file; --out names a directory",
            out.display()
        ));
    }
    let o = resolved(out);
    for (option, input) in inputs {
        let i = resolved(input);
        if i == o {
            return Err(format!(
                "--out {}: is the input {option}; choose another directory",
                out.display()
            ));
        }
        // Anywhere below --out, not only directly in it: a rerun clears the files an earlier
        // run wrote there (`sample_input/rgb.png`, say), which may be this run's inputs.
        if i.starts_with(&o) {
            return Err(format!(
                "--out {}: holds the input {option} {}; choose another directory",
                out.display(),
                input.display()
            ));
        }
    }
    Ok(())
}

/// One line of a multi-line message (clap's usage and tips), starting with `error: `.
pub fn one_line(message: &str) -> String {
    let parts: Vec<&str> = message
        .lines()
        .map(str::trim)
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .filter(|l| !l.is_empty())
        .collect();
    let line = parts.join(" ");
    if line.starts_with("error: ") {
        line
    } else {
        format!("error: {line}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimal_grids_give_the_cells_a_person_expects() {
        // (grid_m, resolution_m, cells per side, mm): decimal inputs that are not exact in f64.
        for (g, r, cells, mm) in [
            (10.0, 0.1, 100, 100),
            (0.9, 0.003, 300, 3),
            (2.0, 0.002, 1000, 2),
            (6.3, 0.007, 900, 7),
            (204.8, 0.1, 2048, 100),
        ] {
            let c = grid_config(g, r, Aggregation::Mean).unwrap();
            assert_eq!(
                (c.cells_x, c.cells_y, c.resolution_mm),
                (cells, cells, mm),
                "{g} {r}"
            );
        }
        assert!(grid_config(204.9, 0.1, Aggregation::Mean).is_err());
        assert!(grid_config(2.0, 0.0015, Aggregation::Mean).is_err());
        assert!(grid_config(2.0, 0.003, Aggregation::Mean).is_err());
    }

    #[test]
    fn spellings_of_one_folder_resolve_alike() {
        let d = std::env::temp_dir().join(format!("regolith-opt-{}", std::process::id()));
        std::fs::create_dir_all(d.join("in")).unwrap();
        let input = d.join("in").join("rgb.png");
        std::fs::write(&input, b"x").unwrap();
        let inputs = [("--rgb", input.as_path())];
        for out in [
            d.join("in"),
            d.join("in/."),
            d.join("in/../in"),
            d.join("x/../in"),
        ] {
            assert!(check_out_dir(&out, &inputs).is_err(), "{}", out.display());
        }
        assert!(check_out_dir(&d.join("in/rgb.png"), &inputs).is_err());
        assert!(check_out_dir(&d.join("out"), &inputs).is_ok());
        // A name that only starts like the input's folder is another folder.
        assert!(check_out_dir(&d.join("i"), &inputs).is_ok());
        // An input deeper below --out is refused too (a rerun would clear it).
        assert!(check_out_dir(&d, &inputs).is_err());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn one_line_keeps_the_message_and_drops_usage() {
        let m = "error: unexpected argument '--x' found\n\n  tip: use '-- --x'\n\nUsage: regolith run\n\nFor more information, try '--help'.\n";
        assert_eq!(
            one_line(m),
            "error: unexpected argument '--x' found tip: use '-- --x'"
        );
        assert_eq!(one_line("error: a\nb"), "error: a b");
        assert!(one_line("plain").starts_with("error: plain"));
    }
}

/// Names of the semantic classes, in the head's (and Table 1's) order.
pub const CLASS_NAMES: [&str; 4] = ["soil", "bedrock", "sand", "big_rock"];

/// A class veto, or none (`off`): the value of `--class-veto` and sim's `--veto-class`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ClassVetoArg(pub Option<ClassVeto>);

/// A fraction in `(0, 1]` as Q15, rounded, at least one step (so a positive value never
/// becomes the refused 0).
pub fn fraction_q15(v: f64) -> Option<u16> {
    (v > 0.0 && v <= 1.0).then(|| ((v * 32768.0).round() as u16).max(1))
}

/// `--class-veto` / `--veto-class`: `off` or `CLASS:CONF:SHARE` (e.g. `sand:0.8:0.5`), CLASS
/// one of [`CLASS_NAMES`], CONF and SHARE in `(0, 1]`.
pub fn parse_class_veto(s: &str) -> Result<ClassVetoArg, String> {
    if s == "off" {
        return Ok(ClassVetoArg(None));
    }
    let bad = || {
        format!("{s}: expected off or CLASS:CONF:SHARE (CLASS one of {CLASS_NAMES:?}, CONF and SHARE in (0, 1])")
    };
    let parts: Vec<&str> = s.split(':').collect();
    let [class, conf, share] = parts[..] else {
        return Err(bad());
    };
    let class = class_of(class).ok_or_else(bad)?;
    let q = |t: &str| t.parse::<f64>().ok().and_then(fraction_q15).ok_or_else(bad);
    let (conf, share) = (q(conf)?, q(share)?);
    ClassVeto::new(class, conf, Cost(share))
        .map(|v| ClassVetoArg(Some(v)))
        .ok_or_else(bad)
}

/// The index of a class name of [`CLASS_NAMES`].
pub fn class_of(name: &str) -> Option<u8> {
    CLASS_NAMES.iter().position(|&c| c == name).map(|i| i as u8)
}

/// The name of a semantic class (`class N` beyond [`CLASS_NAMES`]).
pub fn class_name(class: u8) -> String {
    CLASS_NAMES
        .get(class as usize)
        .map_or_else(|| format!("class {class}"), |n| n.to_string())
}

/// `--veto-semantic` / `--veto-geometry`: a veto rule ([`Veto`]), or none.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VetoArg(pub Option<Veto>);

impl VetoArg {
    /// `{"threshold", "floor"}` as fractions, or null.
    pub fn json(self) -> serde_json::Value {
        veto_json(self.0)
    }
}

/// A veto as `{"threshold", "floor"}` (fractions), or null.
pub fn veto_json(v: Option<Veto>) -> serde_json::Value {
    match v {
        Some(v) => serde_json::json!({
            "threshold": v.threshold().0 as f64 / 32768.0,
            "floor": v.floor().0 as f64 / 32768.0,
        }),
        None => serde_json::Value::Null,
    }
}

/// `off`, `T` (a lethal veto at T) or `T:F` (cost floor F at T), both in (0, 1] (rounded to
/// Q15).
pub fn parse_veto(s: &str) -> Result<VetoArg, String> {
    if s == "off" {
        return Ok(VetoArg(None));
    }
    let bad = || format!("{s}: expected off, T or T:F with T and F costs in (0, 1]");
    let q = |t: &str| {
        t.parse::<f64>()
            .ok()
            .and_then(fraction_q15)
            .map(Cost)
            .ok_or_else(bad)
    };
    let (t, f) = match s.split_once(':') {
        Some((t, f)) => (q(t)?, q(f)?),
        None => (q(s)?, Cost::ONE),
    };
    Veto::new(t, f).map(|v| VetoArg(Some(v))).ok_or_else(bad)
}

/// A class veto in a report's configuration: class name, confidence and share as reals;
/// `null` when off.
pub fn class_veto_json(v: Option<ClassVeto>) -> serde_json::Value {
    match v {
        Some(v) => serde_json::json!({
            "class": class_name(v.class()),
            "confidence": v.confidence() as f64 / 32768.0,
            "share": v.share().0 as f64 / 32768.0,
        }),
        None => serde_json::Value::Null,
    }
}
