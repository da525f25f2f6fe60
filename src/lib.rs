//! granpack: discrete element method for the packing of microsized spheres.
//!
//! Layers (README.md, "Layout"): `config` reads and validates scenes, `physics` holds the
//! contact laws as pure functions, `engine` owns the particles, neighbor lists and the
//! step loop, `parallel` owns MPI, `analysis` measures the settled bed, `io` writes
//! HDF5 and JSON, `cli` is the command line, `collide` is the two-body impact probe.

pub mod analysis;
pub mod cli;
pub mod collide;
pub mod config;
pub mod engine;
pub mod error;
pub mod io;
pub mod parallel;
pub mod physics;
pub mod runner;
pub mod state;
