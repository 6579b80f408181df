//! The C configuration struct and its conversion to the core's `PipelineConfig`.
//!
//! Values are in the core's fixed-point formats (Q16 intrinsics, Q30 rotation, millimetres,
//! Q15 tables and weights), so a C caller gives exactly the bits the core uses; only the
//! Equation 1 thresholds are degrees (converted once, at construction). Enum-like fields are
//! plain `uint32_t` holding the constants of their enum, so that a value outside them is
//! refused (`REGOLITH_STATUS_CONFIG_FIELD`) instead of being undefined behaviour.

use crate::boundary::{region, slice};
use crate::status::{Fault, RegolithBufferKind, RegolithStatus};
use regolith_core::appearance_cost::{ReductionTable, MAX_CLASSES};
use regolith_core::camera::{Camera, Extrinsics, Intrinsics};
use regolith_core::class_veto::ClassVeto;
use regolith_core::cost::Cost;
use regolith_core::fusion::Weights;
use regolith_core::geometry::GeometryConfig;
use regolith_core::grid::{Aggregation, GridConfig};
use regolith_core::normals::NormalConfig;
use regolith_core::pipeline::{
    Models, PipelineConfig, UnknownPolicy, APPEARANCE_WEIGHTS, HYBRID_WEIGHTS, INTEGRITY_PERIOD,
};
use regolith_core::slope_cost::SlopeCostParams;
use regolith_core::source_veto::Veto;

/// Entries of a reduction table (classes per head, at most).
pub const REGOLITH_MAX_CLASSES: usize = 256;

const _: () = assert!(REGOLITH_MAX_CLASSES == MAX_CLASSES);

/// `RegolithConfig::models`: which networks run.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RegolithModels {
    /// One blob with a semantic and a roughness head (`multitask_model`).
    Multitask = 0,
    /// Two single-head blobs (`semantic_model`, `roughness_model`), run in turn.
    TwoNets = 1,
}

/// `RegolithConfig::grid_aggregation`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RegolithAggregation {
    /// Rounded mean of the costs reaching a cell.
    Mean = 0,
    /// Maximum (conservative).
    Max = 1,
}

/// `RegolithConfig::one_sided`: c_H of a cell only one side has seen.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RegolithOneSided {
    /// Unknown.
    Strict = 0,
    /// The known side's cost alone.
    UseKnown = 1,
}

/// A model blob (`regolith-quant` output) in caller memory: RAM, or flash mapped in the
/// address space. It must stay valid and unchanged while a pipeline built on it lives.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct RegolithBlob {
    /// First byte.
    pub data: *const u8,
    /// Bytes.
    pub len: usize,
}

/// Everything the pipeline is configured with. Start from `regolith_config_default`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct RegolithConfig {
    /// Image width at working resolution, pixels (the networks' input width).
    pub width: u16,
    /// Image height, pixels.
    pub height: u16,
    /// Focal length x, Q16 pixels.
    pub fx_q16: i32,
    /// Focal length y, Q16 pixels.
    pub fy_q16: i32,
    /// Principal point x, Q16 pixels (pixel centres at integer coordinates).
    pub cx_q16: i32,
    /// Principal point y, Q16 pixels.
    pub cy_q16: i32,
    /// Rotation optical -> base_link, row-major, Q30 (2^30 = 1.0); orthonormal within 2^-20,
    /// determinant +1.
    pub rotation_q30: [i32; 9],
    /// Camera origin in base_link (x forward, y left, z up), mm.
    pub translation_mm: [i32; 3],
    /// Normal window radius, pixels (1..=7).
    pub normal_radius_px: u8,
    /// Valid points a window needs for a normal.
    pub normal_min_neighbours: u16,
    /// Depth-adaptive window: depth in mm at which a 1000 px focal length gives radius 1
    /// (0: the fixed window of `normal_radius_px`, which is then the largest radius).
    pub normal_unit_depth_mm: u16,
    /// Smallest radius of the depth-adaptive window, pixels (1..=normal_radius_px).
    pub normal_min_radius_px: u8,
    /// Equation 1 soft threshold, degrees (0 < t_soft < t <= 90).
    pub t_soft_deg: f64,
    /// Equation 1 hard threshold, degrees.
    pub t_deg: f64,
    /// Grid cells along x (forward).
    pub grid_cells_x: u16,
    /// Grid cells along y (left).
    pub grid_cells_y: u16,
    /// Cell side, mm.
    pub grid_resolution_mm: u16,
    /// A `RegolithAggregation` value.
    pub grid_aggregation: u32,
    /// Table 1: Q15 cost reduction per semantic class (first `semantic_classes` used).
    pub semantic_reduction_q15: [u16; REGOLITH_MAX_CLASSES],
    /// Entries of the semantic table (the semantic head's classes).
    pub semantic_classes: u16,
    /// Table 2: Q15 cost reduction per roughness level.
    pub roughness_reduction_q15: [u16; REGOLITH_MAX_CLASSES],
    /// Entries of the roughness table.
    pub roughness_classes: u16,
    /// w_S of c_A = w_S c_sem + w_R c_rough, Q15; w_S + w_R = 32768.
    pub w_s_q15: u16,
    /// w_R, Q15.
    pub w_r_q15: u16,
    /// w_A of c_H = w_A c_A + w_G c_G, Q15; w_A + w_G = 32768.
    pub w_a_q15: u16,
    /// w_G, Q15.
    pub w_g_q15: u16,
    /// A `RegolithOneSided` value.
    pub one_sided: u32,
    /// Re-check the blobs' CRC-32 every this many frames (1 = every frame), >= 1.
    pub integrity_period: u32,
    /// The class veto's semantic class (< `semantic_classes`), or `REGOLITH_CLASS_VETO_OFF`
    /// (the default: the paper's map). Cells where at least `class_veto_share_q15` of the
    /// pixels are this class at confidence >= `class_veto_confidence_q15` cost 1.0 in c_A
    /// and c_H.
    pub class_veto_class: u16,
    /// The least head confidence of a hit, Q15, 1..=32768 (when the veto is on).
    pub class_veto_confidence_q15: u16,
    /// The least share of hits that forbids a cell, Q15, 1..=32768 (when the veto is on).
    pub class_veto_share_q15: u16,
    /// The semantic veto's threshold, Q15 1..=32768, or 0 (the default: off, the paper's
    /// map). Cells whose c_sem is at least this cost at least `semantic_veto_floor_q15` in
    /// c_A and c_H (32768 32768 forbids them; 29491 32768 is the host tools' 0.9 rock veto).
    pub semantic_veto_threshold_q15: u16,
    /// The semantic veto's floor, Q15, 1..=32768 (when the veto is on).
    pub semantic_veto_floor_q15: u16,
    /// A `RegolithModels` value.
    pub models: u32,
    /// The multitask model (`REGOLITH_MODELS_MULTITASK`).
    pub multitask_model: RegolithBlob,
    /// The semantic model (`REGOLITH_MODELS_TWO_NETS`).
    pub semantic_model: RegolithBlob,
    /// The roughness model (`REGOLITH_MODELS_TWO_NETS`).
    pub roughness_model: RegolithBlob,
}

/// `RegolithConfig::class_veto_class`: no class veto.
pub const REGOLITH_CLASS_VETO_OFF: u16 = 0xFFFF;

const NO_BLOB: RegolithBlob = RegolithBlob {
    data: core::ptr::null(),
    len: 0,
};

fn table_array(t: &ReductionTable) -> ([u16; MAX_CLASSES], u16) {
    let mut a = [0u16; MAX_CLASSES];
    a.iter_mut().zip(t.values()).for_each(|(a, &v)| *a = v);
    (a, t.classes() as u16)
}

impl RegolithConfig {
    /// The paper's defaults around an unset (all-zero, invalid) camera and no models.
    pub fn defaults() -> RegolithConfig {
        let (semantic_reduction_q15, semantic_classes) = table_array(&ReductionTable::SEMANTIC);
        let (roughness_reduction_q15, roughness_classes) = table_array(&ReductionTable::ROUGHNESS);
        let grid = GridConfig::DEFAULT;
        let n = NormalConfig::DEFAULT;
        let deg = |a: regolith_core::Angle| a.0 as f64 * (360.0 / 4_294_967_296.0);
        RegolithConfig {
            width: 0,
            height: 0,
            fx_q16: 0,
            fy_q16: 0,
            cx_q16: 0,
            cy_q16: 0,
            rotation_q30: [0; 9],
            translation_mm: [0; 3],
            normal_radius_px: n.radius_px,
            normal_min_neighbours: n.min_neighbours,
            normal_unit_depth_mm: n.unit_depth_mm,
            normal_min_radius_px: n.min_radius_px,
            t_soft_deg: deg(SlopeCostParams::DEFAULT.t_soft()),
            t_deg: deg(SlopeCostParams::DEFAULT.t()),
            grid_cells_x: grid.cells_x,
            grid_cells_y: grid.cells_y,
            grid_resolution_mm: grid.resolution_mm,
            grid_aggregation: match grid.aggregation {
                Aggregation::Mean => RegolithAggregation::Mean as u32,
                Aggregation::Max => RegolithAggregation::Max as u32,
            },
            semantic_reduction_q15,
            semantic_classes,
            roughness_reduction_q15,
            roughness_classes,
            w_s_q15: APPEARANCE_WEIGHTS.first(),
            w_r_q15: APPEARANCE_WEIGHTS.second(),
            w_a_q15: HYBRID_WEIGHTS.first(),
            w_g_q15: HYBRID_WEIGHTS.second(),
            one_sided: RegolithOneSided::Strict as u32,
            integrity_period: INTEGRITY_PERIOD,
            class_veto_class: REGOLITH_CLASS_VETO_OFF,
            class_veto_confidence_q15: 0,
            class_veto_share_q15: 0,
            semantic_veto_threshold_q15: 0,
            semantic_veto_floor_q15: 0,
            models: RegolithModels::Multitask as u32,
            multitask_model: NO_BLOB,
            semantic_model: NO_BLOB,
            roughness_model: NO_BLOB,
        }
    }
}

/// Fills `*config` with the paper's defaults: Tables 1 and 2, w_S / w_R = 0.7 / 0.3,
/// w_A / w_G = 0.5 / 0.5, t_soft = 30 deg, t = 70 deg, 5x5 normal window with 13
/// neighbours, 100 x 100 cells of 100 mm with mean aggregation, the strict one-sided rule,
/// the CRC checked every frame, no class veto (`REGOLITH_CLASS_VETO_OFF`, the core's
/// default; `regolith sim` and the host runner default to sand at 0.8 / 0.5), no semantic
/// veto (threshold 0; the host tools default to 0.9, lethal), a multitask model. The camera is zero (invalid) and the
/// blobs are NULL: set them before use.
///
/// # Safety
/// `config` is NULL (refused) or valid for writing one `RegolithConfig`.
#[no_mangle]
pub unsafe extern "C" fn regolith_config_default(config: *mut RegolithConfig) -> RegolithStatus {
    if config.is_null() {
        return RegolithStatus::NullPointer;
    }
    if !config.is_aligned() {
        return RegolithStatus::Misaligned;
    }
    // SAFETY: non-null and aligned (checked); valid for one write by the contract; `write`
    // does not read the old contents.
    unsafe { config.write(RegolithConfig::defaults()) };
    RegolithStatus::Ok
}

fn field(text: &'static str) -> Fault {
    Fault::at(
        RegolithStatus::ConfigField,
        RegolithBufferKind::Config,
        text,
    )
}

fn table(
    values: &[u16; MAX_CLASSES],
    classes: u16,
    text: &'static str,
) -> Result<ReductionTable, Fault> {
    let used = values.get(..classes as usize).ok_or(field(text))?;
    ReductionTable::new(used).map_err(config_error)
}

fn config_error(e: regolith_core::ConfigError) -> Fault {
    Fault::from(regolith_core::pipeline::PipelineError::from(
        regolith_core::Error::from(e),
    ))
}

/// A blob as a slice borrowed for `'m`.
///
/// # Safety
/// `b.data` is NULL (refused) or points to `b.len` initialised bytes that stay valid and
/// unwritten for `'m` (the header's contract on blobs).
unsafe fn blob<'m>(b: &RegolithBlob) -> Result<&'m [u8], Fault> {
    let r = region(b.data, b.len, RegolithBufferKind::Model, false)?;
    // SAFETY: `r` was checked for this pointer and element type; the rest is this
    // function's contract.
    Ok(unsafe { slice(b.data, &r) })
}

/// The core configuration from the C one.
///
/// # Safety
/// The blobs the configuration names satisfy [`RegolithBlob`]'s contract for `'m`.
pub(crate) unsafe fn to_core<'m>(c: &RegolithConfig) -> Result<PipelineConfig<'m>, Fault> {
    let r = &c.rotation_q30;
    let rotation_q30 = [[r[0], r[1], r[2]], [r[3], r[4], r[5]], [r[6], r[7], r[8]]];
    let aggregation = match c.grid_aggregation {
        0 => Aggregation::Mean,
        1 => Aggregation::Max,
        _ => return Err(field("grid_aggregation is not a RegolithAggregation value")),
    };
    let one_sided = match c.one_sided {
        0 => UnknownPolicy::Strict,
        1 => UnknownPolicy::UseKnown,
        _ => return Err(field("one_sided is not a RegolithOneSided value")),
    };
    let models = match c.models {
        // SAFETY: the blob contract is this function's.
        0 => Models::Multitask(unsafe { blob(&c.multitask_model) }?),
        1 => Models::TwoNets {
            // SAFETY: as above.
            semantic: unsafe { blob(&c.semantic_model) }?,
            // SAFETY: as above.
            roughness: unsafe { blob(&c.roughness_model) }?,
        },
        _ => return Err(field("models is not a RegolithModels value")),
    };
    let geometry = GeometryConfig {
        camera: Camera {
            intrinsics: Intrinsics {
                width: c.width,
                height: c.height,
                fx_q16: c.fx_q16,
                fy_q16: c.fy_q16,
                cx_q16: c.cx_q16,
                cy_q16: c.cy_q16,
            },
            extrinsics: Extrinsics {
                rotation_q30,
                translation_mm: c.translation_mm,
            },
        },
        normals: NormalConfig {
            radius_px: c.normal_radius_px,
            min_neighbours: c.normal_min_neighbours,
            unit_depth_mm: c.normal_unit_depth_mm,
            min_radius_px: c.normal_min_radius_px,
        },
        slope_cost: SlopeCostParams::from_degrees(c.t_soft_deg, c.t_deg).map_err(config_error)?,
        grid: GridConfig {
            cells_x: c.grid_cells_x,
            cells_y: c.grid_cells_y,
            resolution_mm: c.grid_resolution_mm,
            aggregation,
        },
    };
    let class_veto = match c.class_veto_class {
        REGOLITH_CLASS_VETO_OFF => None,
        class => {
            let class = u8::try_from(class).map_err(|_| {
                field("class_veto_class is above 255 and not REGOLITH_CLASS_VETO_OFF")
            })?;
            let share = Cost(c.class_veto_share_q15);
            Some(
                ClassVeto::new(class, c.class_veto_confidence_q15, share).ok_or(field(
                    "class_veto_confidence_q15 or class_veto_share_q15 is outside 1..=32768",
                ))?,
            )
        }
    };
    let semantic_veto = match c.semantic_veto_threshold_q15 {
        0 => None,
        t => {
            let (t, f) = (Cost(t), Cost(c.semantic_veto_floor_q15));
            Some(Veto::new(t, f).ok_or(field(
                "semantic_veto_threshold_q15 or semantic_veto_floor_q15 is outside 1..=32768",
            ))?)
        }
    };
    let too_many = "a class count is above REGOLITH_MAX_CLASSES";
    Ok(PipelineConfig {
        geometry,
        semantic: table(&c.semantic_reduction_q15, c.semantic_classes, too_many)?,
        roughness: table(&c.roughness_reduction_q15, c.roughness_classes, too_many)?,
        appearance_weights: Weights::new(c.w_s_q15, c.w_r_q15).map_err(config_error)?,
        hybrid_weights: Weights::new(c.w_a_q15, c.w_g_q15).map_err(config_error)?,
        one_sided,
        models,
        integrity_period: c.integrity_period,
        class_veto,
        semantic_veto,
    })
}
