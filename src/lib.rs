//! granpack: discrete element method for the packing of microsized spheres.
//!
//! Layers (docs/architecture.md), each importing only those before it: `error`;
//! `physics` holds the contact laws, composed of parts, as pure functions; `state` owns
//! the particle store, its column table and the snapshots files hold; `files` reads input
//! files as untrusted and knows the disk; `config` reads and validates scenes; `analysis`
//! measures the settled bed; `parallel` owns MPI; `engine` owns the neighbor lists and
//! the step loop; `io` writes and reads HDF5 and JSON; `runner`, `cli` and `collide` are
//! the commands.

pub mod analysis;
pub mod cli;
pub mod collide;
pub mod config;
pub mod engine;
pub mod error;
pub mod files;
pub mod io;
pub mod parallel;
pub mod physics;
pub mod runner;
pub mod state;
