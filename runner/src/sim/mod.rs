//! Martian terrain simulator: deterministic world generation, rendering with labels and the
//! roughness ground truth (issue: simulator and synthetic training set).
//!
//! * [`terrain`]: [`terrain::WorldParams`], [`terrain::World`] (heightfield, materials, rocks,
//!   craters, true slope, max-height pyramid);
//! * [`camera`]: [`camera::SimCamera`] (mast camera with a world pose) and the camera-to-base_link
//!   transform;
//! * [`light`]: the sun and sky, [`light::Lighting`];
//! * [`render`]: [`render::render`] (RGB, planar depth, semantic, true slope), the label majority
//!   downscale and the contact sheet;
//! * [`noise`]: seeded RNG and noise used by all of the above.

pub mod camera;
pub mod dataset;
pub mod light;
pub mod noise;
pub mod render;
pub mod roughness;
pub mod terrain;
pub mod traverse;

pub use camera::{RigidTransform, SimCamera};
pub use light::Lighting;
pub use render::{contact_sheet, downscale_labels_majority, render, RenderOptions, RenderedFrame};
pub use terrain::{Material, World, WorldParams, BIG_ROCK_HEIGHT_M};
