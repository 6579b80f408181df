//! Scene lighting: sun direction and strength, sky ambient, dust haze and exposure.

use super::noise::{mix64, SplitMix64};

/// Lighting of one frame. Angles: azimuth counter-clockwise from world +x, elevation above the
/// horizon.
#[derive(Clone, Debug, PartialEq)]
pub struct Lighting {
    /// Sun azimuth, degrees, counter-clockwise from world +x (towards +y).
    pub sun_azimuth_deg: f64,
    /// Sun elevation above the horizon, degrees (low sun 5..15 deg gives long hard shadows).
    pub sun_elevation_deg: f64,
    /// Direct sun irradiance on a surface facing the sun (1.0 nominal).
    pub sun_intensity: f64,
    /// Diffuse sky irradiance on a horizontal surface, relative to `sun_intensity = 1`
    /// (Mars' dusty sky: 0.15 .. 0.45).
    pub sky_ambient: f64,
    /// Dust haze extinction per metre of range: a surface at range `r` keeps `exp(-haze * r)` of
    /// its radiance and takes the rest from the dusty sky colour. 0 = no haze.
    pub haze: f64,
    /// Exposure multiplier applied to the radiance before the tone curve (1.0 nominal).
    pub exposure: f64,
}

impl Default for Lighting {
    /// Mid-morning sun (azimuth 120 deg, elevation 35 deg), light haze.
    fn default() -> Self {
        Lighting {
            sun_azimuth_deg: 120.0,
            sun_elevation_deg: 35.0,
            sun_intensity: 1.0,
            sky_ambient: 0.25,
            haze: 0.004,
            exposure: 1.0,
        }
    }
}

impl Lighting {
    /// Random lighting for a dataset frame, deterministic from `seed`: any azimuth; elevation 5..15
    /// deg (low sun) in 30 % of the frames, 15..75 deg otherwise; sun 0.8..1.2; sky ambient
    /// 0.12..0.4; haze 0..0.03 /m (none in a quarter of the frames); exposure 0.75..1.3.
    pub fn random(seed: u64) -> Lighting {
        let mut r = SplitMix64::new(mix64(seed ^ 0x0011_6417_5EED));
        let sun_azimuth_deg = r.range(0.0, 360.0);
        let low = r.next_f64() < 0.3;
        let sun_elevation_deg = if low {
            r.range(5.0, 15.0)
        } else {
            r.range(15.0, 75.0)
        };
        let sun_intensity = r.range(0.8, 1.2);
        let sky_ambient = r.range(0.12, 0.4);
        let hz = r.next_f64();
        let haze = if hz < 0.25 { 0.0 } else { 0.03 * hz * hz };
        let exposure = r.range(0.75, 1.3);
        Lighting {
            sun_azimuth_deg,
            sun_elevation_deg,
            sun_intensity,
            sky_ambient,
            haze,
            exposure,
        }
    }

    /// Unit vector towards the sun in the world frame (libm `sin`/`cos`).
    pub fn sun_direction(&self) -> [f64; 3] {
        let az = self.sun_azimuth_deg.to_radians();
        let el = self.sun_elevation_deg.to_radians();
        let (se, ce) = el.sin_cos();
        let (sa, ca) = az.sin_cos();
        [ce * ca, ce * sa, se]
    }
}
