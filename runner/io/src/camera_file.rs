//! The camera description a user passes with `--camera FILE.json`.
//!
//! # Format
//!
//! ```json
//! {
//!   "width": 1024,
//!   "height": 1024,
//!   "fx": 886.8, "fy": 886.8,
//!   "cx": 511.5, "cy": 511.5,
//!   "depth_scale_mm": 1.0,
//!   "camera_to_base_link": {
//!     "translation_m": [0.5, 0.0, 1.8],
//!     "rotation": { "quaternion_xyzw": [-0.6123724, 0.6123724, -0.3535534, 0.3535534] }
//!   }
//! }
//! ```
//!
//! * `width`, `height` (integers >= 1): the image size in pixels that the intrinsics are for.
//! * `fx`, `fy` (pixels, positive) and `cx`, `cy` (pixels, finite): pinhole intrinsics, with
//!   pixel centres at integer coordinates (the centre of a 1024-wide image is `cx = 511.5`).
//!   A pixel `(u, v)` with depth `d` is the optical-frame point
//!   `((u - cx) d / fx, (v - cy) d / fy, d)`.
//! * `depth_scale_mm` (optional, 0.001..=1000, default 1): multiplier from the stored depth units to
//!   millimetres (e.g. 0.1 for a sensor storing 1/10 mm, 10 for one storing centimetres).
//! * `camera_to_base_link`: the transform that maps points in the camera **optical** frame
//!   (x right, y down, z forward — the REP-103 `_optical` convention) into `base_link`
//!   (x forward, y left, z up): `p_base = R p_optical + t`.
//!   * `translation_m`: `t`, the optical centre in `base_link`, metres.
//!   * `rotation`: `R`, given as exactly one of
//!     * `{ "quaternion_xyzw": [x, y, z, w] }` — normalised on reading (zero or non-finite is an
//!       error);
//!     * `{ "matrix": [[r00, r01, r02], [r10, r11, r12], [r20, r21, r22]] }` — row-major; must be
//!       orthonormal within 1e-6 with determinant +1;
//!     * `{ "mast_tilt_deg": 30.0 }` — a camera looking straight ahead along +x, pitched down by
//!       that many degrees (negative tilts up; |tilt| <= 90). Optical z maps to
//!       `(cos t, 0, -sin t)`, optical x to `(0, -1, 0)`, optical y to `(-sin t, 0, -cos t)`.
//!
//!   The quaternion in the example above is the 30-degree mast tilt.
//!
//! Unknown keys are refused (to catch typos such as `"depth_scale"`), except keys starting with
//! `_`, which can be used for comments: `"_comment": "left navcam, calibrated 2024-05-01"`.
//!
//! [`write_camera_file`] always writes the matrix form.

use crate::atomic::write_bytes_atomic;
use crate::bounded::read_capped;
use crate::error::{FileError, FileErrorKind};
pub use crate::pose::{mast_tilt_rotation, quaternion_to_matrix};
use crate::pose::{HostCamera, RigidTransform};
use serde_json::{Map, Value};
use std::collections::HashMap;
use std::path::Path;

/// Largest camera file read (a camera JSON is well under 1 kB).
pub const CAMERA_FILE_LIMIT_BYTES: u64 = 1 << 20;

/// A camera description: the camera (intrinsics for a `width` x `height` image and the optical
/// frame -> `base_link` transform) and the depth unit of the sensor. Reads of the camera's fields
/// (`cam.width`, `cam.fx`, ...) go through `Deref` to [`HostCamera`].
#[derive(Debug, Clone, PartialEq)]
pub struct CameraFile {
    pub camera: HostCamera,
    /// Multiplier from stored depth units to millimetres.
    pub depth_scale_mm: f64,
}

/// Allowed `depth_scale_mm`: sensor units from 1 um to 1 m. Beyond these, most 16-bit samples
/// (all of them below 1/131070 or from 65535) map outside the core's 1 mm ..= 65.534 m and
/// become invalid depths.
pub const DEPTH_SCALE_RANGE_MM: [f64; 2] = [0.001, 1000.0];

impl std::ops::Deref for CameraFile {
    type Target = HostCamera;
    fn deref(&self) -> &HostCamera {
        &self.camera
    }
}

impl CameraFile {
    /// Row-major rotation, optical frame -> base_link.
    pub fn rotation(&self) -> &[[f64; 3]; 3] {
        &self.camera.camera_to_base_link.rotation
    }

    /// Optical centre in base_link, metres.
    pub fn translation_m(&self) -> &[f64; 3] {
        &self.camera.camera_to_base_link.translation_m
    }
}

/// Tolerance for orthonormality and determinant of a rotation matrix.
pub const ROTATION_TOLERANCE: f64 = 1e-6;

/// Determinant of a 3x3 matrix.
pub fn det3(m: &[[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// Checks that `m` is a rotation (orthonormal within [`ROTATION_TOLERANCE`], det +1); the error
/// says what is wrong, without the field name.
pub fn check_rotation(m: &[[f64; 3]; 3]) -> Result<(), String> {
    if m.iter().flatten().any(|v| !v.is_finite()) {
        return Err("has a value that is not a finite number".to_string());
    }
    let mut worst = 0.0f64;
    for i in 0..3 {
        for j in 0..3 {
            let dot: f64 = (0..3).map(|k| m[i][k] * m[j][k]).sum();
            let want = if i == j { 1.0 } else { 0.0 };
            worst = worst.max((dot - want).abs());
        }
    }
    if worst > ROTATION_TOLERANCE {
        return Err(format!(
            "is not orthonormal (R * R^T differs from the identity by up to {worst:.3e}; tolerance {ROTATION_TOLERANCE:e})"
        ));
    }
    let d = det3(m);
    if (d - 1.0).abs() > ROTATION_TOLERANCE {
        return Err(format!(
            "has determinant {d:.6}, not +1: it is a reflection, not a rotation (check the axis conventions: optical x right, y down, z forward; base_link x forward, y left, z up)"
        ));
    }
    Ok(())
}

impl CameraFile {
    /// Checks all values; the error names the offending field.
    pub fn validate(&self) -> Result<(), String> {
        if self.width == 0 {
            return Err("field \"width\" must be at least 1".into());
        }
        if self.height == 0 {
            return Err("field \"height\" must be at least 1".into());
        }
        for (name, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("field \"{name}\" (focal length in pixels) must be a positive finite number, got {v}"));
            }
        }
        for (name, v) in [("cx", self.cx), ("cy", self.cy)] {
            if !v.is_finite() {
                return Err(format!("field \"{name}\" must be a finite number, got {v}"));
            }
        }
        let [lo, hi] = DEPTH_SCALE_RANGE_MM;
        if !(self.depth_scale_mm.is_finite() && (lo..=hi).contains(&self.depth_scale_mm)) {
            return Err(format!(
                "field \"depth_scale_mm\" {:?}: allowed {lo}..={hi} (stored units from 1 um to 1 m)",
                self.depth_scale_mm
            ));
        }
        if self.translation_m().iter().any(|v| !v.is_finite()) {
            return Err("field \"camera_to_base_link.translation_m\" has a value that is not a finite number".into());
        }
        check_rotation(self.rotation())
            .map_err(|e| format!("field \"camera_to_base_link.rotation\" {e}"))?;
        Ok(())
    }
}

fn describe(v: &Value) -> String {
    let s = match v {
        Value::Null => return "null".into(),
        Value::Bool(b) => return format!("{b}"),
        Value::Number(n) => return n.to_string(),
        Value::String(s) => return format!("the text {s:?}"),
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    };
    s.to_string()
}

/// Exact decimal -> f64 conversion for the numbers of one document.
///
/// serde_json without its `float_roundtrip` feature may parse a decimal to a neighbour of the
/// nearest f64 (1 ulp off), so a camera written by [`write_camera_file`] would not read back
/// bit-exactly. This table maps serde_json's result for every number token of the text to the
/// correctly rounded value from `str::parse::<f64>`; ambiguous entries are left alone.
struct ExactNumbers(HashMap<u64, Option<u64>>);

impl ExactNumbers {
    fn new(text: &str) -> ExactNumbers {
        let mut map: HashMap<u64, Option<u64>> = HashMap::new();
        let b = text.as_bytes();
        let mut i = 0;
        while i < b.len() {
            match b[i] {
                b'"' => {
                    i += 1;
                    while i < b.len() && b[i] != b'"' {
                        i += if b[i] == b'\\' { 2 } else { 1 };
                    }
                    i += 1;
                }
                b'-' | b'0'..=b'9' => {
                    let start = i;
                    while i < b.len()
                        && matches!(b[i], b'-' | b'+' | b'.' | b'e' | b'E' | b'0'..=b'9')
                    {
                        i += 1;
                    }
                    let tok = &text[start..i];
                    if let (Ok(lossy), Ok(exact)) =
                        (serde_json::from_str::<f64>(tok), tok.parse::<f64>())
                    {
                        let e = map.entry(lossy.to_bits()).or_insert(Some(exact.to_bits()));
                        if *e != Some(exact.to_bits()) {
                            *e = None;
                        }
                    }
                }
                _ => i += 1,
            }
        }
        ExactNumbers(map)
    }

    fn fix(&self, v: f64) -> f64 {
        match self.0.get(&v.to_bits()) {
            Some(Some(bits)) => f64::from_bits(*bits),
            _ => v,
        }
    }
}

fn as_exact_f64(v: &Value, ex: &ExactNumbers) -> Option<f64> {
    v.as_f64().map(|x| ex.fix(x))
}

fn get_number(
    obj: &Map<String, Value>,
    key: &str,
    label: &str,
    ex: &ExactNumbers,
) -> Result<Option<f64>, String> {
    match obj.get(key) {
        None => Ok(None),
        Some(v @ Value::Number(_)) => as_exact_f64(v, ex)
            .map(Some)
            .ok_or_else(|| format!("field \"{label}\" is not a usable number")),
        Some(other) => Err(format!(
            "field \"{label}\" must be a number, got {}",
            describe(other)
        )),
    }
}

fn require_number(
    obj: &Map<String, Value>,
    key: &str,
    label: &str,
    ex: &ExactNumbers,
) -> Result<f64, String> {
    get_number(obj, key, label, ex)?.ok_or_else(|| format!("missing field \"{label}\""))
}

fn require_size(obj: &Map<String, Value>, key: &str) -> Result<usize, String> {
    match obj.get(key) {
        None => Err(format!("missing field \"{key}\" (image size in pixels)")),
        Some(Value::Number(n)) => match n.as_u64() {
            Some(v) if v >= 1 => {
                usize::try_from(v).map_err(|_| format!("field \"{key}\" is too large"))
            }
            _ => Err(format!(
                "field \"{key}\" must be a whole number of pixels, at least 1, got {n}"
            )),
        },
        Some(other) => Err(format!(
            "field \"{key}\" must be a whole number of pixels, got {}",
            describe(other)
        )),
    }
}

fn number_array<const N: usize>(
    v: &Value,
    label: &str,
    ex: &ExactNumbers,
) -> Result<[f64; N], String> {
    let arr = v.as_array().ok_or_else(|| {
        format!(
            "field \"{label}\" must be an array of {N} numbers, got {}",
            describe(v)
        )
    })?;
    if arr.len() != N {
        return Err(format!(
            "field \"{label}\" must have {N} numbers, got {}",
            arr.len()
        ));
    }
    let mut out = [0.0; N];
    for (i, item) in arr.iter().enumerate() {
        out[i] = as_exact_f64(item, ex).ok_or_else(|| {
            format!(
                "field \"{label}\" item {i} must be a number, got {}",
                describe(item)
            )
        })?;
        if !out[i].is_finite() {
            return Err(format!("field \"{label}\" item {i} is not a finite number"));
        }
    }
    Ok(out)
}

fn check_keys(obj: &Map<String, Value>, allowed: &[&str], where_: &str) -> Result<(), String> {
    for k in obj.keys() {
        if !k.starts_with('_') && !allowed.contains(&k.as_str()) {
            return Err(format!(
                "unknown field \"{k}\"{where_} (expected one of: {}; keys starting with '_' are comments)",
                allowed.join(", ")
            ));
        }
    }
    Ok(())
}

fn parse_rotation(v: &Value, ex: &ExactNumbers) -> Result<[[f64; 3]; 3], String> {
    const L: &str = "camera_to_base_link.rotation";
    let obj = v.as_object().ok_or_else(|| {
        format!(
            "field \"{L}\" must be an object such as {{\"mast_tilt_deg\": 30}}, got {}",
            describe(v)
        )
    })?;
    const FORMS: [&str; 3] = ["quaternion_xyzw", "matrix", "mast_tilt_deg"];
    check_keys(obj, &FORMS, &format!(" in \"{L}\""))?;
    let given: Vec<&str> = FORMS
        .iter()
        .copied()
        .filter(|k| obj.contains_key(*k))
        .collect();
    match given.as_slice() {
        [] => Err(format!("field \"{L}\" must contain one of \"quaternion_xyzw\", \"matrix\" or \"mast_tilt_deg\"")),
        ["quaternion_xyzw"] => {
            let label = format!("{L}.quaternion_xyzw");
            let q = number_array::<4>(&obj["quaternion_xyzw"], &label, ex)?;
            quaternion_to_matrix(q).ok_or_else(|| format!("field \"{label}\" has zero length; it cannot be normalised"))
        }
        ["matrix"] => {
            let label = format!("{L}.matrix");
            let rows = obj["matrix"]
                .as_array()
                .filter(|r| r.len() == 3)
                .ok_or_else(|| format!("field \"{label}\" must be 3 rows of 3 numbers (row-major)"))?;
            let mut m = [[0.0; 3]; 3];
            for (i, row) in rows.iter().enumerate() {
                m[i] = number_array::<3>(row, &format!("{label}[{i}]"), ex)?;
            }
            check_rotation(&m).map_err(|e| format!("field \"{label}\" {e}"))?;
            Ok(m)
        }
        ["mast_tilt_deg"] => {
            let label = format!("{L}.mast_tilt_deg");
            let t = require_number(obj, "mast_tilt_deg", &label, ex)?;
            if !t.is_finite() || t.abs() > 90.0 {
                return Err(format!("field \"{label}\" must be between -90 and 90 degrees, got {t}"));
            }
            Ok(mast_tilt_rotation(t))
        }
        several => Err(format!(
            "field \"{L}\" gives several forms ({}); give exactly one",
            several.iter().map(|k| format!("\"{k}\"")).collect::<Vec<_>>().join(", ")
        )),
    }
}

/// Parses and validates camera JSON text. The error (without a file name) names the field.
pub fn parse_camera_json(text: &str) -> Result<CameraFile, String> {
    let root: Value = serde_json::from_str(text).map_err(|e| format!("not valid JSON: {e}"))?;
    parse_root(&root, &ExactNumbers::new(text))
}

fn parse_root(root: &Value, ex: &ExactNumbers) -> Result<CameraFile, String> {
    let obj = root.as_object().ok_or_else(|| {
        format!(
            "the camera file must be a JSON object {{...}}, got {}",
            describe(root)
        )
    })?;
    check_keys(
        obj,
        &[
            "width",
            "height",
            "fx",
            "fy",
            "cx",
            "cy",
            "depth_scale_mm",
            "camera_to_base_link",
        ],
        "",
    )?;
    let width = require_size(obj, "width")?;
    let height = require_size(obj, "height")?;
    let fx = require_number(obj, "fx", "fx", ex)?;
    let fy = require_number(obj, "fy", "fy", ex)?;
    let cx = require_number(obj, "cx", "cx", ex)?;
    let cy = require_number(obj, "cy", "cy", ex)?;
    let depth_scale_mm = get_number(obj, "depth_scale_mm", "depth_scale_mm", ex)?.unwrap_or(1.0);
    let tf = obj
        .get("camera_to_base_link")
        .ok_or("missing field \"camera_to_base_link\"")?;
    let tf = tf.as_object().ok_or_else(|| {
        format!(
            "field \"camera_to_base_link\" must be an object, got {}",
            describe(tf)
        )
    })?;
    check_keys(
        tf,
        &["translation_m", "rotation"],
        " in \"camera_to_base_link\"",
    )?;
    let translation_m = number_array::<3>(
        tf.get("translation_m")
            .ok_or("missing field \"camera_to_base_link.translation_m\"")?,
        "camera_to_base_link.translation_m",
        ex,
    )?;
    let rotation = parse_rotation(
        tf.get("rotation")
            .ok_or("missing field \"camera_to_base_link.rotation\"")?,
        ex,
    )?;
    let cam = CameraFile {
        camera: HostCamera {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
            camera_to_base_link: RigidTransform {
                rotation,
                translation_m,
            },
        },
        depth_scale_mm,
    };
    cam.validate()?;
    Ok(cam)
}

/// Reads and validates a camera JSON file (format in the module documentation).
pub fn read_camera_file(path: &Path) -> Result<CameraFile, FileError> {
    let bytes = read_capped(path, CAMERA_FILE_LIMIT_BYTES, "camera JSON")?;
    parse_camera_bytes(path, &bytes)
}

/// Parses camera JSON bytes held in memory as [`read_camera_file`] does; `path` only names them in
/// errors.
pub fn parse_camera_bytes(path: &Path, bytes: &[u8]) -> Result<CameraFile, FileError> {
    if bytes.len() as u64 > CAMERA_FILE_LIMIT_BYTES {
        return Err(crate::bounded::too_long(
            path,
            "camera JSON",
            Some(bytes.len() as u64),
            CAMERA_FILE_LIMIT_BYTES,
        ));
    }
    let text = std::str::from_utf8(bytes).map_err(|_| {
        FileError::new(
            path,
            "not a text file (not valid UTF-8), expected camera JSON",
        )
    })?;
    parse_camera_json(text).map_err(|what| FileError::with_kind(FileErrorKind::Invalid, path, what))
}

fn num(v: f64) -> String {
    // Shortest text that reads back as exactly the same f64.
    serde_json::to_string(&v).unwrap_or_else(|_| "null".to_string())
}

/// The JSON text [`write_camera_file`] writes (matrix form of the rotation).
pub fn camera_json(cam: &CameraFile) -> String {
    let row = |r: &[f64; 3]| format!("[{}, {}, {}]", num(r[0]), num(r[1]), num(r[2]));
    let m = cam.rotation();
    format!(
        "{{\n  \"width\": {},\n  \"height\": {},\n  \"fx\": {},\n  \"fy\": {},\n  \"cx\": {},\n  \"cy\": {},\n  \
         \"depth_scale_mm\": {},\n  \"camera_to_base_link\": {{\n    \"translation_m\": {},\n    \"rotation\": {{\n      \
         \"matrix\": [\n        {},\n        {},\n        {}\n      ]\n    }}\n  }}\n}}\n",
        cam.width,
        cam.height,
        num(cam.fx),
        num(cam.fy),
        num(cam.cx),
        num(cam.cy),
        num(cam.depth_scale_mm),
        row(cam.translation_m()),
        row(&m[0]),
        row(&m[1]),
        row(&m[2]),
    )
}

/// Writes `cam` as camera JSON (rotation in matrix form), after validating it, so that the file
/// reads back with [`read_camera_file`] to the same values.
pub fn write_camera_file(path: &Path, cam: &CameraFile) -> Result<(), FileError> {
    cam.validate()
        .map_err(|e| FileError::new(path, format!("refusing to write an invalid camera: {e}")))?;
    write_bytes_atomic(path, camera_json(cam).as_bytes())
}
