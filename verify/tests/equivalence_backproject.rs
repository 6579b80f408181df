//! Back-projection against the `f64` reference.
//!
//! The core's documented contract (core/src/backproject.rs): every coordinate is the
//! correctly rounded millimetre (ties away from zero) of `d R [(u-cx)/fx, (v-cy)/fy, 1] + t`
//! except within `7e-5` mm of a rounding tie. Asserted here, for random intrinsics, rotations,
//! translations, pixels and depths:
//! - `|core - f64| <= 0.5 + 1e-4` mm for every coordinate;
//! - `core == round_half_away(f64)` whenever the f64 value is more than `1e-4` mm from a tie;
//! - a point is invalid exactly when the depth is 0 or a coordinate exceeds `MAX_COORD_MM`;
//! - the whole-image `backproject` equals `backproject_pixel` pixel for pixel.

use std::cell::RefCell;

use proptest::prelude::*;
mod common;
use common::run;
use proptest::test_runner::TestCaseResult;
use regolith_core::backproject::{backproject, backproject_pixel, MAX_COORD_MM};
use regolith_core::camera::{Camera, Extrinsics, Intrinsics};
use regolith_core::Point;
use regolith_io::pose::quaternion_to_matrix;
use regolith_verify::reference::{backproject_f64, distance_to_tie, round_half_away};

const TIE_MARGIN: f64 = 1e-4;

/// Rotation source.
#[derive(Debug, Clone)]
enum Rot {
    /// A random quaternion (x, y, z, w), normalised by `quaternion_to_matrix`.
    Quat([f64; 4]),
    /// A signed permutation matrix (axis-aligned camera): permutation index, sign bits.
    Axis(usize, u8),
    /// `Extrinsics::mast`-style pitch about the camera's axes, degrees.
    Mast(f32),
}

fn rot_strategy() -> impl Strategy<Value = Rot> {
    prop_oneof![
        6 => prop::array::uniform4(-1.0f64..1.0)
            .prop_filter("non-degenerate quaternion", |q| q.iter().map(|x| x * x).sum::<f64>() > 1e-3)
            .prop_map(Rot::Quat),
        2 => (0usize..6, any::<u8>()).prop_map(|(p, s)| Rot::Axis(p, s)),
        1 => (-90.0f32..=90.0).prop_map(Rot::Mast),
    ]
}

fn rotation_matrix(r: &Rot) -> [[f64; 3]; 3] {
    match r {
        Rot::Quat(q) => quaternion_to_matrix(*q).expect("non-degenerate quaternion"),
        Rot::Axis(p, s) => {
            const PERMS: [[usize; 3]; 6] = [
                [0, 1, 2],
                [0, 2, 1],
                [1, 0, 2],
                [1, 2, 0],
                [2, 0, 1],
                [2, 1, 0],
            ];
            let perm = PERMS[*p];
            let mut m = [[0.0; 3]; 3];
            for i in 0..3 {
                m[i][perm[i]] = if s >> i & 1 == 1 { -1.0 } else { 1.0 };
            }
            let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
            if det < 0.0 {
                for row in m.iter_mut() {
                    row[2] = -row[2];
                }
            }
            m
        }
        Rot::Mast(tilt) => {
            let t = (*tilt as f64).to_radians();
            let (s, c) = (t.sin(), t.cos());
            [[0.0, -s, c], [-1.0, 0.0, 0.0], [0.0, -c, -s]]
        }
    }
}

#[derive(Debug, Clone)]
struct CamSpec {
    width: u16,
    height: u16,
    fx_q16: i32,
    fy_q16: i32,
    /// Principal point as a fraction of the image size (`0..=1`: inside the image; the
    /// wide variant spans the whole accepted range `-1..=2`).
    cx_frac: f64,
    cy_frac: f64,
    rot: Rot,
    t_mm: [i32; 3],
}

fn cam_spec(max_dim: u16) -> impl Strategy<Value = CamSpec> {
    let frac = prop_oneof![
        8 => 0.0f64..=1.0,
        1 => -1.0f64..=2.0,
        1 => Just(0.5),
    ];
    (
        1u16..=max_dim,
        1u16..=max_dim,
        (50i32 << 16)..=(2000i32 << 16),
        prop_oneof![3 => Just(None), 1 => ((50i32 << 16)..=(2000i32 << 16)).prop_map(Some)],
        frac.clone(),
        frac,
        rot_strategy(),
        prop::array::uniform3(-5000i32..=5000),
    )
        .prop_map(
            |(width, height, fx, fy, cx_frac, cy_frac, rot, t_mm)| CamSpec {
                width,
                height,
                fx_q16: fx,
                // Square pixels most of the time.
                fy_q16: fy.unwrap_or(fx),
                cx_frac,
                cy_frac,
                rot,
                t_mm,
            },
        )
}

fn build_camera(s: &CamSpec) -> Camera {
    let q = |frac: f64, dim: u16| -> i32 {
        let lim = dim as f64 * 65536.0;
        (frac * lim).round().clamp(-lim, 2.0 * lim) as i32
    };
    let intrinsics = Intrinsics {
        width: s.width,
        height: s.height,
        fx_q16: s.fx_q16,
        fy_q16: s.fy_q16,
        cx_q16: q(s.cx_frac, s.width),
        cy_q16: q(s.cy_frac, s.height),
    };
    intrinsics
        .validate()
        .expect("generated intrinsics are valid");
    let t_m = [
        s.t_mm[0] as f64 / 1000.0,
        s.t_mm[1] as f64 / 1000.0,
        s.t_mm[2] as f64 / 1000.0,
    ];
    let extrinsics =
        Extrinsics::from_f64(rotation_matrix(&s.rot), t_m).expect("generated rotation is valid");
    assert_eq!(extrinsics.translation_mm, s.t_mm);
    Camera {
        intrinsics,
        extrinsics,
    }
}

fn depth_strategy() -> impl Strategy<Value = u16> {
    prop_oneof![
        6 => 1u16..=65535,
        2 => 1u16..=2000,
        1 => (0u32..16).prop_map(|e| 1u16 << e),
        1 => Just(65535u16),
        1 => Just(0u16),
    ]
}

#[derive(Default, Debug)]
struct Stats {
    points: u64,
    coords: u64,
    invalid: u64,
    ties: u64,
    max_err: f64,
    min_nontie_margin: f64,
}

/// Checks one core point against the reference; updates the stats.
fn check_point(
    camera: &Camera,
    u: u16,
    v: u16,
    d: u16,
    p: Point,
    st: &mut Stats,
) -> TestCaseResult {
    st.points += 1;
    if d == 0 {
        prop_assert_eq!(p, Point::INVALID, "depth 0 must give an invalid point");
        st.invalid += 1;
        return Ok(());
    }
    let r = backproject_f64(camera, u as f64, v as f64, d as f64);
    let max = MAX_COORD_MM as f64;
    // Validity: beyond MAX_COORD_MM (with the tie margin) must be invalid, inside valid.
    let clearly_out = r.iter().any(|&x| x.abs() > max + 0.5 + TIE_MARGIN);
    let clearly_in = r.iter().all(|&x| x.abs() < max + 0.5 - TIE_MARGIN);
    if !p.is_valid() {
        st.invalid += 1;
        prop_assert!(
            !clearly_in,
            "invalid point although every coordinate is in range: ref {:?}",
            r
        );
        return Ok(());
    }
    prop_assert!(
        !clearly_out,
        "valid point {:?} for out-of-range ref {:?}",
        p,
        r
    );
    let c = [p.x, p.y, p.z];
    for i in 0..3 {
        st.coords += 1;
        prop_assert!(c[i].unsigned_abs() <= MAX_COORD_MM as u32);
        let err = (c[i] as f64 - r[i]).abs();
        st.max_err = st.max_err.max(err);
        prop_assert!(
            err <= 0.5 + TIE_MARGIN,
            "coordinate {} off by {} mm: core {:?}, f64 {:?} (u {}, v {}, d {})",
            i,
            err,
            p,
            r,
            u,
            v,
            d
        );
        let tie = distance_to_tie(r[i]);
        if tie <= TIE_MARGIN {
            st.ties += 1;
        } else {
            if st.min_nontie_margin == 0.0 || tie < st.min_nontie_margin {
                st.min_nontie_margin = tie;
            }
            prop_assert_eq!(
                c[i] as f64,
                round_half_away(r[i]),
                "coordinate {} not correctly rounded: core {:?}, f64 {:?} (u {}, v {}, d {})",
                i,
                p,
                r,
                u,
                v,
                d
            );
        }
    }
    Ok(())
}

#[test]
fn backproject_pixel_matches_f64() {
    let st = RefCell::new(Stats::default());
    let pixels = prop::collection::vec((0u16..4096, 0u16..4096, depth_strategy()), 48);
    run(
        "backproject_pixel_matches_f64",
        4000,
        (cam_spec(4096), pixels),
        |(spec, px)| {
            let camera = build_camera(&spec);
            let mut st = st.borrow_mut();
            for &(u, v, d) in &px {
                // Pixels anywhere, corners included.
                let u = match u % 7 {
                    0 => 0,
                    1 => spec.width - 1,
                    _ => u % spec.width,
                };
                let v = match v % 7 {
                    0 => 0,
                    1 => spec.height - 1,
                    _ => v % spec.height,
                };
                let p = backproject_pixel(&camera, u, v, d);
                check_point(&camera, u, v, d, p, &mut st)?;
            }
            Ok(())
        },
    );
    let st = st.into_inner();
    eprintln!(
        "backproject_pixel: {} points, {} coords, {} invalid, {} ties (within {} mm), max |core - f64| = {:.6} mm, smallest non-tie margin {:.3e} mm",
        st.points, st.coords, st.invalid, st.ties, TIE_MARGIN, st.max_err, st.min_nontie_margin
    );
}

#[test]
fn backproject_image_matches_pixel_and_f64() {
    let st = RefCell::new(Stats::default());
    let strat = cam_spec(24).prop_flat_map(|spec| {
        let n = spec.width as usize * spec.height as usize;
        (Just(spec), prop::collection::vec(depth_strategy(), n))
    });
    run(
        "backproject_image_matches_pixel_and_f64",
        2000,
        strat,
        |(spec, depth)| {
            let camera = build_camera(&spec);
            let (w, h) = (spec.width as usize, spec.height as usize);
            let mut scratch = vec![[0i64; 3]; w + (depth.len() % 3)];
            let mut points = vec![Point::INVALID; w * h];
            let valid = backproject(&camera, &depth, &mut scratch, &mut points).unwrap();
            prop_assert_eq!(valid, points.iter().filter(|p| p.is_valid()).count());
            let mut st = st.borrow_mut();
            for v in 0..h {
                for u in 0..w {
                    let d = depth[v * w + u];
                    let p = points[v * w + u];
                    prop_assert_eq!(p, backproject_pixel(&camera, u as u16, v as u16, d));
                    check_point(&camera, u as u16, v as u16, d, p, &mut st)?;
                }
            }
            Ok(())
        },
    );
    let st = st.into_inner();
    eprintln!(
        "backproject image: {} points, {} coords, {} invalid, {} ties, max |core - f64| = {:.6} mm",
        st.points, st.coords, st.invalid, st.ties, st.max_err
    );
}
