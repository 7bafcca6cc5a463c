//! demfem: an adaptive DEM/FEM solver that predicts how structures crack and fragment under
//! blast, after Oñate, Labra, Zárate & Rojek (2012). Explicit central differences on linear
//! triangles/tetrahedra (lumped mass) and bonded discs/spheres; scenes in TOML; a CLI; an FMI
//! 3.0 Co-Simulation FMU (see DESIGN.md).

// Numerical kernels index several parallel arrays (positions, velocities, masses) with one
// loop variable; iterator chains over zipped slices would hide that, so this lint is off.
#![allow(clippy::needless_range_loop)]
// `unsafe` lives only in the FMI layer (DESIGN.md).
#![deny(unsafe_code)]

pub mod dem;
pub mod energy_guard;
pub mod error;
pub mod fem;
pub mod load;
pub mod mesh;
pub mod par;
pub mod stepper;
pub mod world;

pub use error::{Error, Result};
pub use stepper::Stepper;
pub use world::World;
pub mod bench;
pub mod checkpoint;
pub mod contact;
pub mod coupling;
#[allow(unsafe_code)]
pub mod fmi;
pub mod metrics;
pub mod output;
pub mod package;
pub mod run;
pub mod scene;
pub mod spectral;
