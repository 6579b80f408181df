//! `eigen::smallest_eigenvector` gives the same bits as the solver before its
//! instruction-count pass (`regolith_verify::eigen_oracle`, a verbatim copy): on window
//! covariances of plane patches (flat, tilted, noisy, curved, degenerate), on the same
//! matrices scaled up to the wide-adjugate path and past the 62-bit guard, and on arbitrary
//! `i64` entries. The oracle is the old integer code, not a float reference, so equality is
//! exact; the float accuracy of both is the subject of equivalence_normals.rs.

use proptest::prelude::*;
use regolith_core::backproject::Point;
use regolith_core::eigen::smallest_eigenvector;
use regolith_core::normals::WindowMoments;
use regolith_verify::eigen_oracle::smallest_eigenvector_oracle;

/// Scaled covariance (`n^2 C`) of a window of points on `z = a x + b y + c (x^2 + y^2) + noise`
/// around a centre, as the normal walk builds it. `spread` is the window's footprint in mm.
fn patch_covariance(
    centre: [i32; 3],
    slope: (i32, i32),
    curve: i32,
    spread: i32,
    noise: &[i32],
    invalid: &[bool],
) -> [i64; 6] {
    let mut m = WindowMoments::ZERO;
    let mut k = 0usize;
    for j in -2..=2i32 {
        for i in -2..=2i32 {
            let (x, y) = (i * spread, j * spread);
            // Slopes in 1/64 units, curvature in 1/4096 per mm.
            let z = (slope.0 * x + slope.1 * y) / 64 + curve * (x * x + y * y) / 4096;
            let p = if invalid.get(k).copied().unwrap_or(false) {
                Point::INVALID
            } else {
                Point {
                    x: centre[0] + x,
                    y: centre[1] + y,
                    z: centre[2] + z + noise.get(k).copied().unwrap_or(0),
                }
            };
            m.add(&WindowMoments::of_point(&p));
            k += 1;
        }
    }
    m.scaled_covariance()
}

fn same(c: &[i64; 6]) -> Result<(), TestCaseError> {
    prop_assert_eq!(
        smallest_eigenvector(c),
        smallest_eigenvector_oracle(c),
        "{:?}",
        c
    );
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    /// Window covariances of plane patches, from flat ground to walls, with noise, curvature
    /// and missing points; and the same matrices times `2^k` (wide adjugate, 62-bit guard).
    #[test]
    fn patches_match_the_oracle(
        centre in prop::array::uniform3(-200_000i32..200_000),
        slope in (-400i32..400, -400i32..400),
        curve in -8i32..8,
        spread in 1i32..200,
        noise in prop::collection::vec(-30i32..30, 25),
        noise_scale in 0i32..4,
        invalid in prop::collection::vec(prop::bool::weighted(0.1), 25),
        shift in 0u32..40,
    ) {
        let noise: Vec<i32> = noise.iter().map(|e| e * noise_scale / 2).collect();
        let c = patch_covariance(centre, slope, curve, spread, &noise, &invalid);
        same(&c)?;
        let big = c.map(|x| x.checked_shl(shift).filter(|y| y >> shift == x).unwrap_or(x));
        same(&big)?;
    }

    /// Any `i64` entries (the solver accepts any input).
    #[test]
    fn arbitrary_entries_match_the_oracle(c in prop::array::uniform6(any::<i64>())) {
        same(&c)?;
    }

    /// Small entries with structure: diagonal-dominant matrices around the conditioning
    /// thresholds, where the slow paths run.
    #[test]
    fn small_entries_match_the_oracle(
        d in prop::array::uniform3(0i64..5_000),
        off in prop::array::uniform3(-2_000i64..2_000),
        scale in 0u32..34,
    ) {
        let c = [d[0], off[0], off[1], d[1], off[2], d[2]].map(|x| x << scale);
        same(&c)?;
    }
}

/// Hand-picked matrices of the solver's unit tests and edge cases.
#[test]
fn fixed_cases_match_the_oracle() {
    let cases: [[i64; 6]; 8] = [
        [1000, 0, 0, 800, 0, 0],
        [0; 6],
        [100, 100, 0, 100, 0, 0],
        [5, 0, 0, 5, 0, 5],
        [65, 12, -35, 48, -12, 65],
        [
            76_863_076,
            -76_548_276,
            11_868_074,
            77_499_576,
            -11_917_899,
            2_642_456,
        ],
        [i64::MAX, 0, 0, i64::MAX, 0, 1 << 40],
        [i64::MIN, 0, i64::MAX, -1, 7, i64::MIN],
    ];
    for c in cases {
        assert_eq!(
            smallest_eigenvector(&c),
            smallest_eigenvector_oracle(&c),
            "{c:?}"
        );
    }
}
