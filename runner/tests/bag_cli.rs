//! `regolith sim-bag` and `regolith bag` from the command line: a recording goes through the
//! hybrid pipeline into a grid bag, and each bag error is one `error: ` line on stderr that
//! names the problem, with exit code 1 and no output bag left behind.

use regolith_bag::messages::nav_msgs::OccupancyGrid;
use regolith_bag::messages::sensor_msgs::Image;
use regolith_bag::read::InputBag;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn regolith() -> Command {
    Command::new(env!("CARGO_BIN_EXE_regolith"))
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("regolith-bagcli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Two simulated frames at 256 x 256 (the embedded models' input size), recorded once.
fn sim_bag() -> &'static Path {
    static BAG: OnceLock<PathBuf> = OnceLock::new();
    BAG.get_or_init(|| {
        let bag = scratch("sim").join("sim.mcap");
        let out = regolith()
            .args([
                "sim-bag",
                "--frames",
                "2",
                "--render-size",
                "256",
                "--working-size",
                "256",
                "--out",
            ])
            .arg(&bag)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        bag
    })
}

/// Runs `regolith bag` and checks the failure shape; returns the error line.
fn bag_error(input: &Path, extra: &[&str]) -> String {
    let dir = scratch("err");
    let out_bag = dir.join("out.mcap");
    let out: Output = regolith()
        .arg("bag")
        .arg(input)
        .arg("--out")
        .arg(&out_bag)
        .args(extra)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "one line: {err}");
    assert!(lines[0].starts_with("error: "), "{err}");
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        0,
        "nothing left in the output folder"
    );
    lines[0].to_string()
}

#[test]
fn sim_bag_through_bag_gives_every_layer_per_frame() {
    let dir = scratch("ok");
    let out_bag = dir.join("grids.mcap");
    let layers = dir.join("layers");
    let out = regolith()
        .arg("bag")
        .arg(sim_bag())
        .arg("--out")
        .arg(&out_bag)
        .arg("--layers-dir")
        .arg(&layers)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let names = ["hybrid", "semantic", "roughness", "appearance", "geometry"];
    let topics: Vec<String> = names
        .iter()
        .map(|n| format!("/regolith/{n}_grid"))
        .collect();
    let keep: Vec<&str> = topics
        .iter()
        .map(String::as_str)
        .chain(["/regolith/semantic_overlay"])
        .collect();
    let bag = InputBag::open(&out_bag, 1 << 30, &keep).unwrap();
    let input = InputBag::open(sim_bag(), 1 << 30, &["/camera/color/image_raw"]).unwrap();
    let rgb = input
        .messages::<Image>("/camera/color/image_raw", "rgb")
        .unwrap();
    for (name, topic) in names.iter().zip(&topics) {
        let grids = bag.messages::<OccupancyGrid>(topic, name).unwrap();
        assert_eq!(grids.len(), 2, "{topic}");
        for (i, (_, g)) in grids.iter().enumerate() {
            assert_eq!(g.header.stamp, rgb[i].1.header.stamp);
            assert_eq!(g.header.frame_id, "base_link");
            assert_eq!((g.info.width, g.info.height), (100, 100));
            // The grid equals the raw layer: round(q * 100 / 32768), -1 for unknown.
            let npy = std::fs::read(layers.join(format!("{i:04}_{name}_q15.npy"))).unwrap();
            let arr = regolith_io::npy::parse_npy(&npy).unwrap();
            let q: Vec<u16> = arr
                .data
                .chunks_exact(2)
                .map(|b| u16::from_le_bytes([b[0], b[1]]))
                .collect();
            assert_eq!(q.len(), 10_000);
            let expected: Vec<i8> = q
                .iter()
                .map(|&v| {
                    if v == 0xFFFF {
                        -1
                    } else {
                        ((f64::from(v) / 32768.0) * 100.0).round() as i8
                    }
                })
                .collect();
            assert_eq!(g.data, expected, "{topic} frame {i}");
            assert!(
                g.data.iter().any(|&v| v >= 0),
                "{topic} frame {i} has known cells"
            );
        }
    }
    let overlays = bag
        .messages::<Image>("/regolith/semantic_overlay", "overlay")
        .unwrap();
    assert_eq!(overlays.len(), 2);
    assert_eq!((overlays[0].1.width, overlays[0].1.height), (256, 256));
}

#[test]
fn missing_topic_lists_what_the_bag_has() {
    let e = bag_error(sim_bag(), &["--rgb-topic", "/front/image"]);
    assert!(e.contains("missing topic /front/image"), "{e}");
    assert!(
        e.contains("/camera/color/image_raw (sensor_msgs/msg/Image, 2 messages)"),
        "{e}"
    );
}

#[test]
fn truncated_bag_is_named() {
    let bytes = std::fs::read(sim_bag()).unwrap();
    let dir = scratch("trunc");
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 3]).unwrap();
    let e = bag_error(&cut, &[]);
    assert!(e.contains("cut.mcap") && e.contains("truncated bag"), "{e}");
}

#[test]
fn a_depth_topic_of_colour_images_is_an_unknown_encoding() {
    // The RGB topic given as depth: rgb8 is not a depth encoding.
    let e = bag_error(sim_bag(), &["--depth-topic", "/camera/color/image_raw"]);
    assert!(
        e.contains("unknown encoding 'rgb8'") && e.contains("16UC1"),
        "{e}"
    );
}

#[test]
fn wrong_topic_type_and_bad_slop_are_refused() {
    let e = bag_error(sim_bag(), &["--camera-info-topic", "/tf"]);
    assert!(
        e.contains("/tf")
            && e.contains("tf2_msgs/msg/TFMessage")
            && e.contains("sensor_msgs/msg/CameraInfo"),
        "{e}"
    );
    let e = bag_error(sim_bag(), &["--slop-ms=20000"]);
    assert!(e.contains("--slop-ms") && e.contains("10000"), "{e}");
}

#[test]
fn the_input_bag_is_never_the_output() {
    let dir = scratch("same");
    let input = dir.join("in.mcap");
    std::fs::copy(sim_bag(), &input).unwrap();
    let before = std::fs::read(&input).unwrap();
    let link = dir.join("link.mcap");
    std::fs::hard_link(&input, &link).unwrap();
    for out_path in [&input, &link] {
        let out = regolith()
            .arg("bag")
            .arg(&input)
            .arg("--out")
            .arg(out_path)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(err.contains("is the input bag"), "{err}");
        assert_eq!(std::fs::read(&input).unwrap(), before, "input untouched");
    }
}
