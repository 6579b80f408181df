//! Regolith core: depth frame in, robot-centric traversability cost grid out.
//!
//! `#![no_std]`, no `alloc`, no `unsafe`. Every buffer is provided by the caller, and every
//! stage states how much scratch it needs as `*_scratch_len(..)`, in elements of its documented
//! scratch type (bytes: [`geometry::GeometryConfig::scratch_bytes`]; a model's arena:
//! [`model::ModelView::arena_len`]). The per-frame path uses integer
//! arithmetic only, so the same input gives the same bits on every CPU (big-endian included).
//! Floating point appears only where configuration in degrees or metres is turned into fixed
//! point, once, before the first frame.
//!
//! Data flow of the geometry half (see `geometry::process_depth`):
//!
//! ```text
//! depth u16 mm --backproject--> Point (i32 mm, base_link)
//!              --normals------> Normal (i32 direction, oriented to +Z) | unknown
//!              --slope--------> Angle (u32 binary angle, 2^32 per turn) | unknown
//!              --slope_cost---> Cost (u16 Q15, 1.0 = 32768)             | unknown
//!              --grid---------> cost grid (mean or max per cell) + pixel -> cell table
//! ```
//!
//! Number formats are documented in [`fixed`], [`angle`] and [`cost`].

#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]
#![deny(unused, dead_code)]

pub mod angle;
pub mod appearance_cost;
pub mod backproject;
pub mod camera;
pub mod checksum;
pub mod class_veto;
pub mod cost;
pub mod crc32;
pub mod downscale;
pub mod eigen;
pub mod error;
pub mod fixed;
pub mod fusion;
pub mod geometry;
pub mod global_map;
pub mod grid;
pub mod model;
pub mod nn;
pub mod normals;
pub mod pipeline;
pub mod planner;
pub mod quant;
pub mod slope;
pub mod slope_cost;
pub mod source_veto;
pub mod wire;

pub use angle::Angle;
pub use backproject::Point;
pub use camera::{Camera, Extrinsics, Intrinsics};
pub use cost::Cost;
pub use error::{BufferKind, ConfigError, Error};
pub use normals::Normal;
