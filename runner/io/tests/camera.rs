//! Tests for `regolith_io::camera_file`: the `--camera FILE.json` format.

use regolith_io::camera_file::{
    camera_json, det3, mast_tilt_rotation, parse_camera_json, quaternion_to_matrix,
    read_camera_file, write_camera_file, CameraFile,
};
use regolith_io::pose::{HostCamera, RigidTransform};
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("regolith-io-camera-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn mat_vec(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2])
}

fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    (0..3).all(|i| (a[i] - b[i]).abs() <= tol)
}

fn mats_close(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3], tol: f64) -> bool {
    (0..3).all(|i| close(a[i], b[i], tol))
}

fn with_rotation(rotation: &str) -> String {
    format!(
        r#"{{ "width": 1024, "height": 1024, "fx": 886.8, "fy": 886.8, "cx": 511.5, "cy": 511.5,
             "camera_to_base_link": {{ "translation_m": [0.5, 0.0, 1.8], "rotation": {rotation} }} }}"#
    )
}

fn err(text: &str) -> String {
    parse_camera_json(text).unwrap_err()
}

#[test]
fn mast_tilt_is_a_right_handed_rotation() {
    for t in [-90.0, -30.0, 0.0, 12.5, 30.0, 45.0, 90.0] {
        let r = mast_tilt_rotation(t);
        assert!((det3(&r) - 1.0).abs() < 1e-12, "det at {t}");
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = (0..3).map(|k| r[i][k] * r[j][k]).sum();
                assert!((dot - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
        let (s, c) = t.to_radians().sin_cos();
        assert!(close(mat_vec(&r, [0.0, 0.0, 1.0]), [c, 0.0, -s], 1e-12));
        assert!(close(mat_vec(&r, [1.0, 0.0, 0.0]), [0.0, -1.0, 0.0], 1e-12));
        assert!(close(mat_vec(&r, [0.0, 1.0, 0.0]), [-s, 0.0, -c], 1e-12));
    }
    // Level camera: forward is +x, image right is -y (right of the rover), image down is -z.
    let r = mast_tilt_rotation(0.0);
    assert!(close(mat_vec(&r, [0.0, 0.0, 1.0]), [1.0, 0.0, 0.0], 1e-15));
    // Pitched down 30 degrees: the optical axis points below the horizon.
    assert!(mat_vec(&mast_tilt_rotation(30.0), [0.0, 0.0, 1.0])[2] < 0.0);
}

#[test]
fn the_documented_example_parses_and_equals_the_30_degree_tilt() {
    let text = r#"{
      "width": 1024,
      "height": 1024,
      "fx": 886.8, "fy": 886.8,
      "cx": 511.5, "cy": 511.5,
      "depth_scale_mm": 1.0,
      "camera_to_base_link": {
        "translation_m": [0.5, 0.0, 1.8],
        "rotation": { "quaternion_xyzw": [-0.6123724, 0.6123724, -0.3535534, 0.3535534] }
      }
    }"#;
    let cam = parse_camera_json(text).unwrap();
    assert_eq!((cam.width, cam.height), (1024, 1024));
    assert_eq!(
        (cam.fx, cam.fy, cam.cx, cam.cy),
        (886.8, 886.8, 511.5, 511.5)
    );
    assert_eq!(*cam.translation_m(), [0.5, 0.0, 1.8]);
    assert_eq!(cam.depth_scale_mm, 1.0);
    assert!(mats_close(cam.rotation(), &mast_tilt_rotation(30.0), 1e-6));

    let tilt = parse_camera_json(&with_rotation(r#"{ "mast_tilt_deg": 30.0 }"#)).unwrap();
    assert!(mats_close(tilt.rotation(), cam.rotation(), 1e-6));
    assert_eq!(tilt.depth_scale_mm, 1.0, "default depth scale");
}

#[test]
fn quaternions_are_normalised_and_zero_is_refused() {
    let q = [0.1, -0.2, 0.3, 0.9];
    let a = quaternion_to_matrix(q).unwrap();
    let b = quaternion_to_matrix(q.map(|v| v * 7.0)).unwrap();
    assert!(mats_close(&a, &b, 1e-12));
    assert!((det3(&a) - 1.0).abs() < 1e-12);
    let ident = quaternion_to_matrix([0.0, 0.0, 0.0, 2.0]).unwrap();
    assert!(mats_close(
        &ident,
        &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        1e-15
    ));
    // 90 degrees about z maps x to y.
    let h = std::f64::consts::FRAC_1_SQRT_2;
    assert!(close(
        mat_vec(
            &quaternion_to_matrix([0.0, 0.0, h, h]).unwrap(),
            [1.0, 0.0, 0.0]
        ),
        [0.0, 1.0, 0.0],
        1e-12
    ));

    let e = err(&with_rotation(r#"{ "quaternion_xyzw": [0, 0, 0, 0] }"#));
    assert!(e.contains("quaternion_xyzw") && e.contains("zero"), "{e}");
    let e = err(&with_rotation(r#"{ "quaternion_xyzw": [0, 0, 1] }"#));
    assert!(
        e.contains("quaternion_xyzw") && e.contains("4 numbers"),
        "{e}"
    );
    let e = err(&with_rotation(r#"{ "quaternion_xyzw": [0, 0, "1", 0] }"#));
    assert!(e.contains("item 2"), "{e}");
    // JSON cannot hold NaN; an overflowing literal is refused by the JSON parser.
    assert!(
        parse_camera_json(&with_rotation(r#"{ "quaternion_xyzw": [1e400, 0, 0, 1] }"#)).is_err()
    );
}

#[test]
fn matrices_must_be_rotations() {
    let m = mast_tilt_rotation(20.0);
    let text = with_rotation(&format!(r#"{{ "matrix": {:?} }}"#, m));
    assert!(mats_close(
        parse_camera_json(&text).unwrap().rotation(),
        &m,
        0.0
    ));

    let e = err(&with_rotation(
        r#"{ "matrix": [[1,0,0],[0,1,0],[0,0,-1]] }"#,
    ));
    assert!(
        e.contains("camera_to_base_link.rotation.matrix")
            && e.contains("determinant")
            && e.contains("reflection"),
        "{e}"
    );
    let e = err(&with_rotation(
        r#"{ "matrix": [[1,0,0],[0,1,0.001],[0,0,1]] }"#,
    ));
    assert!(e.contains("matrix") && e.contains("orthonormal"), "{e}");
    let e = err(&with_rotation(r#"{ "matrix": [[1,0,0],[0,1,0]] }"#));
    assert!(e.contains("3 rows of 3"), "{e}");
    let e = err(&with_rotation(r#"{ "matrix": [[1,0,0],[0,1],[0,0,1]] }"#));
    assert!(e.contains("matrix[1]") && e.contains("3 numbers"), "{e}");
    // Within tolerance is accepted.
    assert!(parse_camera_json(&with_rotation(
        r#"{ "matrix": [[1,0,0],[0,1,1e-8],[0,0,1]] }"#
    ))
    .is_ok());
}

#[test]
fn rotation_forms() {
    let e = err(&with_rotation(
        r#"{ "mast_tilt_deg": 30, "matrix": [[1,0,0],[0,1,0],[0,0,1]] }"#,
    ));
    assert!(e.contains("several") && e.contains("exactly one"), "{e}");
    let e = err(&with_rotation(r#"{}"#));
    assert!(e.contains("one of"), "{e}");
    let e = err(&with_rotation(r#"{ "euler": [0, 0, 0] }"#));
    assert!(e.contains("unknown field \"euler\""), "{e}");
    let e = err(&with_rotation(r#"{ "mast_tilt_deg": 120 }"#));
    assert!(
        e.contains("mast_tilt_deg") && e.contains("-90 and 90"),
        "{e}"
    );
    let e = err(&with_rotation(r#"{ "mast_tilt_deg": "30" }"#));
    assert!(
        e.contains("mast_tilt_deg") && e.contains("must be a number"),
        "{e}"
    );
    let e = err(&with_rotation(r#"30"#));
    assert!(
        e.contains("camera_to_base_link.rotation") && e.contains("object"),
        "{e}"
    );
}

#[test]
fn field_validation_names_the_field() {
    let good = with_rotation(r#"{ "mast_tilt_deg": 30 }"#);
    let cases: &[(&str, &str, &str)] = &[
        ("\"fx\": 886.8,", "\"fx\": -1,", "\"fx\""),
        ("\"fy\": 886.8,", "\"fy\": 0,", "\"fy\""),
        ("\"fx\": 886.8,", "", "missing field \"fx\""),
        ("\"width\": 1024,", "\"width\": 0,", "\"width\""),
        ("\"width\": 1024,", "\"width\": 10.5,", "\"width\""),
        ("\"height\": 1024,", "\"height\": -3,", "\"height\""),
        ("\"cx\": 511.5,", "\"cx\": null,", "\"cx\""),
        (
            "\"cy\": 511.5,",
            "\"cy\": 511.5, \"fxx\": 3,",
            "unknown field \"fxx\"",
        ),
        (
            "\"cy\": 511.5,",
            "\"cy\": 511.5, \"depth_scale_mm\": 0,",
            "\"depth_scale_mm\"",
        ),
        ("[0.5, 0.0, 1.8]", "[0.5, 0.0]", "translation_m"),
        (
            "\"translation_m\": [0.5, 0.0, 1.8],",
            "",
            "missing field \"camera_to_base_link.translation_m\"",
        ),
    ];
    for (from, to, want) in cases {
        assert!(good.contains(from), "{from}");
        let e = err(&good.replacen(from, to, 1));
        assert!(e.contains(want), "replacing {from:?} by {to:?}: {e}");
    }
    let e = err("{ \"width\": 10, ");
    assert!(e.contains("not valid JSON") && e.contains("line"), "{e}");
    assert!(err("[1, 2]").contains("JSON object"));
    assert!(err("{ \"width\": 10 }").contains("missing field \"height\""));

    // Comments are allowed, depth scale is read.
    let ok = good.replacen(
        "\"cx\": 511.5,",
        "\"cx\": 511.5, \"_comment\": \"navcam left\", \"depth_scale_mm\": 0.1,",
        1,
    );
    assert_eq!(parse_camera_json(&ok).unwrap().depth_scale_mm, 0.1);
}

#[test]
fn read_errors_name_the_file() {
    let missing = tmp("missing.json");
    let e = read_camera_file(&missing).unwrap_err();
    assert_eq!(e.path, missing);
    assert!(e.what.contains("not found"), "{e}");

    let bad = tmp("bad.json");
    std::fs::write(
        &bad,
        with_rotation(r#"{ "mast_tilt_deg": 30 }"#).replace("886.8,", "-886.8,"),
    )
    .unwrap();
    let e = read_camera_file(&bad).unwrap_err();
    assert_eq!(e.path, bad);
    assert!(
        e.to_string()
            .starts_with(&format!("{}: field \"fx\"", bad.display())),
        "{e}"
    );

    let bin = tmp("binary.json");
    std::fs::write(&bin, [0xff, 0xfe, 0x00]).unwrap();
    assert!(read_camera_file(&bin).unwrap_err().what.contains("UTF-8"));
}

#[test]
fn write_then_read_gives_the_same_camera() {
    let cam = CameraFile {
        camera: HostCamera {
            width: 640,
            height: 480,
            fx: 525.123456789,
            fy: 524.987654321,
            cx: 319.5,
            cy: 239.5,
            camera_to_base_link: RigidTransform {
                rotation: quaternion_to_matrix([0.1, -0.7, 0.2, 0.6]).unwrap(),
                translation_m: [0.5, -0.05, 1.8],
            },
        },
        depth_scale_mm: 0.1,
    };
    let p = tmp("written.json");
    write_camera_file(&p, &cam).unwrap();
    let back = read_camera_file(&p).unwrap();
    assert_eq!(back, cam, "bit-exact round trip");
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.contains("\"matrix\""));
    assert_eq!(text, camera_json(&cam));
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(
        v["camera_to_base_link"]["rotation"]["matrix"]
            .as_array()
            .unwrap()
            .len(),
        3
    );

    let mut bad = cam.clone();
    bad.camera.fx = f64::NAN;
    let e = write_camera_file(&tmp("invalid.json"), &bad).unwrap_err();
    assert!(e.what.contains("\"fx\""), "{e}");
}
