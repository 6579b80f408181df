//! The hybrid pipeline's golden cases: frames built from closed-form integer formulas (so
//! `core/ffi/tests/c/pipeline_test.c` builds the same bytes in C) and one digest line per
//! case over every output and the frame report.
//!
//! - [`SMALL`], 32x32, with the checked-in two-head UNet `tests/golden/unet_tiny_2head.rgm`
//!   (a semantic and a roughness head, built by `verify/tests/model_golden.rs`): the case the
//!   C interface checks too.
//! - [`FULL`], 256x256, with the shipped multitask model (`regolith-models`), the
//!   navigation camera's size: the full-size arena and frame on every CPU.
//!
//! The scene: a level camera 800 mm up over a flat floor, sky down to the horizon row, a
//! vertical pillar 1800 mm ahead, +-3 mm hashed depth noise and hashed dropouts. The
//! configuration departs from the defaults where the C interface must map a value (max
//! aggregation, the `UseKnown` one-sided rule) so that a wrong mapping changes the digest.

use regolith_core::appearance_cost::MAX_CLASSES;
use regolith_core::backproject::Point;
use regolith_core::camera::{Camera, Extrinsics, Intrinsics};
use regolith_core::checksum::Fnv1a;
use regolith_core::cost::Cost;
use regolith_core::geometry::GeometryConfig;
use regolith_core::grid::{Aggregation, CellAccumulator, GridConfig};
use regolith_core::normals::{NormalConfig, WindowMoments};
use regolith_core::pipeline::{
    FrameIn, FrameReport, GridLayer, Models, Outputs, Pipeline, PipelineConfig, PipelineError,
    Scratch, UnknownPolicy, GRID_LAYERS,
};
use regolith_core::slope_cost::SlopeCostParams;
use regolith_sim::rng::splitmix64;

/// The model: 32x32 RGB in, a semantic head (4 classes) then a roughness head (4 levels).
pub static MODEL: &[u8] = include_bytes!("../golden/unet_tiny_2head.rgm");

/// One golden scene: the camera and the frame's closed-form parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Spec {
    /// Name in the digest line.
    pub name: &'static str,
    /// Frame width (the model's input width).
    pub width: u16,
    /// Frame height.
    pub height: u16,
    /// Focal length, pixels (both axes); the principal point is the image centre across and
    /// the horizon row down.
    pub focal_px: u32,
    /// Principal point row; rows at or above it see sky.
    pub horizon_row: u32,
    /// Pillar columns, inclusive.
    pub pillar_columns: [u32; 2],
}

/// The small case: 32x32 with the tiny two-head UNet ([`MODEL`]).
pub const SMALL: Spec = Spec {
    name: "pipeline_hybrid",
    width: 32,
    height: 32,
    focal_px: 28,
    horizon_row: 4,
    pillar_columns: [11, 19],
};

/// The full-size case: 256x256 with the shipped multitask model (`regolith-models`), the
/// navigation camera's focal length.
pub const FULL: Spec = Spec {
    name: "pipeline_shipped",
    width: 256,
    height: 256,
    focal_px: 222,
    horizon_row: 40,
    pillar_columns: [100, 150],
};

/// Frame width of [`SMALL`].
pub const WIDTH: u16 = SMALL.width;
/// Frame height of [`SMALL`].
pub const HEIGHT: u16 = SMALL.height;
/// Camera height above the floor, mm.
pub const CAMERA_HEIGHT_MM: i32 = 800;
/// Planar depth of the pillar, mm.
pub const PILLAR_MM: u32 = 1800;
/// Floor beyond this planar depth (mm) is invalid (out of the sensor's range).
pub const MAX_RANGE_MM: u32 = 30000;
/// Hash seed of the depth noise and dropouts.
pub const DEPTH_SEED: u64 = 0x5EED_DEE7;
/// Hash seed of the RGB texture.
pub const RGB_SEED: u64 = 0x5EED_0C0B;
/// A pixel whose depth hash is `0 mod DROPOUT_MOD` is invalid.
pub const DROPOUT_MOD: u64 = 29;

// Checked-in digest line, first written from an x86_64 run. After an intended change of the
// core, the model or this case, on x86_64 only: `REGOLITH_GOLDEN_BLESS=1 cargo test --release
// -p regolith-tests --test golden_pipeline` rewrites the block between the markers; review
// the diff, then rerun `scripts/cross_check.sh` and `scripts/ffi_check.sh`.
// BEGIN GOLDEN
/// The golden line of [`digest_line`] for [`SMALL`].
pub const EXPECTED: &str = "GOLDEN pipeline_hybrid input=8c9d5b4402f5156d labels=ffce1728aaa2ebf7 confidence=1577f5e13973d71a slope_cost=9c27909d739ef7a2 pixel_cells=ae21d442d4e20750 semantic=e61ae6293791f97a roughness=e0df62dfbbe1adda appearance=ed830088fbb06991 geometry=30f28e8393df6783 hybrid=f4c7f1b31b1ee16f integrity_checked=1 valid_points=837 known_normals=823 points_in_grid=725 known_cells=282/282/282/282/282 semantic_pixels=873/0/151/0 roughness_pixels=0/0/2/1022 other_classes=0";
/// The golden line of [`digest_line`] for [`FULL`].
pub const EXPECTED_FULL: &str = "GOLDEN pipeline_shipped input=3c3f2913db7d3337 labels=4e9cf0fbaaafa879 confidence=3f9b564178a3977d slope_cost=06d58a5e8551e479 pixel_cells=650642b39e4c3110 semantic=d36d4b24f3a768f1 roughness=2bb61da2533289d3 appearance=cad6019c5d079390 geometry=dca917c25bbf1a7d hybrid=867b03689aaa4d42 integrity_checked=1 valid_points=52118 known_normals=52085 points_in_grid=44279 known_cells=783/783/783/783/783 semantic_pixels=5849/1093/2/58592 roughness_pixels=0/150/14063/51323 other_classes=0";
// END GOLDEN

fn pixel_hash(seed: u64, u: u32, v: u32) -> u64 {
    splitmix64(seed ^ ((v as u64) << 32 | u as u64))
}

/// Depth of pixel `(u, v)`, mm (0 = invalid): the floor's planar depth
/// `round(f h / (v - cy))` (invalid beyond [`MAX_RANGE_MM`]), the pillar's where it is
/// nearer, plus noise.
pub fn depth_at(spec: &Spec, u: u32, v: u32) -> u16 {
    let x = pixel_hash(DEPTH_SEED, u, v);
    if v <= spec.horizon_row || x.is_multiple_of(DROPOUT_MOD) {
        return 0;
    }
    let rows = v - spec.horizon_row;
    let floor = (spec.focal_px * CAMERA_HEIGHT_MM as u32 + rows / 2) / rows;
    let in_pillar = (spec.pillar_columns[0]..=spec.pillar_columns[1]).contains(&u);
    let d = if in_pillar && floor > PILLAR_MM {
        PILLAR_MM
    } else if floor > MAX_RANGE_MM {
        return 0;
    } else {
        floor
    };
    (d + ((x >> 32) % 7) as u32 - 3) as u16
}

/// The frame of `spec`: RGB8 interleaved and depth, row-major.
pub fn frame_of(spec: &Spec) -> (Vec<u8>, Vec<u16>) {
    let (w, h) = (spec.width as u32, spec.height as u32);
    let mut rgb = Vec::with_capacity((w * h * 3) as usize);
    let mut depth = Vec::with_capacity((w * h) as usize);
    for v in 0..h {
        for u in 0..w {
            let x = pixel_hash(RGB_SEED, u, v);
            rgb.push(((u * 8 + v * 3) & 0xff) as u8);
            rgb.push((x >> 24) as u8);
            rgb.push((((u ^ v) * 9 + (x as u32 & 31)) & 0xff) as u8);
            depth.push(depth_at(spec, u, v));
        }
    }
    (rgb, depth)
}

/// The frame of [`SMALL`].
pub fn frame() -> (Vec<u8>, Vec<u16>) {
    frame_of(&SMALL)
}

/// The camera of `spec`: level, looking along +x, 800 mm up; pixel centres at integers,
/// principal point between the two middle columns and on the horizon row. Exact in Q16
/// and Q30.
pub fn camera_of(spec: &Spec) -> Camera {
    let one = 1 << 30;
    let f = (spec.focal_px as i32) << 16;
    Camera {
        intrinsics: Intrinsics {
            width: spec.width,
            height: spec.height,
            fx_q16: f,
            fy_q16: f,
            cx_q16: ((spec.width as i32) << 15) - (1 << 15),
            cy_q16: (spec.horizon_row as i32) << 16,
        },
        extrinsics: Extrinsics {
            rotation_q30: [[0, 0, one], [-one, 0, 0], [0, -one, 0]],
            translation_mm: [0, 0, CAMERA_HEIGHT_MM],
        },
    }
}

/// The camera of [`SMALL`].
pub fn camera() -> Camera {
    camera_of(&SMALL)
}

/// The configuration of `spec` with `models`: the paper's tables, thresholds and weights;
/// 80 x 40 cells of 100 mm, max aggregation, `UseKnown`, the CRC checked every frame.
pub fn config_of<'m>(spec: &Spec, models: Models<'m>) -> PipelineConfig<'m> {
    let geometry = GeometryConfig {
        camera: camera_of(spec),
        normals: NormalConfig::DEFAULT,
        slope_cost: SlopeCostParams::DEFAULT,
        grid: GridConfig {
            cells_x: 80,
            cells_y: 40,
            resolution_mm: 100,
            aggregation: Aggregation::Max,
        },
    };
    let mut c = PipelineConfig::new(geometry, models);
    c.one_sided = UnknownPolicy::UseKnown;
    c
}

/// The configuration of [`SMALL`] with [`MODEL`].
pub fn config() -> PipelineConfig<'static> {
    config_of(&SMALL, Models::Multitask(MODEL))
}

/// The configuration of [`FULL`] with the shipped multitask model.
pub fn config_full() -> PipelineConfig<'static> {
    config_of(&FULL, Models::Multitask(regolith_models::DEFAULT[0].blob))
}

/// Every output of one frame.
#[derive(Debug, Clone)]
pub struct PipelineRun {
    /// The frame report.
    pub report: FrameReport,
    /// Semantic classes, then roughness levels.
    pub labels: Vec<u8>,
    /// Confidences, same layout.
    pub confidence: Vec<u16>,
    /// Per-pixel Equation 1 cost.
    pub slope_cost: Vec<Cost>,
    /// Per-pixel cell.
    pub pixel_cells: Vec<u32>,
    /// The five grids in [`GridLayer`] order.
    pub grids: Vec<Cost>,
    /// Cells per grid.
    pub cells: usize,
}

impl PipelineRun {
    /// The grid of layer `l`.
    pub fn layer(&self, l: GridLayer) -> &[Cost] {
        &self.grids[l.index() * self.cells..][..self.cells]
    }

    /// Asserts that a run with a veto (`self`) left every output but c_A and c_H as the run
    /// without it (`off`): per-pixel outputs and the c_sem, c_rough and c_G grids.
    pub fn assert_sources_unchanged(&self, off: &PipelineRun) {
        assert_eq!(self.labels, off.labels);
        assert_eq!(self.confidence, off.confidence);
        assert_eq!(self.slope_cost, off.slope_cost);
        assert_eq!(self.pixel_cells, off.pixel_cells);
        for l in [
            GridLayer::Semantic,
            GridLayer::Roughness,
            GridLayer::Geometry,
        ] {
            assert_eq!(self.layer(l), off.layer(l), "{l:?} changed");
        }
    }
}

/// Runs `config` on the frame `(rgb, depth)` on freshly allocated buffers of the stated sizes.
pub fn run(
    config: &PipelineConfig<'_>,
    rgb: &[u8],
    depth: &[u16],
) -> Result<PipelineRun, PipelineError> {
    let mut p = Pipeline::new(config)?;
    let s = p.sizes();
    let mut arena = vec![0i8; s.arena];
    let mut rays = vec![[0i64; 3]; s.rays];
    let mut moments = vec![WindowMoments::ZERO; s.moments];
    let mut points = vec![Point::INVALID; s.points];
    let mut acc = vec![CellAccumulator::default(); s.accumulators];
    let mut shares = vec![Cost::UNKNOWN; s.shares];
    let mut labels = vec![0u8; s.labels];
    let mut confidence = vec![0u16; s.labels];
    let mut slope_cost = vec![Cost::ZERO; s.pixel_layers];
    let mut pixel_cells = vec![0u32; s.pixel_layers];
    let mut grids = vec![Cost::ZERO; s.grids];
    let report = p.process(
        &FrameIn { rgb, depth },
        &mut Scratch {
            arena: &mut arena,
            rays: &mut rays,
            moments: &mut moments,
            points: &mut points,
            cells: &mut acc,
            shares: &mut shares,
        },
        &mut Outputs {
            labels: &mut labels,
            confidence: &mut confidence,
            pixel_slope_cost: &mut slope_cost,
            pixel_cells: &mut pixel_cells,
            grids: &mut grids,
        },
    )?;
    Ok(PipelineRun {
        report,
        labels,
        confidence,
        slope_cost,
        pixel_cells,
        grids,
        cells: s.cells,
    })
}

fn fnv_u16(x: impl Iterator<Item = u16>) -> u64 {
    let mut h = Fnv1a::new();
    x.for_each(|x| h.u16(x));
    h.finish()
}

fn counts(c: &[u32; MAX_CLASSES], classes: usize) -> String {
    let shown: Vec<String> = c.iter().take(classes).map(|n| n.to_string()).collect();
    shown.join("/")
}

/// The digest line: FNV-1a 64 (little-endian bytes) of the input and of every output, each
/// grid separately, then the report's fields. Class counts print the first four entries
/// (the tables' classes) and the line says `other_classes=N` for the sum of the rest.
pub fn digest_line(name: &str, rgb: &[u8], depth: &[u16], r: &PipelineRun) -> String {
    let mut input = Fnv1a::new();
    input.bytes(rgb);
    depth.iter().for_each(|&d| input.u16(d));
    let mut labels = Fnv1a::new();
    labels.bytes(&r.labels);
    let mut cells = Fnv1a::new();
    r.pixel_cells.iter().for_each(|&c| cells.u32(c));
    let mut line = format!(
        "GOLDEN {name} input={:016x} labels={:016x} confidence={:016x} \
         slope_cost={:016x} pixel_cells={:016x}",
        input.finish(),
        labels.finish(),
        fnv_u16(r.confidence.iter().copied()),
        fnv_u16(r.slope_cost.iter().map(|c| c.0)),
        cells.finish(),
    );
    for (layer, grid) in GridLayer::ALL.iter().zip(r.grids.chunks_exact(r.cells)) {
        line += &format!(
            " {}={:016x}",
            layer.name(),
            fnv_u16(grid.iter().map(|c| c.0))
        );
    }
    let rep = &r.report;
    let known: Vec<String> = rep.known_cells.iter().map(|n| n.to_string()).collect();
    let other: u64 = (rep.semantic_pixels.iter().skip(4))
        .chain(rep.roughness_pixels.iter().skip(4))
        .map(|&n| n as u64)
        .sum();
    line += &format!(
        " integrity_checked={} valid_points={} known_normals={} points_in_grid={} \
         known_cells={} semantic_pixels={} roughness_pixels={} other_classes={}",
        rep.integrity_checked as u8,
        rep.valid_points,
        rep.known_normals,
        rep.points_in_grid,
        known.join("/"),
        counts(&rep.semantic_pixels, 4),
        counts(&rep.roughness_pixels, 4),
        other,
    );
    debug_assert_eq!(known.len(), GRID_LAYERS);
    line
}
