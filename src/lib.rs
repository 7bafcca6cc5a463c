//! demfem: an adaptive DEM/FEM solver that predicts how structures crack and fragment under
//! blast, after Oñate, Labra, Zárate & Rojek (2012). Explicit central differences on linear
//! triangles/tetrahedra (lumped mass) and bonded discs/spheres; scenes in TOML; a CLI; an FMI
//! 3.0 Co-Simulation FMU (see DESIGN.md).

pub mod dem;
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
pub mod scene;
pub mod output;
pub mod run;
pub mod bench;
pub mod coupling;
pub mod metrics;
pub mod fmi;
pub mod package;
