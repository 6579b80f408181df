//! Deterministic random numbers and procedural noise for the simulator.
//!
//! Nothing here touches OS randomness or hash-map iteration order: every value is a pure
//! function of a `u64` seed and the inputs. [`SplitMix64`] (from [`crate::rng`]) is the sequential generator (used
//! where the generation order is fixed, e.g. placing craters and rocks); [`hash2`] / [`hash3`]
//! are stateless integer hashes used by the noise functions and by per-pixel noise, so that any
//! sample can be computed independently (and therefore in parallel with identical results).
//!
//! The noise functions use only `+ - * /`, `floor` and comparisons, so they are bit-identical
//! on every IEEE-754 platform; callers that add `sin`, `exp`, `powf`, ... (libm) are marked where
//! they do so.

pub use crate::rng::{mix64, SplitMix64};

/// Hash of a seed and two integer coordinates.
#[inline]
pub fn hash2(seed: u64, x: i64, y: i64) -> u64 {
    mix64(
        seed ^ (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F),
    )
}

/// `floor` for `|x| < 2^62`, as an integer, inlined (the std `floor` is a libm call on baseline
/// x86_64). Exact: the cast truncates towards zero.
#[inline(always)]
pub fn ifloor(x: f64) -> i64 {
    let i = x as i64;
    if (i as f64) > x {
        i - 1
    } else {
        i
    }
}

/// Hash of a seed and three integer coordinates.
#[inline]
pub fn hash3(seed: u64, x: i64, y: i64, z: i64) -> u64 {
    hash2(seed ^ (z as u64).wrapping_mul(0x1656_67B1_9E37_79F9), x, y)
}

/// Uniform `[0, 1)` from a hash.
#[inline]
pub fn unit(h: u64) -> f64 {
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Approximately standard-normal value from a hash (sum of four uniforms, rescaled; no libm).
#[inline]
pub fn gauss(h: u64) -> f64 {
    let a = (h & 0xFFFF) as f64;
    let b = ((h >> 16) & 0xFFFF) as f64;
    let c = ((h >> 32) & 0xFFFF) as f64;
    let d = (h >> 48) as f64;
    // Each uniform on [0, 65536): mean 32767.5, variance 65536^2/12; sum of 4 -> var 65536^2/3.
    (a + b + c + d - 131070.0) * (1.732_050_807_568_877_2 / 65536.0)
}

/// Sixteen unit gradient directions (multiples of 22.5 deg, written out so no trig is needed).
const GRAD: [[f64; 2]; 16] = [
    [1.0, 0.0],
    [0.923_879_532_511_286_7, 0.382_683_432_365_089_8],
    [0.707_106_781_186_547_5, 0.707_106_781_186_547_5],
    [0.382_683_432_365_089_8, 0.923_879_532_511_286_7],
    [0.0, 1.0],
    [-0.382_683_432_365_089_8, 0.923_879_532_511_286_7],
    [-0.707_106_781_186_547_5, 0.707_106_781_186_547_5],
    [-0.923_879_532_511_286_7, 0.382_683_432_365_089_8],
    [-1.0, 0.0],
    [-0.923_879_532_511_286_7, -0.382_683_432_365_089_8],
    [-0.707_106_781_186_547_5, -0.707_106_781_186_547_5],
    [-0.382_683_432_365_089_8, -0.923_879_532_511_286_7],
    [0.0, -1.0],
    [0.382_683_432_365_089_8, -0.923_879_532_511_286_7],
    [0.707_106_781_186_547_5, -0.707_106_781_186_547_5],
    [0.923_879_532_511_286_7, -0.382_683_432_365_089_8],
];

#[inline]
fn fade(t: f64) -> f64 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

/// 2-D gradient (Perlin) noise with unit lattice spacing, roughly in `[-0.7, 0.7]`, zero at lattice
/// points, C2-continuous.
#[inline]
pub fn gradient_noise(seed: u64, x: f64, y: f64) -> f64 {
    let (ix, iy) = (ifloor(x), ifloor(y));
    let (xf, yf) = (ix as f64, iy as f64);
    let (fx, fy) = (x - xf, y - yf);
    let g = |i: i64, j: i64, dx: f64, dy: f64| {
        let v = GRAD[(hash2(seed, i, j) >> 60) as usize];
        v[0] * dx + v[1] * dy
    };
    let n00 = g(ix, iy, fx, fy);
    let n10 = g(ix + 1, iy, fx - 1.0, fy);
    let n01 = g(ix, iy + 1, fx, fy - 1.0);
    let n11 = g(ix + 1, iy + 1, fx - 1.0, fy - 1.0);
    let u = fade(fx);
    let v = fade(fy);
    let a = n00 + u * (n10 - n00);
    let b = n01 + u * (n11 - n01);
    a + v * (b - a)
}

/// 2-D value noise in `[0, 1)` with unit lattice spacing (quintic interpolation).
#[inline]
pub fn value_noise(seed: u64, x: f64, y: f64) -> f64 {
    let (ix, iy) = (ifloor(x), ifloor(y));
    let (xf, yf) = (ix as f64, iy as f64);
    let u = fade(x - xf);
    let v = fade(y - yf);
    let n00 = unit(hash2(seed, ix, iy));
    let n10 = unit(hash2(seed, ix + 1, iy));
    let n01 = unit(hash2(seed, ix, iy + 1));
    let n11 = unit(hash2(seed, ix + 1, iy + 1));
    let a = n00 + u * (n10 - n00);
    let b = n01 + u * (n11 - n01);
    a + v * (b - a)
}

/// Fractional Brownian motion of [`gradient_noise`]: `octaves` octaves starting at
/// `base_wavelength`, each octave at half the wavelength and `gain` times the amplitude.
/// The result is normalised so that the first octave has amplitude 1 (range about `[-1, 1]`).
pub fn fbm(seed: u64, x: f64, y: f64, base_wavelength: f64, octaves: u32, gain: f64) -> f64 {
    let mut sum = 0.0;
    let mut amp = 1.0;
    let mut freq = 1.0 / base_wavelength;
    for o in 0..octaves {
        // A fixed rotation-like skew between octaves hides the lattice alignment.
        let s = seed.wrapping_add(o as u64 * 0x9E37_79B9);
        let (xr, yr) = (x * 0.8 - y * 0.6, x * 0.6 + y * 0.8);
        let (xx, yy) = if o % 2 == 0 { (x, y) } else { (xr, yr) };
        sum += amp
            * 1.4
            * gradient_noise(s, xx * freq + o as f64 * 17.31, yy * freq - o as f64 * 9.73);
        amp *= gain;
        freq *= 2.0;
    }
    sum
}

/// Cellular (Worley) noise with one feature point per unit cell: returns `(f1, f2, id)`, the
/// distances to the nearest and second-nearest feature points and a hash of the nearest cell.
pub fn worley(seed: u64, x: f64, y: f64) -> (f64, f64, u64) {
    let (ix, iy) = (ifloor(x), ifloor(y));
    let mut d1 = f64::INFINITY;
    let mut d2 = f64::INFINITY;
    let mut id = 0;
    for j in -1..=1 {
        for i in -1..=1 {
            let h = hash2(seed, ix + i, iy + j);
            let px = (ix + i) as f64 + 0.1 + 0.8 * unit(h);
            let py = (iy + j) as f64 + 0.1 + 0.8 * unit(mix64(h));
            let d = (px - x) * (px - x) + (py - y) * (py - y);
            if d < d1 {
                d2 = d1;
                d1 = d;
                id = h;
            } else if d < d2 {
                d2 = d;
            }
        }
    }
    (d1.sqrt(), d2.sqrt(), id)
}

/// Hermite smoothstep of `x` between `e0` and `e1` (clamped).
#[inline]
pub fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

#[inline]
pub fn lerp(a: f64, b: f64, t: f64) -> f64 {
    a + (b - a) * t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_ranges() {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for i in 0..10000 {
            let v = gradient_noise(7, i as f64 * 0.137, i as f64 * 0.071 + 3.0);
            lo = lo.min(v);
            hi = hi.max(v);
        }
        assert!(lo > -1.0 && hi < 1.0 && hi - lo > 0.6, "{lo} {hi}");
        let g: f64 = (0..10000).map(|i| gauss(mix64(i))).sum::<f64>() / 10000.0;
        assert!(g.abs() < 0.05);
    }
}
