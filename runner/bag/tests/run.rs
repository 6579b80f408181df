//! `run_bag` end to end with a frame function of the test's own, and the one-line errors of
//! the bag path (missing topic, unknown encoding, truncated bag, wrong size, no camera_info,
//! no transform), each leaving no output bag behind.

use regolith_bag::image::{depth16_image, rgb8_image};
use regolith_bag::messages::builtin_interfaces::Time;
use regolith_bag::messages::nav_msgs::OccupancyGrid;
use regolith_bag::messages::sensor_msgs::{CameraInfo, Image};
use regolith_bag::messages::std_msgs::Header;
use regolith_bag::messages::tf2_msgs::TFMessage;
use regolith_bag::qos::Durability;
use regolith_bag::read::InputBag;
use regolith_bag::tf::transform_stamped;
use regolith_bag::write::write_bag_atomic;
use regolith_bag::{
    run_bag, BagErrorKind, BagOptions, FrameLayers, GridShape, Layer, Overlay, PairedFrame,
};
use regolith_io::pose::RigidTransform;
use std::path::{Path, PathBuf};

const T0: u64 = 1_700_000_000_000_000_000;
const W: u32 = 8;
const H: u32 = 6;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("regolith-bag-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn header(ns: u64) -> Header {
    Header {
        stamp: Time::from_nanos(ns).unwrap(),
        frame_id: "cam".to_string(),
    }
}

#[derive(Clone)]
struct Input {
    frames: usize,
    rgb_encoding: &'static str,
    depth_width: u32,
    camera_info: bool,
    tf_static: bool,
    depth_message_encoding: &'static str,
}

impl Default for Input {
    fn default() -> Self {
        Input {
            frames: 3,
            rgb_encoding: "rgb8",
            depth_width: W,
            camera_info: true,
            tf_static: true,
            depth_message_encoding: "cdr",
        }
    }
}

/// A camera bag: RGB pixel value = frame index, depth = 1000 + index mm, 10 Hz, depth 3 ms
/// after RGB.
fn write_input(path: &Path, input: &Input) {
    write_bag_atomic(path, |w| {
        let rgb = w.add_topic::<Image>("/camera/color/image_raw", Durability::Volatile)?;
        let depth = if input.depth_message_encoding == "cdr" {
            Some(w.add_topic::<Image>("/camera/depth/image_raw", Durability::Volatile)?)
        } else {
            None
        };
        let info = w.add_topic::<CameraInfo>("/camera/color/camera_info", Durability::Volatile)?;
        let tf = w.add_topic::<TFMessage>("/tf_static", Durability::TransientLocal)?;
        if input.tf_static {
            let t = RigidTransform {
                rotation: regolith_io::pose::mast_tilt_rotation(20.0),
                translation_m: [0.2, 0.0, 1.0],
            };
            let msg = TFMessage {
                transforms: vec![transform_stamped(
                    "base_link",
                    "cam",
                    Time::from_nanos(T0).unwrap(),
                    &t,
                )],
            };
            w.write(tf, T0, &msg)?;
        }
        for i in 0..input.frames {
            let t = T0 + i as u64 * 100_000_000;
            if input.camera_info {
                let ci = CameraInfo {
                    header: header(t),
                    width: W,
                    height: H,
                    k: [10.0, 0.0, 3.5, 0.0, 10.0, 2.5, 0.0, 0.0, 1.0],
                    ..Default::default()
                };
                w.write(info, t, &ci)?;
            }
            let mut img = rgb8_image(header(t), W, H, vec![i as u8; (W * H * 3) as usize]);
            img.encoding = input.rgb_encoding.to_string();
            w.write(rgb, t + 1, &img)?;
            let d = vec![1000 + i as u16; (input.depth_width * H) as usize];
            if let Some(depth) = depth {
                w.write(
                    depth,
                    t + 3_000_001,
                    &depth16_image(header(t + 3_000_000), input.depth_width, H, &d),
                )?;
            }
        }
        Ok(())
    })
    .unwrap();
    if input.depth_message_encoding != "cdr" {
        // A channel whose message encoding is not CDR, written with the mcap crate directly.
        let mut bytes = std::fs::read(path).unwrap();
        let mut out = std::io::Cursor::new(Vec::new());
        {
            let mut w = mcap::Writer::new(&mut out).unwrap();
            for m in mcap::MessageStream::new(&bytes).unwrap() {
                w.write(&m.unwrap()).unwrap();
            }
            let ch = w
                .add_channel(
                    0,
                    "/camera/depth/image_raw",
                    input.depth_message_encoding,
                    &Default::default(),
                )
                .unwrap();
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: ch,
                    sequence: 0,
                    log_time: T0,
                    publish_time: T0,
                },
                b"{}",
            )
            .unwrap();
            w.finish().unwrap();
        }
        bytes = out.into_inner();
        std::fs::write(path, bytes).unwrap();
    }
}

/// The test's frame function: a 4 x 2 grid; geometry cost = depth mm * 10 of the first pixel
/// in Q15 (1000 mm -> 10000), semantic all unknown, hybrid cell j = j * 8192.
fn frame_fn(
    seen: &mut Vec<(usize, u64, u8, u16)>,
) -> impl FnMut(&PairedFrame) -> Result<FrameLayers, String> + '_ {
    move |f: &PairedFrame| {
        seen.push((
            f.index,
            f.depth_stamp
                .to_nanos()
                .unwrap_or(0)
                .wrapping_sub(f.header.stamp.to_nanos().unwrap_or(0)),
            f.rgb[0],
            f.depth_mm[0],
        ));
        let g = f.depth_mm[0].saturating_mul(10);
        Ok(FrameLayers {
            grid: GridShape {
                cells_x: 4,
                cells_y: 2,
                resolution_m: 0.25,
            },
            layers: vec![
                (
                    Layer::Hybrid,
                    (0..8).map(|j| (j * 8192).min(32768) as u16).collect(),
                ),
                (Layer::Semantic, vec![0xFFFF; 8]),
                (Layer::Geometry, vec![g; 8]),
            ],
            overlays: vec![Overlay {
                name: "semantic_overlay".to_string(),
                width: 2,
                height: 1,
                rgb: vec![f.rgb[0]; 6],
            }],
            world: None,
        })
    }
}

#[test]
fn run_bag_writes_grids_with_metadata_and_values() {
    let dir = tmp("ok");
    let (inp, out) = (dir.join("in.mcap"), dir.join("out.mcap"));
    write_input(&inp, &Input::default());
    let mut seen = Vec::new();
    let report = run_bag(&inp, &out, &BagOptions::default(), &mut frame_fn(&mut seen)).unwrap();
    assert_eq!(
        (report.rgb_frames, report.depth_frames, report.pairs),
        (3, 3, 3)
    );
    assert_eq!(
        seen,
        vec![
            (0, 3_000_000, 0, 1000),
            (1, 3_000_000, 1, 1001),
            (2, 3_000_000, 2, 1002)
        ]
    );
    let topics = [
        "/regolith/hybrid_grid",
        "/regolith/semantic_grid",
        "/regolith/geometry_grid",
    ];
    let bag = InputBag::open(
        &out,
        1 << 30,
        &[
            topics[0],
            topics[1],
            topics[2],
            "/regolith/semantic_overlay",
        ],
    )
    .unwrap();
    let hybrid = bag.messages::<OccupancyGrid>(topics[0], "hybrid").unwrap();
    assert_eq!(hybrid.len(), 3);
    for (i, (log, g)) in hybrid.iter().enumerate() {
        let t = T0 + i as u64 * 100_000_000;
        assert_eq!(*log, t + 1, "log time of the RGB message");
        assert_eq!(g.header.stamp.to_nanos(), Some(t));
        assert_eq!(g.header.frame_id, "base_link");
        assert_eq!(
            (g.info.width, g.info.height, g.info.resolution),
            (4, 2, 0.25)
        );
        assert_eq!(
            (g.info.origin.position.x, g.info.origin.position.y),
            (-0.5, -0.25)
        );
        // j * 0.25 -> 0, 25, 50, 75, 100, then 100 (capped cost 1.0).
        assert_eq!(g.data, vec![0, 25, 50, 75, 100, 100, 100, 100]);
    }
    let semantic = bag
        .messages::<OccupancyGrid>(topics[1], "semantic")
        .unwrap();
    assert!(semantic.iter().all(|(_, g)| g.data == vec![-1; 8]));
    let geometry = bag
        .messages::<OccupancyGrid>(topics[2], "geometry")
        .unwrap();
    // 10000 / 32768 * 100 = 30.52 -> 31; 10010 -> 30.55 -> 31; 10020 -> 30.58 -> 31.
    assert!(geometry.iter().all(|(_, g)| g.data == vec![31; 8]));
    let overlays = bag
        .messages::<Image>("/regolith/semantic_overlay", "overlay")
        .unwrap();
    assert_eq!(overlays.len(), 3);
    assert_eq!(
        (overlays[2].1.encoding.as_str(), overlays[2].1.data.clone()),
        ("rgb8", vec![2; 6])
    );
    // The summary holds a Statistics record and chunk indexes; channels carry their QoS.
    let bytes = std::fs::read(&out).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let stats = summary.stats.unwrap();
    assert_eq!(stats.message_count, 12);
    assert!(!summary.chunk_indexes.is_empty());
    for ch in summary.channels.values() {
        assert_eq!(ch.message_encoding, "cdr");
        assert!(ch.metadata["offered_qos_profiles"].contains("reliability: 1"));
        assert_eq!(ch.schema.as_ref().unwrap().encoding, "ros2msg");
    }
    assert!(mcap::read::footer(&bytes).is_ok());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Runs the bag and returns the error, after checking that no output (nor a temporary) is left.
fn run_err(dir: &Path, inp: &Path, opts: &BagOptions) -> regolith_bag::BagError {
    let out = dir.join("out.mcap");
    let mut seen = Vec::new();
    let err = run_bag(inp, &out, opts, &mut frame_fn(&mut seen)).unwrap_err();
    assert!(!out.exists(), "a failed run left {}", out.display());
    let left: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "in.mcap")
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
    assert!(!err.line.contains('\n'), "one line: {}", err.line);
    err
}

#[test]
fn missing_topic_names_it_and_lists_the_bag_topics() {
    let dir = tmp("missing");
    let inp = dir.join("in.mcap");
    write_input(&inp, &Input::default());
    let opts = BagOptions {
        rgb_topic: "/front/rgb".to_string(),
        ..BagOptions::default()
    };
    let e = run_err(&dir, &inp, &opts);
    assert_eq!(e.kind, BagErrorKind::MissingTopic);
    assert!(e.line.contains("/front/rgb"), "{}", e.line);
    assert!(
        e.line
            .contains("/camera/color/image_raw (sensor_msgs/msg/Image, 3 messages)"),
        "{}",
        e.line
    );
    assert!(e.line.contains("/tf_static"), "{}", e.line);
}

#[test]
fn unknown_image_encoding_is_named() {
    let dir = tmp("encoding");
    let inp = dir.join("in.mcap");
    write_input(
        &inp,
        &Input {
            rgb_encoding: "yuv422",
            ..Input::default()
        },
    );
    let e = run_err(&dir, &inp, &BagOptions::default());
    assert_eq!(e.kind, BagErrorKind::UnknownEncoding);
    assert!(
        e.line.contains("unknown encoding 'yuv422'") && e.line.contains("/camera/color/image_raw"),
        "{}",
        e.line
    );
}

#[test]
fn unknown_message_encoding_is_named() {
    let dir = tmp("msg-encoding");
    let inp = dir.join("in.mcap");
    write_input(
        &inp,
        &Input {
            depth_message_encoding: "json",
            ..Input::default()
        },
    );
    let e = run_err(&dir, &inp, &BagOptions::default());
    assert_eq!(e.kind, BagErrorKind::UnknownEncoding, "{e}");
    assert!(
        e.line.contains("/camera/depth/image_raw") && e.line.contains("'json'"),
        "{}",
        e.line
    );
}

#[test]
fn truncated_bag_is_reported_at_every_cut() {
    let dir = tmp("truncated");
    let full = dir.join("full.mcap");
    write_input(&full, &Input::default());
    let bytes = std::fs::read(&full).unwrap();
    std::fs::remove_file(&full).unwrap();
    let inp = dir.join("in.mcap");
    // Cuts inside the data section (the summary starts well after the middle).
    for cut in [
        9,
        40,
        100,
        bytes.len() / 4,
        bytes.len() / 3,
        bytes.len() / 2,
    ] {
        std::fs::write(&inp, &bytes[..cut]).unwrap();
        let e = run_err(&dir, &inp, &BagOptions::default());
        assert_eq!(e.kind, BagErrorKind::Truncated, "cut at {cut}: {e}");
        assert!(
            e.line.contains("truncated bag") && e.line.contains("in.mcap"),
            "{}",
            e.line
        );
    }
    // Not an MCAP file at all.
    std::fs::write(&inp, b"hello world, no magic here").unwrap();
    assert_eq!(
        run_err(&dir, &inp, &BagOptions::default()).kind,
        BagErrorKind::Malformed
    );
}

#[test]
fn depth_of_another_size_is_a_wrong_size_error() {
    let dir = tmp("size");
    let inp = dir.join("in.mcap");
    write_input(
        &inp,
        &Input {
            depth_width: W - 2,
            ..Input::default()
        },
    );
    let e = run_err(&dir, &inp, &BagOptions::default());
    assert_eq!(e.kind, BagErrorKind::WrongSize);
    assert!(
        e.line.contains("wrong size") && e.line.contains("6x6") && e.line.contains("8x6"),
        "{}",
        e.line
    );
}

#[test]
fn no_camera_info_and_no_transform_are_named() {
    let dir = tmp("info");
    let inp = dir.join("in.mcap");
    write_input(
        &inp,
        &Input {
            camera_info: false,
            ..Input::default()
        },
    );
    let e = run_err(&dir, &inp, &BagOptions::default());
    assert_eq!(e.kind, BagErrorKind::MissingTopic);
    assert!(e.line.contains("/camera/color/camera_info"), "{}", e.line);
    write_input(
        &inp,
        &Input {
            tf_static: false,
            ..Input::default()
        },
    );
    let e = run_err(&dir, &inp, &BagOptions::default());
    assert_eq!(e.kind, BagErrorKind::NoTransform);
    assert!(
        e.line.contains("'cam'") && e.line.contains("base_link"),
        "{}",
        e.line
    );
}

#[test]
fn no_pair_within_the_slop_is_an_error() {
    let dir = tmp("slop");
    let inp = dir.join("in.mcap");
    write_input(&inp, &Input::default());
    let opts = BagOptions {
        slop_ns: 2_000_000,
        ..BagOptions::default()
    };
    let e = run_err(&dir, &inp, &opts);
    assert_eq!(e.kind, BagErrorKind::NoPairs);
}

#[test]
fn corrupted_bags_give_errors_not_panics() {
    // 300 copies of a valid bag with 1..=8 bytes overwritten at pseudo-random (LCG) places, or
    // cut at a pseudo-random length: every run returns (an error or a result), none panics,
    // and a failed one leaves no output.
    let dir = tmp("corrupt");
    let inp = dir.join("in.mcap");
    write_input(&inp, &Input::default());
    let good = std::fs::read(&inp).unwrap();
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = move || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        x >> 33
    };
    let out = dir.join("out.mcap");
    let mut errors = 0;
    for case in 0..300 {
        let mut bytes = good.clone();
        if case % 5 == 4 {
            bytes.truncate(next() as usize % good.len());
        } else {
            for _ in 0..1 + next() % 8 {
                let at = next() as usize % bytes.len();
                bytes[at] = next() as u8;
            }
        }
        std::fs::write(&inp, &bytes).unwrap();
        let mut seen = Vec::new();
        let result = run_bag(&inp, &out, &BagOptions::default(), &mut frame_fn(&mut seen));
        match result {
            Ok(_) => {
                std::fs::remove_file(&out).unwrap();
            }
            Err(e) => {
                errors += 1;
                assert!(!out.exists(), "case {case}: {e}");
                assert!(!e.line.contains('\n'), "case {case}: {e}");
            }
        }
    }
    // Most corruptions are detected (chunk CRCs are not checked, so a flipped payload byte
    // can pass as data).
    assert!(errors > 50, "{errors} errors in 300 corrupted bags");
    std::fs::remove_dir_all(&dir).unwrap();
}
