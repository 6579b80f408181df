//! Closed-loop traverses: a simulated rover perceives with the core pipeline, folds each
//! robot-centric grid into the core's world map ([`regolith_core::global_map`]), replans
//! with the core's A* ([`regolith_core::planner`]) and drives a step, until it reaches the
//! goal, finds no path or runs out of steps. The simulator's ground truth scores it.
//!
//! * [`calibration`] histograms each layer's cost per true terrain class;
//! * [`truth`] holds the hazards (big rock, sand, slope beyond 70 deg) and the oracle's cost map;
//! * [`scenario`] draws a scene's start and goal;
//! * [`drive`] runs one traverse with a caller's perception (the CLI passes the pipeline);
//! * [`nearest_view`] keeps, per world cell, the nearest range it was seen from;
//! * [`summary`] turns scene results into `summary.json` (one run or merged shards alike);
//! * [`picture`] draws the terrain, the map and the paths.

pub mod calibration;
pub mod drive;
pub mod nearest_view;
pub mod picture;
pub mod scenario;
pub mod summary;
pub mod truth;
