//! Unit-level properties of the bag crate against hand-derived values: CDR bytes, schema
//! composition, image conversion, tf chains, approximate-time pairing.

use regolith_bag::cdr;
use regolith_bag::image::{depth_mm, metres_to_mm, rgb_pixels, ImageError};
use regolith_bag::messages::builtin_interfaces::Time;
use regolith_bag::messages::geometry_msgs::{Quaternion, Transform, TransformStamped, Vector3};
use regolith_bag::messages::sensor_msgs::Image;
use regolith_bag::messages::std_msgs::Header;
use regolith_bag::run::occupancy_value;
use regolith_bag::schema::full_text;
use regolith_bag::sync::{pair_frames, Pair};
use regolith_bag::tf::TfBuffer;

#[test]
fn header_cdr_bytes_are_the_plain_cdr_layout() {
    let h = Header {
        stamp: Time { sec: 1, nanosec: 2 },
        frame_id: "ab".to_string(),
    };
    let bytes = cdr::encode(&h).unwrap();
    // encapsulation CDR_LE, sec, nanosec, string length 3 (with NUL), "ab\0".
    let expected: Vec<u8> = vec![
        0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0,
    ];
    assert_eq!(bytes, expected);
    assert_eq!(cdr::decode::<Header>(&expected).unwrap(), h);
    // The same message big-endian decodes to the same value.
    let be: Vec<u8> = vec![
        0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3, b'a', b'b', 0,
    ];
    assert_eq!(cdr::decode::<Header>(&be).unwrap(), h);
}

#[test]
fn image_data_is_aligned_after_the_encoding_string() {
    let img = Image {
        header: Header::default(),
        height: 1,
        width: 1,
        encoding: "rgb8".to_string(),
        is_bigendian: 0,
        step: 3,
        data: vec![7, 8, 9],
    };
    let b = cdr::encode(&img).unwrap();
    // body: stamp 8, frame_id len 1 + NUL (4+1), pad to 16, height, width (24), encoding
    // len 5 + "rgb8\0" (33), is_bigendian (34), pad to 36, step (40), data len (44), data.
    let body = &b[4..];
    assert_eq!(body.len(), 47);
    assert_eq!(&body[24..33], &[5, 0, 0, 0, b'r', b'g', b'b', b'8', 0]);
    assert_eq!(&body[36..40], &[3, 0, 0, 0]);
    assert_eq!(&body[40..47], &[3, 0, 0, 0, 7, 8, 9]);
    assert_eq!(cdr::decode::<Image>(&b).unwrap(), img);
}

#[test]
fn cdr_decode_refuses_short_and_unknown_representations() {
    assert!(cdr::decode::<Header>(&[0, 1]).is_err());
    // XCDR2 little-endian (0x0007) is not plain CDR.
    assert!(cdr::decode::<Header>(&[0, 7, 0, 0, 0, 0, 0, 0])
        .unwrap_err()
        .contains("0x0007"));
    // A string length running past the end.
    assert!(cdr::decode::<Header>(&[0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 200, 0, 0, 0]).is_err());
}

fn separators(text: &str) -> Vec<String> {
    let sep = format!("\n{}\nMSG: ", "=".repeat(80));
    text.split(&sep)
        .skip(1)
        .map(|part| part.lines().next().unwrap().to_string())
        .collect()
}

#[test]
fn schema_text_follows_the_rosbag2_composition() {
    let image = full_text("sensor_msgs/msg/Image").unwrap();
    assert!(image.starts_with(include_str!("../msg/sensor_msgs/Image.msg")));
    assert_eq!(
        separators(&image),
        ["std_msgs/Header", "builtin_interfaces/Time"]
    );
    let tf = full_text("tf2_msgs/msg/TFMessage").unwrap();
    assert_eq!(
        separators(&tf),
        [
            "geometry_msgs/TransformStamped",
            "geometry_msgs/Transform",
            "geometry_msgs/Quaternion",
            "geometry_msgs/Vector3",
            "std_msgs/Header",
            "builtin_interfaces/Time",
        ]
    );
    let grid = full_text("nav_msgs/msg/OccupancyGrid").unwrap();
    assert_eq!(
        separators(&grid),
        [
            "nav_msgs/MapMetaData",
            "builtin_interfaces/Time",
            "geometry_msgs/Pose",
            "geometry_msgs/Point",
            "geometry_msgs/Quaternion",
            "std_msgs/Header",
        ]
    );
    // Path's dependencies sorted byte-wise: geometry_msgs/PoseStamped before std_msgs/Header,
    // which PoseStamped has already written.
    let path = full_text("nav_msgs/msg/Path").unwrap();
    assert!(path.starts_with("# An array of poses that represents a Path"));
    assert_eq!(
        separators(&path),
        [
            "geometry_msgs/PoseStamped",
            "geometry_msgs/Pose",
            "geometry_msgs/Point",
            "geometry_msgs/Quaternion",
            "std_msgs/Header",
            "builtin_interfaces/Time",
        ]
    );
    let info = full_text("sensor_msgs/msg/CameraInfo").unwrap();
    assert_eq!(
        separators(&info),
        [
            "sensor_msgs/RegionOfInterest",
            "std_msgs/Header",
            "builtin_interfaces/Time"
        ]
    );
    // Each dependency's text follows its separator verbatim.
    assert!(image.ends_with(&format!(
        "MSG: builtin_interfaces/Time\n{}",
        include_str!("../msg/builtin_interfaces/Time.msg")
    )));
    assert!(full_text("sensor_msgs/msg/PointCloud2").is_none());
}

fn image(encoding: &str, w: u32, h: u32, step: u32, data: Vec<u8>) -> Image {
    Image {
        header: Header::default(),
        height: h,
        width: w,
        encoding: encoding.to_string(),
        is_bigendian: 0,
        step,
        data,
    }
}

#[test]
fn colour_images_become_rgb_and_padding_is_dropped() {
    // 2x2 bgr8 with 2 bytes of row padding.
    let bgr = image(
        "bgr8",
        2,
        2,
        8,
        vec![1, 2, 3, 4, 5, 6, 0, 0, 7, 8, 9, 10, 11, 12, 0, 0],
    );
    assert_eq!(
        rgb_pixels(&bgr).unwrap(),
        vec![3, 2, 1, 6, 5, 4, 9, 8, 7, 12, 11, 10]
    );
    let rgb = image("rgb8", 1, 1, 3, vec![1, 2, 3]);
    assert_eq!(rgb_pixels(&rgb).unwrap(), vec![1, 2, 3]);
    assert!(matches!(
        rgb_pixels(&image("yuv422", 1, 1, 2, vec![0, 0])),
        Err(ImageError::UnknownEncoding { .. })
    ));
    assert!(matches!(
        rgb_pixels(&image("rgb8", 2, 2, 6, vec![0; 11])),
        Err(ImageError::WrongSize(_))
    ));
    assert!(matches!(
        rgb_pixels(&image("rgb8", 2, 2, 5, vec![0; 10])),
        Err(ImageError::WrongSize(_))
    ));
}

#[test]
fn depth_images_become_millimetres_with_zero_for_invalid() {
    let mut d16 = image("16UC1", 2, 1, 4, vec![0x10, 0x27, 0xff, 0xff]);
    assert_eq!(depth_mm(&d16).unwrap(), vec![10000, 65535]);
    d16.is_bigendian = 1;
    assert_eq!(depth_mm(&d16).unwrap(), vec![0x1027, 65535]);
    let metres = [
        1.2345f32,
        f32::NAN,
        f32::INFINITY,
        -1.0,
        0.0,
        65.5354,
        65.536,
        0.0004,
        0.0005,
    ];
    let data: Vec<u8> = metres.iter().flat_map(|m| m.to_le_bytes()).collect();
    let d32 = image("32FC1", 9, 1, 36, data);
    assert_eq!(
        depth_mm(&d32).unwrap(),
        vec![1235, 0, 0, 0, 0, 65535, 0, 0, 1]
    );
    assert_eq!(metres_to_mm(f32::NEG_INFINITY), 0);
    assert!(matches!(
        depth_mm(&image("8UC1", 1, 1, 1, vec![0])),
        Err(ImageError::UnknownEncoding { .. })
    ));
}

#[test]
fn occupancy_values_round_half_up_and_mark_unknown() {
    assert_eq!(occupancy_value(0), 0);
    assert_eq!(occupancy_value(32768), 100);
    assert_eq!(occupancy_value(0xFFFF), -1);
    // 0.5 -> 50; 0.005 is exactly 163.84 Q15: 163 -> 0.4974 -> 0, 164 -> 0.5005 -> 1.
    assert_eq!(occupancy_value(16384), 50);
    assert_eq!(occupancy_value(163), 0);
    assert_eq!(occupancy_value(164), 1);
    assert_eq!(occupancy_value(40000), 100);
}

fn link(parent: &str, child: &str, t: [f64; 3], q: [f64; 4], stamp_sec: i32) -> TransformStamped {
    TransformStamped {
        header: Header {
            stamp: Time {
                sec: stamp_sec,
                nanosec: 0,
            },
            frame_id: parent.to_string(),
        },
        child_frame_id: child.to_string(),
        transform: Transform {
            translation: Vector3 {
                x: t[0],
                y: t[1],
                z: t[2],
            },
            rotation: Quaternion {
                x: q[0],
                y: q[1],
                z: q[2],
                w: q[3],
            },
        },
    }
}

#[test]
fn tf_chain_composes_links_up_to_base_link() {
    let s = 0.5f64.sqrt();
    let mut tf = TfBuffer::default();
    // camera_link sits 1 m up, 0.5 m forward; optical frame is rotated by the REP-103
    // optical convention (z forward, x right, y down): quaternion (-0.5, 0.5, -0.5, 0.5).
    tf.add_static(link(
        "base_link",
        "camera_link",
        [0.5, 0.0, 1.0],
        [0.0, 0.0, 0.0, 1.0],
        0,
    ));
    tf.add_static(link(
        "camera_link",
        "camera_optical",
        [0.0, 0.0, 0.0],
        [-0.5, 0.5, -0.5, 0.5],
        0,
    ));
    let t = tf.lookup("camera_optical", 0).unwrap();
    // A point 2 m ahead on the optical axis is 2.5 m forward, 1 m up in base_link; 1 m to the
    // image right (optical +x) is 1 m to the robot's right (-y).
    let p = t.apply([1.0, 0.0, 2.0]);
    assert!(
        (p[0] - 2.5).abs() < 1e-12 && (p[1] + 1.0).abs() < 1e-12 && (p[2] - 1.0).abs() < 1e-12,
        "{p:?}"
    );
    // A 90 degree yaw of camera_link on /tf: the later sample at or before the stamp is used.
    tf.add_static(link("camera_link", "cam2", [0.0; 3], [0.0, 0.0, s, s], 0));
    tf.add_dynamic(link(
        "base_link",
        "mast",
        [0.0, 0.0, 2.0],
        [0.0, 0.0, 0.0, 1.0],
        5,
    ));
    tf.add_dynamic(link(
        "base_link",
        "mast",
        [0.0, 0.0, 3.0],
        [0.0, 0.0, 0.0, 1.0],
        10,
    ));
    tf.add_static(link(
        "mast",
        "mast_cam",
        [1.0, 0.0, 0.0],
        [0.0, 0.0, s, s],
        0,
    ));
    let at = |sec: u64| {
        tf.lookup("mast_cam", sec * 1_000_000_000)
            .unwrap()
            .apply([1.0, 0.0, 0.0])
    };
    let p = at(7);
    assert!(
        (p[0] - 1.0).abs() < 1e-12 && (p[1] - 1.0).abs() < 1e-12 && (p[2] - 2.0).abs() < 1e-12,
        "{p:?}"
    );
    assert!((at(11)[2] - 3.0).abs() < 1e-12);
    // Before the first sample, the first one.
    assert!((at(1)[2] - 2.0).abs() < 1e-12);
    let err = tf.lookup("orphan", 0).unwrap_err();
    assert!(err.contains("orphan"), "{err}");
    // A loop ends with an error, not a hang.
    let mut looped = TfBuffer::default();
    looped.add_static(link("a", "b", [0.0; 3], [0.0, 0.0, 0.0, 1.0], 0));
    looped.add_static(link("b", "a", [0.0; 3], [0.0, 0.0, 0.0, 1.0], 0));
    assert!(looped.lookup("a", 0).unwrap_err().contains("loop"));
    assert!(tf.lookup("base_link", 0).unwrap().apply([1.0, 2.0, 3.0]) == [1.0, 2.0, 3.0]);
}

/// A live node's /tf buffer: `push_dynamic` keeps the newest `keep` links of each child
/// (whatever order they arrive in), other children untouched, and a lookup still takes the
/// last link at or before the stamp among those kept.
#[test]
fn tf_push_dynamic_keeps_the_newest_links_per_child() {
    let mut tf = TfBuffer::default();
    let at = |tf: &TfBuffer, sec: u64| {
        tf.lookup_to("base_link", "odom", sec * 1_000_000_000)
            .unwrap()
            .translation_m[0]
    };
    // base_link at x = stamp (seconds) in odom; one other child that must stay.
    tf.push_dynamic(
        link("base_link", "mast", [0.0; 3], [0.0, 0.0, 0.0, 1.0], 0),
        3,
    );
    for sec in [1u64, 2, 3, 5, 4, 6] {
        tf.push_dynamic(
            link(
                "odom",
                "base_link",
                [sec as f64, 0.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
                sec as i32,
            ),
            3,
        );
    }
    // Kept: stamps 4, 5, 6 (the out-of-order 4 is newer than 3) and the mast link.
    assert_eq!(tf.len(), 4);
    assert_eq!(at(&tf, 5), 5.0);
    assert_eq!(at(&tf, 7), 6.0);
    // Before the oldest kept link: the oldest kept one (stamp 4), not the dropped 1-3.
    assert_eq!(at(&tf, 2), 4.0);
    assert!(tf.lookup_to("mast", "base_link", 0).is_ok());
    // keep 0 is taken as 1.
    tf.push_dynamic(
        link(
            "odom",
            "base_link",
            [9.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            9,
        ),
        0,
    );
    assert_eq!(tf.len(), 2);
    assert_eq!(at(&tf, 1), 9.0);
}

const MS: u64 = 1_000_000;

#[test]
fn pairing_takes_mutual_nearest_within_slop() {
    // Depth 3 ms after each RGB at 10 Hz: every frame pairs with its own.
    let rgb: Vec<u64> = (0..5).map(|i| 1000 * MS + i * 100 * MS).collect();
    let depth: Vec<u64> = rgb.iter().map(|t| t + 3 * MS).collect();
    let pairs = pair_frames(&rgb, &depth, 10 * MS);
    assert_eq!(
        pairs,
        (0..5)
            .map(|i| Pair { rgb: i, depth: i })
            .collect::<Vec<_>>()
    );
    // Slop below the offset: nothing pairs.
    assert!(pair_frames(&rgb, &depth, 2 * MS).is_empty());
    // Exactly the slop pairs (the bound is inclusive).
    assert_eq!(pair_frames(&rgb, &depth, 3 * MS).len(), 5);
}

#[test]
fn pairing_drops_frames_without_a_partner_and_never_reuses_one() {
    // RGB at 0, 100, 200, 300 ms; depth at 2, 205, 210 ms (the one near 100 was lost, two near 200).
    let rgb = [0, 100 * MS, 200 * MS, 300 * MS];
    let depth = [2 * MS, 205 * MS, 210 * MS];
    let pairs = pair_frames(&rgb, &depth, 20 * MS);
    assert_eq!(
        pairs,
        vec![Pair { rgb: 0, depth: 0 }, Pair { rgb: 2, depth: 1 }]
    );
    // Out-of-order recording: indices refer to the original positions, pairs in time order.
    let rgb = [200 * MS, 0, 100 * MS];
    let depth = [101 * MS, 199 * MS, MS];
    let pairs = pair_frames(&rgb, &depth, 5 * MS);
    assert_eq!(
        pairs,
        vec![
            Pair { rgb: 1, depth: 2 },
            Pair { rgb: 2, depth: 0 },
            Pair { rgb: 0, depth: 1 }
        ]
    );
    // A depth halfway between two RGB goes to the earlier one; the later RGB is left alone.
    let pairs = pair_frames(&[0, 10 * MS], &[5 * MS], 5 * MS);
    assert_eq!(pairs, vec![Pair { rgb: 0, depth: 0 }]);
    // Two depth frames with the same stamp: the first recorded is used.
    let pairs = pair_frames(&[10 * MS], &[12 * MS, 12 * MS], 5 * MS);
    assert_eq!(pairs, vec![Pair { rgb: 0, depth: 0 }]);
    assert!(pair_frames(&[], &[1], MS).is_empty());
    assert!(pair_frames(&[1], &[], MS).is_empty());
}

#[test]
fn pairs_never_cross_on_jittered_sequences() {
    // A fixed pseudo-random jitter (LCG) on 200 frames at 10 Hz; depth 0..=30 ms late.
    let mut x: u64 = 12345;
    let mut next = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 33) % 31
    };
    let rgb: Vec<u64> = (0..200).map(|i| i * 100 * MS + next() * MS).collect();
    let depth: Vec<u64> = rgb.iter().map(|t| t + next() * MS).collect();
    let slop = 15 * MS;
    let pairs = pair_frames(&rgb, &depth, slop);
    for w in pairs.windows(2) {
        assert!(rgb[w[0].rgb] < rgb[w[1].rgb] && depth[w[0].depth] < depth[w[1].depth]);
    }
    for p in &pairs {
        assert!(rgb[p.rgb].abs_diff(depth[p.depth]) <= slop);
    }
    // Every depth within the slop of its own RGB and nearer to it than to any other RGB pairs.
    let expected = (0..200)
        .filter(|&i| {
            let d = depth[i];
            let own = rgb[i].abs_diff(d);
            own <= slop
                && rgb
                    .iter()
                    .enumerate()
                    .all(|(j, &r)| j == i || r.abs_diff(d) > own)
                && depth
                    .iter()
                    .enumerate()
                    .all(|(j, &e)| j == i || e.abs_diff(rgb[i]) > own)
        })
        .count();
    assert_eq!(pairs.len(), expected);
}
