//! `--params FILE.yaml` parsing (runner/src/params_file.rs): the ROS 2 layout, nested and
//! dotted keys, wildcard sections, and one clear error per kind of mistake. The shipped
//! defaults file is compared with the core's constants.

use regolith_core::appearance_cost::ReductionTable;
use regolith_core::class_veto::ClassVeto;
use regolith_core::cost::Cost;
use regolith_core::fusion::{UnknownPolicy, Weights};
use regolith_core::grid::{Aggregation, GridConfig};
use regolith_core::normals::NormalConfig;
use regolith_core::pipeline::{APPEARANCE_WEIGHTS, HYBRID_WEIGHTS, INTEGRITY_PERIOD};
use regolith_core::slope_cost::SlopeCostParams;
use regolith_core::source_veto::Veto;
use regolith_runner::params_file::{
    load, parse, Params, DEFAULT_WORLD_HOLD_FRAMES, DEFAULT_WORLD_SIZE_M,
};
use regolith_runner::pipeline_settings::{DEFAULT_CLASS_VETO, DEFAULT_SEMANTIC_VETO};
use std::path::Path;

fn ok(text: &str) -> Params {
    parse(text).unwrap_or_else(|e| panic!("{text}\n-> {e}"))
}

fn err(text: &str) -> String {
    match parse(text) {
        Ok(p) => panic!("accepted:\n{text}\n-> {p:?}"),
        Err(e) => e,
    }
}

/// Asserts that the error of `text` contains every needle.
fn refused(text: &str, needles: &[&str]) {
    let e = err(text);
    for n in needles {
        assert!(e.contains(n), "{text}\n-> {e}\n(missing {n:?})");
    }
}

#[test]
fn shipped_file_is_exactly_the_built_in_defaults() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("ros/params/regolith_node.yaml");
    let p = load(&path).unwrap();
    let s = &p.pipeline;
    assert_eq!(s.slope_cost, SlopeCostParams::DEFAULT);
    assert_eq!(s.normals, NormalConfig::DEFAULT);
    assert_eq!(s.grid, GridConfig::DEFAULT);
    assert_eq!(s.semantic, ReductionTable::SEMANTIC);
    assert_eq!(s.roughness, ReductionTable::ROUGHNESS);
    assert_eq!(s.appearance_weights, APPEARANCE_WEIGHTS);
    assert_eq!(s.hybrid_weights, HYBRID_WEIGHTS);
    assert_eq!(s.one_sided, UnknownPolicy::Strict);
    assert_eq!(s.integrity_period, INTEGRITY_PERIOD);
    // The host's class veto default: sand (class 2), 0.8 and 0.5 in Q15.
    assert_eq!(s.class_veto, ClassVeto::new(2, 26214, Cost(16384)));
    assert_eq!(s.class_veto, DEFAULT_CLASS_VETO);
    // The host's semantic veto default: 0.9 (Q15 29491), lethal.
    assert_eq!(s.semantic_veto, Veto::lethal(Cost(29491)));
    assert_eq!(s.semantic_veto, DEFAULT_SEMANTIC_VETO);
    let n = regolith_ros::NodeConfig::default();
    assert_eq!(p.node.rgb_topic, n.rgb_topic);
    assert_eq!(p.node.depth_topic, n.depth_topic);
    assert_eq!(p.node.camera_info_topic, n.camera_info_topic);
    assert_eq!((p.node.slop_ms * 1e6).round() as u64, n.slop_ns);
    assert_eq!(usize::from(p.node.queue), n.queue);
    assert_eq!(p.node.world_frame, n.world_frame);
    assert_eq!(p.node.world_size_m, DEFAULT_WORLD_SIZE_M);
    assert_eq!(p.node.world_hold_frames, DEFAULT_WORLD_HOLD_FRAMES);
    assert_eq!(p.node.world_origin, None);
    // The file states every parameter (none is left to a default).
    let v = &p.values;
    let set = [
        v.t_soft_deg.is_some(),
        v.t_deg.is_some(),
        v.radius_px.is_some(),
        v.unit_depth_mm.is_some(),
        v.min_radius_px.is_some(),
        v.min_neighbours.is_some(),
        v.w_semantic.is_some(),
        v.w_appearance.is_some(),
        v.one_sided.is_some(),
        v.cells_x.is_some(),
        v.cells_y.is_some(),
        v.resolution_m.is_some(),
        v.aggregation.is_some(),
        v.semantic.is_some(),
        v.roughness.is_some(),
        v.integrity_period.is_some(),
        v.veto_class.is_some(),
        v.veto_confidence.is_some(),
        v.veto_share.is_some(),
        v.world_frame.is_some(),
        v.world_size_m.is_some(),
        v.world_hold_frames.is_some(),
        v.rgb_topic.is_some(),
        v.depth_topic.is_some(),
        v.camera_info_topic.is_some(),
        v.slop_ms.is_some(),
        v.queue.is_some(),
    ];
    assert!(set.iter().all(|&b| b), "{v:?}");
    assert!(p.skipped_sections.is_empty());
}

const NESTED: &str = "\
regolith_node:
  ros__parameters:
    slope_cost:
      t_soft_deg: 20
      t_deg: 60.5
    normals:
      radius_px: 3
    weights:
      semantic: 0.25
      appearance: 0.75
    one_sided: use_known
    grid:
      cells_x: 64
      cells_y: 32
      resolution_m: 0.05
      aggregation: max
    reduction:
      semantic: [1.0, 0.5, 0.25, 0]
      roughness: [0.9, 0.6, 0.3, 0.0]
    integrity_period: 10
    rgb_topic: /cam/rgb
    depth_topic: '/cam/depth'
    camera_info_topic: \"/cam/info\"
    slop_ms: 5
    queue: 8
";

const DOTTED: &str = "\
/regolith_node:
  ros__parameters:
    slope_cost.t_soft_deg: 20
    slope_cost.t_deg: 60.5
    normals.radius_px: 3
    weights.semantic: 0.25
    weights.appearance: 0.75
    one_sided: use_known
    grid.cells_x: 64
    grid: {cells_y: 32, resolution_m: 0.05}
    grid.aggregation: max
    reduction.semantic: [1.0, 0.5, 0.25, 0]
    reduction.roughness:
      - 0.9
      - 0.6
      - 0.3
      - 0.0
    integrity_period: 10
    rgb_topic: /cam/rgb
    depth_topic: /cam/depth
    camera_info_topic: /cam/info
    slop_ms: 5.0
    queue: 8
";

#[test]
fn adaptive_window_keys_reach_the_normal_configuration() {
    let p = ok("regolith_node:\n  ros__parameters:\n    normals.unit_depth_mm: 40\n    normals.radius_px: 7\n    normals.min_radius_px: 3\n");
    // min_neighbours unset: more than half of the smallest (7x7) window.
    assert_eq!(
        p.pipeline.normals,
        NormalConfig {
            radius_px: 7,
            min_neighbours: 25,
            unit_depth_mm: 40,
            min_radius_px: 3,
        }
    );
}

#[test]
fn nested_and_dotted_layouts_give_the_same_settings() {
    let a = ok(NESTED);
    let b = ok(DOTTED);
    assert_eq!(a.pipeline, b.pipeline);
    assert_eq!(a.node, b.node);
    let s = &a.pipeline;
    // Against values computed here from the definitions, not by the parser.
    assert_eq!(
        s.slope_cost,
        SlopeCostParams::from_degrees(20.0, 60.5).unwrap()
    );
    assert_eq!(
        s.normals,
        NormalConfig {
            radius_px: 3,
            min_neighbours: 25, // more than half of the 7x7 window
            unit_depth_mm: 0,
            min_radius_px: 3,
        }
    );
    assert_eq!(s.appearance_weights, Weights::new(8192, 24576).unwrap());
    assert_eq!(s.hybrid_weights, Weights::new(24576, 8192).unwrap());
    assert_eq!(s.one_sided, UnknownPolicy::UseKnown);
    assert_eq!(
        s.grid,
        GridConfig {
            cells_x: 64,
            cells_y: 32,
            resolution_mm: 50,
            aggregation: Aggregation::Max
        }
    );
    assert_eq!(s.semantic.values(), &[32768, 16384, 8192, 0]);
    assert_eq!(
        s.roughness,
        ReductionTable::new(&[29491, 19661, 9830, 0]).unwrap()
    );
    assert_eq!(s.integrity_period, 10);
    assert_eq!(a.node.rgb_topic, "/cam/rgb");
    assert_eq!(a.node.depth_topic, "/cam/depth");
    assert_eq!(a.node.camera_info_topic, "/cam/info");
    assert_eq!(a.node.slop_ms, 5.0);
    assert_eq!(a.node.queue, 8);
}

#[test]
fn wildcard_applies_first_and_the_node_section_overrides_it() {
    // The node's section comes first in the file; the wildcard still does not override it.
    let p = ok("\
regolith_node:
  ros__parameters:
    weights.semantic: 0.5
/**:
  ros__parameters:
    use_sim_time: true
    weights:
      semantic: 0.25
      appearance: 0.75
other_node:
  ros__parameters:
    anything: [1, 2]
");
    assert_eq!(p.pipeline.appearance_weights, Weights::EQUAL);
    assert_eq!(
        p.pipeline.hybrid_weights,
        Weights::new(24576, 8192).unwrap()
    );
    assert_eq!(p.skipped_sections, vec!["other_node".to_string()]);
    // A wildcard alone configures the node; unset values keep the defaults.
    let w = ok("/**:\n  ros__parameters:\n    queue: 2\n");
    assert_eq!(w.node.queue, 2);
    assert_eq!(
        w.pipeline,
        regolith_runner::pipeline_settings::PipelineSettings::DEFAULT
    );
}

#[test]
fn every_mistake_is_an_error_naming_the_key_and_value() {
    let node = |body: &str| format!("regolith_node:\n  ros__parameters:\n{body}");
    // Unknown key (a typo), nested or dotted, with its line.
    refused(
        &node("    weights:\n      semantik: 0.5\n"),
        &[
            "weights.semantik",
            "unknown parameter",
            "line 4",
            "weights.semantic",
        ],
    );
    refused(&node("    tsoft: 30\n"), &["tsoft", "unknown parameter"]);
    // Wrong types.
    refused(
        &node("    grid.cells_x: ten\n"),
        &["grid.cells_x", "\"ten\"", "not an integer"],
    );
    refused(
        &node("    grid.cells_x: 10.5\n"),
        &["grid.cells_x", "10.5", "not an integer"],
    );
    refused(&node("    queue: \"4\"\n"), &["queue", "not an integer"]);
    refused(
        &node("    weights.semantic: high\n"),
        &["weights.semantic", "\"high\"", "not a number"],
    );
    refused(
        &node("    weights.semantic: .nan\n"),
        &["weights.semantic", "not a finite number"],
    );
    refused(
        &node("    weights.semantic: [0.5]\n"),
        &["weights.semantic", "a list"],
    );
    refused(&node("    rgb_topic: 5\n"), &["rgb_topic", "not a string"]);
    refused(&node("    rgb_topic: ''\n"), &["rgb_topic", "topic name"]);
    refused(
        &node("    one_sided: maybe\n"),
        &["one_sided", "\"maybe\"", "strict, use_known"],
    );
    refused(
        &node("    grid.aggregation: median\n"),
        &["grid.aggregation", "mean, max"],
    );
    refused(
        &node("    use_sim_time: 1\n"),
        &["use_sim_time", "true or false"],
    );
    // Out of range.
    refused(
        &node("    weights.semantic: 1.5\n"),
        &["weights.semantic", "1.5", "0..=1"],
    );
    refused(
        &node("    weights.appearance: -0.1\n"),
        &["weights.appearance", "-0.1"],
    );
    refused(
        &node("    slope_cost.t_deg: 95\n"),
        &["slope_cost.t_deg", "95"],
    );
    refused(
        &node("    slope_cost.t_soft_deg: 40\n    slope_cost.t_deg: 35\n"),
        &[
            "slope_cost.t_soft_deg 40",
            "slope_cost.t_deg 35",
            "t_soft < t",
        ],
    );
    refused(
        &node("    slope_cost.t_soft_deg: 75\n"),
        &["slope_cost.t_soft_deg 75"],
    );
    refused(
        &node("    normals.radius_px: 8\n"),
        &["normals.radius_px", "8", "1..=7"],
    );
    refused(
        &node("    normals.min_neighbours: 26\n"),
        &["normals.min_neighbours 26", "3..=25"],
    );
    // The adaptive window's smallest radius is at most the largest, and min_neighbours
    // must fit the smallest window (3x3 here: 9 points).
    refused(
        &node("    normals.unit_depth_mm: 40\n    normals.radius_px: 3\n    normals.min_radius_px: 4\n"),
        &["normals.min_radius_px 4", "1..=3"],
    );
    refused(
        &node("    normals.unit_depth_mm: 40\n    normals.min_radius_px: 1\n    normals.min_neighbours: 10\n"),
        &["normals.min_neighbours 10", "3..=9"],
    );
    refused(
        &node("    normals.min_radius_px: 0\n"),
        &["normals.min_radius_px", "0"],
    );
    refused(
        &node("    grid.cells_x: 0\n"),
        &["grid.cells_x", "0 is not in 1..=65535"],
    );
    refused(
        &node("    grid.cells_x: 4096\n    grid.cells_y: 2048\n"),
        &["grid.cells_x 4096 x grid.cells_y 2048"],
    );
    refused(
        &node("    grid.resolution_m: 0.0015\n"),
        &["grid.resolution_m", "whole number of millimetres"],
    );
    refused(
        &node("    grid.resolution_m: 0\n"),
        &["grid.resolution_m", "0"],
    );
    refused(&node("    slop_ms: 20000\n"), &["slop_ms", "20000"]);
    refused(&node("    queue: 65\n"), &["queue", "65 is not in 1..=64"]);
    refused(
        &node("    integrity_period: 0\n"),
        &["integrity_period", "0 is not in"],
    );
    // Tables: four values each, each in 0..=1.
    refused(
        &node("    reduction.semantic: [0.8, 0.7, 0.5]\n"),
        &[
            "reduction.semantic",
            "3 values; expected 4",
            "soil, bedrock, sand, big rock",
        ],
    );
    refused(
        &node("    reduction.roughness: [0.8, 0.7, 0.5, 0.1, 0.0]\n"),
        &["reduction.roughness", "5 values", "LV0, LV1, LV2, LV3"],
    );
    refused(
        &node("    reduction.roughness: 0.5\n"),
        &["reduction.roughness", "expected a list of 4"],
    );
    refused(
        &node("    reduction.semantic: [0.8, 0.7, 1.5, 0]\n"),
        &["reduction.semantic", "1.5"],
    );
    refused(
        &node("    reduction.semantic: [0.8, 0.7, x, 0]\n"),
        &["reduction.semantic", "\"x\""],
    );
    // One key twice, nested and dotted, or in both spellings of the node's name.
    refused(
        &node("    grid.cells_x: 10\n    grid:\n      cells_x: 20\n"),
        &["grid.cells_x", "given twice (lines 3 and 5)"],
    );
    refused(
        "regolith_node:\n  ros__parameters:\n    queue: 2\n/regolith_node:\n  ros__parameters:\n    queue: 3\n",
        &["queue", "given twice"],
    );
    // The layout itself.
    refused("regolith_node:\n  queue: 2\n", &["ros__parameters"]);
    refused(
        "regolith_node:\n  ros__parameters: 5\n",
        &["expected a mapping of parameters"],
    );
    refused(
        "regolith_nod:\n  ros__parameters:\n    queue: 2\n",
        &["no section for regolith_node", "regolith_nod"],
    );
    refused("regolith_node: [\n", &["line"]);
}

#[test]
fn an_oversized_or_missing_file_is_refused_before_parsing() {
    let dir = std::env::temp_dir().join(format!("regolith-params-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let big = dir.join("big.yaml");
    let line = "# padding\n".repeat(120_000);
    std::fs::write(
        &big,
        format!("regolith_node:\n  ros__parameters: {{}}\n{line}"),
    )
    .unwrap();
    let e = load(&big).unwrap_err();
    assert!(e.contains("big.yaml"), "{e}");
    let e = load(&dir.join("missing.yaml")).unwrap_err();
    assert!(e.contains("missing.yaml"), "{e}");
    let bad = dir.join("bad.yaml");
    std::fs::write(&bad, "regolith_node:\n  ros__parameters:\n    queue: 0\n").unwrap();
    let e = load(&bad).unwrap_err();
    assert!(
        e.starts_with(&bad.display().to_string()) && e.contains("queue"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_class_veto_keys_set_turn_off_and_refuse() {
    let node = |body: &str| format!("regolith_node:\n  ros__parameters:\n{body}");
    // Silent file: the host default.
    assert_eq!(
        ok(&node("    queue: 4\n")).pipeline.class_veto,
        DEFAULT_CLASS_VETO
    );
    // All three, nested: rounded to Q15 (0.6 -> 19661, 0.25 -> 8192).
    let p = ok(&node(
        "    class_veto:\n      class: bedrock\n      confidence: 0.6\n      share: 0.25\n",
    ));
    assert_eq!(p.pipeline.class_veto, ClassVeto::new(1, 19661, Cost(8192)));
    // One key, dotted: the others from the default (sand, 0.8).
    let p = ok(&node("    class_veto.share: 1\n"));
    assert_eq!(p.pipeline.class_veto, ClassVeto::new(2, 26214, Cost::ONE));
    let p = ok(&node("    class_veto.class: big_rock\n"));
    assert_eq!(p.pipeline.class_veto, ClassVeto::new(3, 26214, Cost(16384)));
    // Off: the paper's map.
    assert_eq!(
        ok(&node("    class_veto.class: off\n")).pipeline.class_veto,
        None
    );
    // A tiny positive value is one Q15 step, never the refused 0.
    let p = ok(&node("    class_veto.confidence: 0.000001\n"));
    assert_eq!(p.pipeline.class_veto, ClassVeto::new(2, 1, Cost(16384)));
    // Mistakes name the key and the value.
    refused(
        &node("    class_veto.class: mud\n"),
        &["class_veto.class", "\"mud\"", "sand", "off", "line 3"],
    );
    refused(
        &node("    class_veto.class: 2\n"),
        &["class_veto.class", "not a string"],
    );
    for bad in ["0", "1.5", "-0.2", ".nan"] {
        refused(
            &node(&format!("    class_veto.confidence: {bad}\n")),
            &["class_veto.confidence", "line 3"],
        );
        refused(
            &node(&format!("    class_veto.share: {bad}\n")),
            &["class_veto.share", "line 3"],
        );
    }
}

#[test]
fn the_semantic_veto_keys_set_turn_off_and_refuse() {
    let node = |body: &str| format!("regolith_node:\n  ros__parameters:\n{body}");
    let veto = |body: &str| ok(&node(body)).pipeline.semantic_veto;
    // Silent file: the host default.
    assert_eq!(veto("    queue: 4\n"), DEFAULT_SEMANTIC_VETO);
    // Both, nested: rounded to Q15 (0.75 -> 24576, 0.6 -> 19661).
    assert_eq!(
        veto("    semantic_veto:\n      threshold: 0.75\n      floor: 0.6\n"),
        Veto::new(Cost(24576), Cost(19661))
    );
    // One key: the other from the default (0.9, lethal).
    assert_eq!(
        veto("    semantic_veto.floor: 0.6\n"),
        Veto::new(Cost(29491), Cost(19661))
    );
    assert_eq!(
        veto("    semantic_veto.threshold: 1\n"),
        Veto::lethal(Cost::ONE)
    );
    // Off: the paper's map (a floor beside it is ignored).
    assert_eq!(veto("    semantic_veto.threshold: off\n"), None);
    assert_eq!(
        veto("    semantic_veto:\n      threshold: off\n      floor: 0.5\n"),
        None
    );
    // Mistakes name the key and the value.
    refused(
        &node("    semantic_veto.threshold: never\n"),
        &["semantic_veto.threshold", "\"never\"", "off", "line 3"],
    );
    for bad in ["0", "1.5", "-0.2", ".nan"] {
        for key in ["semantic_veto.threshold", "semantic_veto.floor"] {
            refused(&node(&format!("    {key}: {bad}\n")), &[key, "line 3"]);
        }
    }
}

#[test]
fn the_world_map_keys_set_turn_off_and_refuse() {
    let node = |body: &str| format!("regolith_node:\n  ros__parameters:\n{body}");
    let p = ok(&node(
        "    world_map:\n      frame: odom\n      size_m: 60.5\n      hold_frames: 5\n      origin: [-30, 12.5]\n",
    ));
    assert_eq!(p.node.world_frame.as_deref(), Some("odom"));
    assert_eq!(p.node.world_size_m, 60.5);
    assert_eq!(p.node.world_hold_frames, 5);
    assert_eq!(p.node.world_origin, Some((-30.0, 12.5)));
    // Silent: none; "": none, said explicitly.
    assert_eq!(ok(&node("    queue: 4\n")).node.world_frame, None);
    let p = ok(&node("    world_map.frame: \"\"\n"));
    assert_eq!(
        (p.node.world_frame, p.values.world_frame),
        (None, Some(None))
    );
    refused(
        &node("    world_map.frame: my frame\n"),
        &["world_map.frame", "line 3", "without spaces"],
    );
    for bad in ["0", "-1", "409.7", ".nan", "x"] {
        refused(
            &node(&format!("    world_map.size_m: {bad}\n")),
            &["world_map.size_m", "line 3"],
        );
    }
    refused(
        &node("    world_map.hold_frames: 256\n"),
        &["world_map.hold_frames", "0..=255"],
    );
    for bad in ["[1]", "[1, 2, 3]", "[2e6, 0]", "5"] {
        refused(
            &node(&format!("    world_map.origin: {bad}\n")),
            &["world_map.origin", "line 3"],
        );
    }
}
