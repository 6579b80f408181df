//! Scene engines of the host side: the Martian terrain simulator (deterministic world generation,
//! rendering with labels, the roughness ground truth, the dataset writer and traverses) and the
//! analytic sample scene with known truth.
//!
//! * [`scene`] holds the analytic RGB-D scene (the built-in sample of `regolith run` and the input of
//!   the golden tests);
//! * [`rng`] holds the one seeded generator (SplitMix64) of the host crates and tests;
//! * [`terrain`] holds [`terrain::WorldParams`], [`terrain::World`] (heightfield, materials, rocks,
//!   craters, true slope, max-height pyramid);
//! * [`camera`] holds [`camera::SimCamera`] (mast camera with a world pose) and the camera-to-base_link
//!   transform;
//! * [`light`] holds [`light::Lighting`];
//! * [`render`] holds [`render::render`] (RGB, planar depth, semantic, true slope), the label majority
//!   downscale and the contact sheet;
//! * [`roughness`] holds the roughness ground truth (the paper's patch method) and
//!   [`roughness_footprint`] its default footprint method;
//! * [`noise`] holds procedural noise used by all of the above.

pub mod camera;
pub mod dataset;
pub mod light;
pub mod noise;
pub mod render;
pub mod rng;
pub mod roughness;
pub mod roughness_footprint;
pub mod scene;
pub mod terrain;
pub mod traverse;

pub use camera::SimCamera;
pub use light::Lighting;
pub use regolith_io::pose::{HostCamera, RigidTransform};
pub use render::{contact_sheet, downscale_labels_majority, render, RenderOptions, RenderedFrame};
pub use terrain::{Material, World, WorldParams, BIG_ROCK_HEIGHT_M};
