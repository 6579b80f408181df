//! `--params FILE.yaml`: the node's parameters in the ROS 2 parameter-file layout
//! (runner/ros/params/regolith_node.yaml is the documented defaults file):
//!
//! ```yaml
//! regolith_node:            # or /regolith_node, or the wildcards /** and /*
//!   ros__parameters:
//!     weights:
//!       semantic: 0.7       # nested maps and dotted names (weights.semantic: 0.7) are one key
//! ```
//!
//! As in rclcpp, wildcard sections apply first and the node's own section overrides them;
//! sections for other nodes are skipped (and named in a note). A key given twice in one
//! precedence class, an unknown key, a value of the wrong type or out of range is an error
//! naming the key, the value and its line. Every value goes through the core's own
//! constructors (`SlopeCostParams::from_degrees`, `Weights::from_first`,
//! `ReductionTable::from_reals`, `GridConfig::validate`, `NormalConfig::validate`,
//! `ClassVeto::new`).

mod yaml_tree;

use crate::options;
use crate::pipeline_settings::PipelineSettings;
use regolith_core::appearance_cost::ReductionTable;
use regolith_core::class_veto::ClassVeto;
use regolith_core::cost::Cost;
use regolith_core::fusion::{UnknownPolicy, Weights};
use regolith_core::grid::{Aggregation, GridConfig};
use regolith_core::normals::MAX_RADIUS;
use regolith_core::source_veto::Veto;
use std::path::Path;
use yaml_rust2::Yaml;
use yaml_tree::{Leaf, Scalar, Value};

/// The node's name on the graph.
pub const NODE_NAME: &str = "regolith_node";
/// Largest parameter file read.
pub const MAX_PARAMS_BYTES: u64 = 1 << 20;
/// Section names that apply to the node, wildcards first (rclcpp applies the matching
/// sections in name order, so `/**` comes before `/regolith_node`).
const WILDCARDS: [&str; 3] = ["/**", "/*", "/**/regolith_node"];
const OWN_NAMES: [&str; 2] = ["regolith_node", "/regolith_node"];
/// The ROS 2 layout's key between the node name and the parameters.
const ROS_PARAMETERS: &str = "ros__parameters";
/// Classes of Table 1 and levels of Table 2 (the shipped heads have four each).
const TABLE_LEN: usize = 4;
/// Largest `integrity_period`, as `regolith run --integrity-period`.
pub const MAX_INTEGRITY_PERIOD: u32 = 1_000_000;
/// Largest `queue`, as `regolith ros --queue`.
pub const MAX_QUEUE: u16 = 64;
/// Longest topic name accepted.
const MAX_TOPIC_LEN: usize = 256;

/// Every parameter the file may set, with what it takes.
pub const PARAMETERS: [(&str, &str); 27] = [
    (
        "slope_cost.t_soft_deg",
        "Equation 1 soft threshold, degrees",
    ),
    ("slope_cost.t_deg", "Equation 1 threshold, degrees"),
    (
        "normals.radius_px",
        "normal window radius (largest radius of the adaptive window), 1..=7 px",
    ),
    (
        "normals.unit_depth_mm",
        "adaptive normal window: depth (mm) at which fx = 1000 px gives radius 1; 0 = fixed",
    ),
    (
        "normals.min_radius_px",
        "smallest radius of the adaptive normal window, 1..=radius_px",
    ),
    (
        "normals.min_neighbours",
        "fewest valid points for a normal, 3..=(2r+1)^2",
    ),
    ("weights.semantic", "w_S of c_A, 0..=1"),
    ("weights.appearance", "w_A of c_H, 0..=1"),
    ("one_sided", "strict or use_known"),
    ("grid.cells_x", "cells along x, 1..=65535"),
    ("grid.cells_y", "cells along y, 1..=65535"),
    ("grid.resolution_m", "cell side, whole millimetres"),
    ("grid.aggregation", "mean or max"),
    (
        "reduction.semantic",
        "Table 1: soil, bedrock, sand, big rock",
    ),
    ("reduction.roughness", "Table 2: LV0, LV1, LV2, LV3"),
    ("integrity_period", "CRC re-check period, frames"),
    (
        "class_veto.class",
        "class veto: soil, bedrock, sand, big_rock or off",
    ),
    (
        "class_veto.confidence",
        "class veto: least head confidence of a hit, (0, 1]",
    ),
    (
        "class_veto.share",
        "class veto: least share of hits that forbids a cell, (0, 1]",
    ),
    (
        "semantic_veto.threshold",
        "semantic veto: c_sem from which c_A and c_H cost at least the floor, (0, 1] or off",
    ),
    (
        "semantic_veto.floor",
        "semantic veto: the least cost of a vetoed cell, (0, 1] (1.0 forbids it)",
    ),
    ("rgb_topic", "sensor_msgs/Image colour topic"),
    ("depth_topic", "sensor_msgs/Image depth topic"),
    ("camera_info_topic", "sensor_msgs/CameraInfo topic"),
    ("slop_ms", "largest RGB-depth stamp difference, ms"),
    ("queue", "depth of every bounded queue, 1..=64"),
    (
        "use_sim_time",
        "accepted (ROS 2 sets it on every node); no effect: grids carry the RGB stamp",
    ),
];

/// The node's own settings (topics, pairing, queues).
#[derive(Debug, Clone, PartialEq)]
pub struct NodeParams {
    pub rgb_topic: String,
    pub depth_topic: String,
    pub camera_info_topic: String,
    pub slop_ms: f64,
    pub queue: u16,
    /// `world_map.frame` (`""` in the file: none).
    pub world_frame: Option<String>,
    pub world_size_m: f64,
    pub world_hold_frames: u8,
    /// `world_map.origin` (absent: the map centred on the first pose).
    pub world_origin: Option<(f64, f64)>,
}

/// World map side of `--world-size-m` / `world_map.size_m` by default, metres.
pub const DEFAULT_WORLD_SIZE_M: f64 = 40.0;
/// Clear views before a seen hazard is forgotten, `--world-hold-frames` /
/// `world_map.hold_frames` by default.
pub const DEFAULT_WORLD_HOLD_FRAMES: u8 = 3;
/// Largest world map side, metres (`--world-size-m`, `world_map.size_m`).
pub const MAX_WORLD_SIZE_M: f64 = 409.6;

impl Default for NodeParams {
    /// `regolith_ros::NodeConfig`'s defaults.
    fn default() -> Self {
        let n = regolith_ros::NodeConfig::default();
        NodeParams {
            rgb_topic: n.rgb_topic,
            depth_topic: n.depth_topic,
            camera_info_topic: n.camera_info_topic,
            slop_ms: n.slop_ns as f64 / 1e6,
            queue: n.queue as u16,
            world_frame: n.world_frame,
            world_size_m: DEFAULT_WORLD_SIZE_M,
            world_hold_frames: DEFAULT_WORLD_HOLD_FRAMES,
            world_origin: None,
        }
    }
}

/// What a file set, each value checked on its own (ranges, types); `None`: not in the file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParamValues {
    pub t_soft_deg: Option<f64>,
    pub t_deg: Option<f64>,
    pub radius_px: Option<u8>,
    pub unit_depth_mm: Option<u16>,
    pub min_radius_px: Option<u8>,
    pub min_neighbours: Option<u16>,
    pub w_semantic: Option<f64>,
    pub w_appearance: Option<f64>,
    pub one_sided: Option<UnknownPolicy>,
    pub cells_x: Option<u16>,
    pub cells_y: Option<u16>,
    pub resolution_m: Option<f64>,
    pub aggregation: Option<Aggregation>,
    pub semantic: Option<ReductionTable>,
    pub roughness: Option<ReductionTable>,
    pub integrity_period: Option<u32>,
    /// `Some(None)`: `class_veto.class: off`.
    pub veto_class: Option<Option<u8>>,
    pub veto_confidence: Option<f64>,
    pub veto_share: Option<f64>,
    /// `Some(None)`: `semantic_veto.threshold: off`.
    pub semantic_threshold: Option<Option<f64>>,
    pub semantic_floor: Option<f64>,
    pub rgb_topic: Option<String>,
    pub depth_topic: Option<String>,
    pub camera_info_topic: Option<String>,
    pub slop_ms: Option<f64>,
    pub queue: Option<u16>,
    /// `Some(None)`: `world_map.frame: ""`.
    pub world_frame: Option<Option<String>>,
    pub world_size_m: Option<f64>,
    pub world_hold_frames: Option<u8>,
    pub world_origin: Option<(f64, f64)>,
}

/// A file's parameters, with the defaults where it is silent, checked together.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    pub pipeline: PipelineSettings,
    pub node: NodeParams,
    /// What the file itself set (to let command-line flags override single values).
    pub values: ParamValues,
    /// Sections of the file that were skipped (other nodes).
    pub skipped_sections: Vec<String>,
}

/// Reads and checks `path` (at most [`MAX_PARAMS_BYTES`]); errors start with the path.
pub fn load(path: &Path) -> Result<Params, String> {
    let bytes = regolith_io::bounded::read_capped(path, MAX_PARAMS_BYTES, "parameter file")
        .map_err(|e| e.to_string())?;
    let text = std::str::from_utf8(&bytes)
        .map_err(|e| format!("{}: not UTF-8 text: {e}", path.display()))?;
    parse(text).map_err(|e| format!("{}: {e}", path.display()))
}

/// Parses and checks the text of a parameter file.
pub fn parse(text: &str) -> Result<Params, String> {
    let leaves = yaml_tree::leaves(text)?;
    let mut skipped: Vec<String> = Vec::new();
    let mut wildcard: Vec<(String, Value)> = Vec::new();
    let mut own: Vec<(String, Value)> = Vec::new();
    let mut any_section = false;
    for Leaf { path, value } in leaves {
        let line = value.line();
        let Some(section) = path.first() else {
            continue;
        };
        let mine = OWN_NAMES.contains(&section.as_str());
        if !mine && !WILDCARDS.contains(&section.as_str()) {
            if !skipped.contains(section) {
                skipped.push(section.clone());
            }
            continue;
        }
        any_section = true;
        match path.get(1) {
            Some(k) if k == ROS_PARAMETERS => {}
            Some(k) => {
                return Err(format!(
                    "line {line}: {section}.{k}: expected `{ROS_PARAMETERS}:` under the node name"
                ))
            }
            None => {
                return Err(format!(
                    "line {line}: {section}: expected `{ROS_PARAMETERS}:` under the node name, found a value"
                ))
            }
        }
        if path.len() < 3 {
            return Err(format!(
                "line {line}: {section}.{ROS_PARAMETERS}: expected a mapping of parameters, found a value"
            ));
        }
        let key = path[2..].join(".");
        let class = if mine { &mut own } else { &mut wildcard };
        if let Some((_, first)) = class.iter().find(|(k, _)| *k == key) {
            return Err(format!(
                "{key}: given twice (lines {} and {line})",
                first.line()
            ));
        }
        class.push((key, value));
    }
    if !any_section && !skipped.is_empty() {
        return Err(format!(
            "no section for {NODE_NAME} (found {}); expected `{NODE_NAME}:` (or /{NODE_NAME}, /**) then `{ROS_PARAMETERS}:`",
            skipped.join(", ")
        ));
    }
    let mut values = ParamValues::default();
    // Wildcards first, so the node's own section overrides them.
    for (key, value) in wildcard.iter().chain(own.iter()) {
        set(&mut values, key, value)?;
    }
    let (pipeline, node) = resolve(&values)?;
    Ok(Params {
        pipeline,
        node,
        values,
        skipped_sections: skipped,
    })
}

/// `key (line N)` for messages.
fn at(key: &str, line: usize) -> String {
    format!("{key} (line {line})")
}

fn scalar<'v>(key: &str, v: &'v Value, what: &str) -> Result<&'v Scalar, String> {
    match v {
        Value::Scalar(s) => Ok(s),
        Value::List { line, .. } => Err(format!("{}: a list; expected {what}", at(key, *line))),
    }
}

/// A real; integers are taken as reals (ROS 2 would type `30` as an integer).
fn real(key: &str, s: &Scalar) -> Result<f64, String> {
    let typed = s.typed();
    let v = match typed {
        Yaml::Integer(i) => i as f64,
        // The core schema's reals, `.nan` and `.inf` included (refused below).
        Yaml::Real(_) => typed
            .as_f64()
            .ok_or_else(|| format!("{}: {:?} is not a number", at(key, s.line), s.text))?,
        _ => return Err(format!("{}: {:?} is not a number", at(key, s.line), s.text)),
    };
    if !v.is_finite() {
        return Err(format!(
            "{}: {:?} is not a finite number",
            at(key, s.line),
            s.text
        ));
    }
    Ok(v)
}

/// A real in `lo..=hi`, checked by the same function the command-line flag uses.
fn real_in(key: &str, v: &Value, check: fn(&str) -> Result<f64, String>) -> Result<f64, String> {
    let s = scalar(key, v, "a number")?;
    let x = real(key, s)?;
    check(&x.to_string()).map_err(|e| format!("{}: {e}", at(key, s.line)))
}

/// An integer in `lo..=hi`.
fn int_in(key: &str, v: &Value, lo: i64, hi: i64) -> Result<i64, String> {
    let s = scalar(key, v, "an integer")?;
    match s.typed() {
        Yaml::Integer(i) if (lo..=hi).contains(&i) => Ok(i),
        Yaml::Integer(i) => Err(format!("{}: {i} is not in {lo}..={hi}", at(key, s.line))),
        _ => Err(format!(
            "{}: {:?} is not an integer ({lo}..={hi})",
            at(key, s.line),
            s.text
        )),
    }
}

/// A string (quoted, or plain text the core schema does not type as a number, bool or null).
fn string(key: &str, v: &Value) -> Result<(String, usize), String> {
    let s = scalar(key, v, "a string")?;
    match s.typed() {
        Yaml::String(t) => Ok((t, s.line)),
        _ => Err(format!(
            "{}: {:?} is not a string (quote it if it is meant as one)",
            at(key, s.line),
            s.text
        )),
    }
}

fn choice<T: Copy>(key: &str, v: &Value, options: &[(&str, T)]) -> Result<T, String> {
    let (t, line) = string(key, v)?;
    options
        .iter()
        .find(|(name, _)| *name == t)
        .map(|(_, x)| *x)
        .ok_or_else(|| {
            let names: Vec<&str> = options.iter().map(|(n, _)| *n).collect();
            format!("{}: {t:?}: allowed {}", at(key, line), names.join(", "))
        })
}

fn topic(key: &str, v: &Value) -> Result<String, String> {
    let (t, line) = string(key, v)?;
    if t.is_empty() || t.len() > MAX_TOPIC_LEN || t.chars().any(char::is_whitespace) {
        return Err(format!(
            "{}: {t:?}: a topic name is 1..={MAX_TOPIC_LEN} characters without spaces",
            at(key, line)
        ));
    }
    Ok(t)
}

/// A world map side in `(0, MAX_WORLD_SIZE_M]` metres.
pub fn world_size(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(x) if x > 0.0 && x <= MAX_WORLD_SIZE_M => Ok(x),
        _ => Err(format!(
            "{text}: the world map side must be in (0, {MAX_WORLD_SIZE_M}] m"
        )),
    }
}

/// `[x, y]` in metres, each finite and within 1e6.
fn xy(key: &str, v: &Value) -> Result<(f64, f64), String> {
    let Value::List { items, line } = v else {
        return Err(format!("{}: expected [x, y] in metres", at(key, v.line())));
    };
    let reals = items
        .iter()
        .map(|s| real(key, s))
        .collect::<Result<Vec<f64>, String>>()?;
    match reals[..] {
        [x, y] if x.abs() <= 1e6 && y.abs() <= 1e6 => Ok((x, y)),
        _ => Err(format!(
            "{}: {reals:?}: expected [x, y], each within 1e6 m",
            at(key, *line)
        )),
    }
}

/// A reduction table: a list of four reals in `0..=1`.
fn table(key: &str, v: &Value, names: &str) -> Result<ReductionTable, String> {
    let Value::List { items, line } = v else {
        return Err(format!(
            "{}: expected a list of {TABLE_LEN} reductions ({names})",
            at(key, v.line())
        ));
    };
    if items.len() != TABLE_LEN {
        return Err(format!(
            "{}: {} values; expected {TABLE_LEN} ({names})",
            at(key, *line),
            items.len()
        ));
    }
    let reals = items
        .iter()
        .map(|s| real(key, s))
        .collect::<Result<Vec<f64>, String>>()?;
    ReductionTable::from_reals(&reals).map_err(|e| format!("{}: {reals:?}: {e}", at(key, *line)))
}

/// A real in `(0, 1]` (a class veto's confidence or share).
fn fraction(key: &str, v: &Value) -> Result<f64, String> {
    let s = scalar(key, v, "a number")?;
    let x = real(key, s)?;
    options::fraction_q15(x)
        .map(|_| x)
        .ok_or_else(|| format!("{}: {x:?} is not in (0, 1]", at(key, s.line)))
}

/// Stores one key's value after its own checks.
fn set(p: &mut ParamValues, key: &str, v: &Value) -> Result<(), String> {
    match key {
        "slope_cost.t_soft_deg" => {
            p.t_soft_deg = Some(real_in(key, v, options::parse_threshold_deg)?)
        }
        "slope_cost.t_deg" => p.t_deg = Some(real_in(key, v, options::parse_threshold_deg)?),
        "normals.radius_px" => p.radius_px = Some(int_in(key, v, 1, MAX_RADIUS as i64)? as u8),
        "normals.unit_depth_mm" => {
            p.unit_depth_mm = Some(int_in(key, v, 0, u16::MAX as i64)? as u16)
        }
        "normals.min_radius_px" => {
            // The upper end is the radius: checked in `resolve`.
            p.min_radius_px = Some(int_in(key, v, 1, MAX_RADIUS as i64)? as u8)
        }
        "normals.min_neighbours" => {
            // The upper end depends on the radius: checked in `resolve`.
            p.min_neighbours = Some(int_in(key, v, 3, u16::MAX as i64)? as u16)
        }
        "weights.semantic" => p.w_semantic = Some(real_in(key, v, options::parse_weight)?),
        "weights.appearance" => p.w_appearance = Some(real_in(key, v, options::parse_weight)?),
        "one_sided" => {
            p.one_sided = Some(choice(
                key,
                v,
                &[
                    ("strict", UnknownPolicy::Strict),
                    ("use_known", UnknownPolicy::UseKnown),
                ],
            )?)
        }
        "grid.cells_x" => p.cells_x = Some(int_in(key, v, 1, u16::MAX as i64)? as u16),
        "grid.cells_y" => p.cells_y = Some(int_in(key, v, 1, u16::MAX as i64)? as u16),
        "grid.resolution_m" => {
            let m = real_in(key, v, options::parse_resolution_m)?;
            options::resolution_mm(m).map_err(|e| format!("{}: {e}", at(key, v.line())))?;
            p.resolution_m = Some(m)
        }
        "grid.aggregation" => {
            p.aggregation = Some(choice(
                key,
                v,
                &[("mean", Aggregation::Mean), ("max", Aggregation::Max)],
            )?)
        }
        "reduction.semantic" => p.semantic = Some(table(key, v, "soil, bedrock, sand, big rock")?),
        "reduction.roughness" => p.roughness = Some(table(key, v, "LV0, LV1, LV2, LV3")?),
        "integrity_period" => {
            p.integrity_period = Some(int_in(key, v, 1, MAX_INTEGRITY_PERIOD as i64)? as u32)
        }
        "class_veto.class" => {
            let (t, line) = string(key, v)?;
            p.veto_class = Some(match t.as_str() {
                "off" => None,
                name => Some(options::class_of(name).ok_or_else(|| {
                    format!(
                        "{}: {t:?}: allowed {}, off",
                        at(key, line),
                        options::CLASS_NAMES.join(", ")
                    )
                })?),
            })
        }
        "class_veto.confidence" => p.veto_confidence = Some(fraction(key, v)?),
        "class_veto.share" => p.veto_share = Some(fraction(key, v)?),
        "semantic_veto.threshold" => {
            p.semantic_threshold = Some(match string(key, v) {
                Ok((t, _)) if t == "off" => None,
                Ok((t, line)) => {
                    return Err(format!("{}: {t:?}: a cost in (0, 1] or off", at(key, line)))
                }
                Err(_) => Some(fraction(key, v)?),
            })
        }
        "semantic_veto.floor" => p.semantic_floor = Some(fraction(key, v)?),
        "rgb_topic" => p.rgb_topic = Some(topic(key, v)?),
        "depth_topic" => p.depth_topic = Some(topic(key, v)?),
        "camera_info_topic" => p.camera_info_topic = Some(topic(key, v)?),
        "slop_ms" => p.slop_ms = Some(real_in(key, v, options::parse_slop_ms)?),
        "queue" => p.queue = Some(int_in(key, v, 1, MAX_QUEUE as i64)? as u16),
        "world_map.frame" => {
            let (t, line) = string(key, v)?;
            if t.len() > MAX_TOPIC_LEN || t.chars().any(char::is_whitespace) {
                return Err(format!(
                    "{}: {t:?}: a tf frame is up to {MAX_TOPIC_LEN} characters without spaces \
                     (\"\" for no world map)",
                    at(key, line)
                ));
            }
            p.world_frame = Some((!t.is_empty()).then_some(t));
        }
        "world_map.size_m" => p.world_size_m = Some(real_in(key, v, world_size)?),
        "world_map.hold_frames" => p.world_hold_frames = Some(int_in(key, v, 0, 255)? as u8),
        "world_map.origin" => p.world_origin = Some(xy(key, v)?),
        "use_sim_time" => {
            let s = scalar(key, v, "true or false")?;
            if !matches!(s.typed(), Yaml::Boolean(_)) {
                return Err(format!(
                    "{}: {:?} is not true or false",
                    at(key, s.line),
                    s.text
                ));
            }
        }
        _ => {
            let known: Vec<&str> = PARAMETERS.iter().map(|(k, _)| *k).collect();
            return Err(format!(
                "{}: unknown parameter; known: {}",
                at(key, v.line()),
                known.join(", ")
            ));
        }
    }
    Ok(())
}

/// The settings from the values, defaults where unset; checks what depends on several keys.
pub fn resolve(p: &ParamValues) -> Result<(PipelineSettings, NodeParams), String> {
    let d = PipelineSettings::DEFAULT;
    let slope_cost = match (p.t_soft_deg, p.t_deg) {
        (None, None) => d.slope_cost,
        (s, t) => {
            let s = s.unwrap_or(d.slope_cost.t_soft().to_degrees());
            let t = t.unwrap_or(d.slope_cost.t().to_degrees());
            options::slope_cost(s, t).map_err(|_| {
                format!(
                    "slope_cost.t_soft_deg {s:?}, slope_cost.t_deg {t:?}: need 0 < t_soft < t <= 90 deg"
                )
            })?
        }
    };
    let normals = if p.radius_px.is_none()
        && p.min_neighbours.is_none()
        && p.unit_depth_mm.is_none()
        && p.min_radius_px.is_none()
    {
        d.normals
    } else {
        let radius = p.radius_px.unwrap_or(d.normals.radius_px);
        let unit = p.unit_depth_mm.unwrap_or(d.normals.unit_depth_mm);
        let shown = |v: Option<u16>| v.map_or("(default)".to_string(), |v| v.to_string());
        options::normal_config(radius, p.min_neighbours, unit, p.min_radius_px).map_err(|e| {
            format!(
                "normals.radius_px {radius}, normals.unit_depth_mm {unit}, normals.min_radius_px {}, normals.min_neighbours {}: {e}",
                shown(p.min_radius_px.map(u16::from)),
                shown(p.min_neighbours)
            )
        })?
    };
    let grid = GridConfig {
        cells_x: p.cells_x.unwrap_or(d.grid.cells_x),
        cells_y: p.cells_y.unwrap_or(d.grid.cells_y),
        resolution_mm: match p.resolution_m {
            Some(m) => options::resolution_mm(m)?,
            None => d.grid.resolution_mm,
        },
        aggregation: p.aggregation.unwrap_or(d.grid.aggregation),
    };
    grid.validate().map_err(|e| {
        format!(
            "grid.cells_x {} x grid.cells_y {}: {e}",
            grid.cells_x, grid.cells_y
        )
    })?;
    let weights = |w: Option<f64>, default: Weights, key: &str| match w {
        None => Ok(default),
        Some(w) => Weights::from_first(w).map_err(|e| format!("{key} {w:?}: {e}")),
    };
    let pipeline = PipelineSettings {
        normals,
        slope_cost,
        grid,
        semantic: p.semantic.unwrap_or(d.semantic),
        roughness: p.roughness.unwrap_or(d.roughness),
        appearance_weights: weights(p.w_semantic, d.appearance_weights, "weights.semantic")?,
        hybrid_weights: weights(p.w_appearance, d.hybrid_weights, "weights.appearance")?,
        one_sided: p.one_sided.unwrap_or(d.one_sided),
        integrity_period: p.integrity_period.unwrap_or(d.integrity_period),
        class_veto: class_veto(p, d.class_veto)?,
        semantic_veto: semantic_veto(p, d.semantic_veto)?,
    };
    let n = NodeParams::default();
    let node = NodeParams {
        rgb_topic: p.rgb_topic.clone().unwrap_or(n.rgb_topic),
        depth_topic: p.depth_topic.clone().unwrap_or(n.depth_topic),
        camera_info_topic: p.camera_info_topic.clone().unwrap_or(n.camera_info_topic),
        slop_ms: p.slop_ms.unwrap_or(n.slop_ms),
        queue: p.queue.unwrap_or(n.queue),
        world_frame: p.world_frame.clone().unwrap_or(n.world_frame),
        world_size_m: p.world_size_m.unwrap_or(n.world_size_m),
        world_hold_frames: p.world_hold_frames.unwrap_or(n.world_hold_frames),
        world_origin: p.world_origin.or(n.world_origin),
    };
    Ok((pipeline, node))
}

/// The class veto from the `class_veto.*` keys, each unset one from `default` (confidence
/// and share are ignored under `class_veto.class: off`; with the default off, a file that
/// turns the veto on names all three).
fn class_veto(p: &ParamValues, default: Option<ClassVeto>) -> Result<Option<ClassVeto>, String> {
    let class = match p.veto_class {
        Some(c) => c,
        None if p.veto_confidence.is_none() && p.veto_share.is_none() => return Ok(default),
        None => default.map(ClassVeto::class),
    };
    let Some(class) = class else {
        return Ok(None);
    };
    let q15 = |v: Option<f64>, d: Option<u16>, key: &str| {
        v.and_then(options::fraction_q15)
            .or(d)
            .ok_or_else(|| format!("{key}: needed with class_veto.class (no default)"))
    };
    let conf = q15(
        p.veto_confidence,
        default.map(ClassVeto::confidence),
        "class_veto.confidence",
    )?;
    let share = q15(
        p.veto_share,
        default.map(|v| v.share().0),
        "class_veto.share",
    )?;
    ClassVeto::new(class, conf, Cost(share))
        .map(Some)
        .ok_or_else(|| {
            format!("class_veto: confidence {conf} and share {share} (Q15) must be in 1..=32768")
        })
}

/// The semantic veto from the `semantic_veto.*` keys: the threshold from the file or
/// `default` (`off` turns it off), the floor from the file, else `default`'s, else 1.0.
fn semantic_veto(p: &ParamValues, default: Option<Veto>) -> Result<Option<Veto>, String> {
    let threshold = match p.semantic_threshold {
        Some(t) => t.and_then(options::fraction_q15).map(Cost),
        None if p.semantic_floor.is_none() => return Ok(default),
        None => default.map(Veto::threshold),
    };
    let Some(threshold) = threshold else {
        return Ok(None);
    };
    let floor = p
        .semantic_floor
        .and_then(options::fraction_q15)
        .map(Cost)
        .or(default.map(Veto::floor))
        .unwrap_or(Cost::ONE);
    Veto::new(threshold, floor).map(Some).ok_or_else(|| {
        format!(
            "semantic_veto: threshold {} and floor {} (Q15) must be in 1..=32768",
            threshold.0, floor.0
        )
    })
}

/// The command-line value if the flag was given, else the file's (if a file was given), else
/// the command line's default.
pub fn pick<T>(given_on_command_line: bool, cli: T, file: Option<T>) -> T {
    match file {
        Some(f) if !given_on_command_line => f,
        _ => cli,
    }
}

/// The camera topics and the pairing slop of `regolith bag` and `regolith ros`.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraTopics {
    pub rgb: String,
    pub depth: String,
    pub camera_info: String,
    pub slop_ms: f64,
}

/// Each of `cli`'s values where its flag was given on the command line (`given(flag id)`),
/// else the file's, else `cli`'s (the flag's default), as [`pick`].
pub fn camera_topics(
    given: &dyn Fn(&str) -> bool,
    cli: CameraTopics,
    file: Option<&NodeParams>,
) -> CameraTopics {
    CameraTopics {
        rgb: pick(
            given("rgb_topic"),
            cli.rgb,
            file.map(|n| n.rgb_topic.clone()),
        ),
        depth: pick(
            given("depth_topic"),
            cli.depth,
            file.map(|n| n.depth_topic.clone()),
        ),
        camera_info: pick(
            given("camera_info_topic"),
            cli.camera_info,
            file.map(|n| n.camera_info_topic.clone()),
        ),
        slop_ms: pick(given("slop_ms"), cli.slop_ms, file.map(|n| n.slop_ms)),
    }
}

/// One stderr note naming the sections of `params` that were for other nodes, if any.
pub fn note_skipped(params: &Params, path: Option<&Path>) {
    if !params.skipped_sections.is_empty() {
        eprintln!(
            "regolith: {}: sections for other nodes skipped: {}",
            path.map(|p| p.display().to_string()).unwrap_or_default(),
            params.skipped_sections.join(", ")
        );
    }
}
