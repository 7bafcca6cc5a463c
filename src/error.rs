//! The crate's one error type. Every message names what is wrong and where (file, key, entity,
//! time), because it ends up in front of a user: on the terminal or in an FMI importer's log.

use std::path::PathBuf;

/// Everything that can go wrong in demfem.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A scene file that cannot be read, parsed or validated.
    #[error("{file}: {key}: {message}")]
    Scene {
        /// The scene (or mesh) file.
        file: PathBuf,
        /// The key path, for example `body[2].mesh.cells`.
        key: String,
        /// What was expected.
        message: String,
    },
    /// A mesh file (Gmsh) that cannot be read.
    #[error("{file}: {message}")]
    Mesh {
        /// The mesh file.
        file: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// The run stopped because the state went bad (non-finite values, energy created).
    #[error("unstable at t = {time:.6e} s: {entity}: {quantity}")]
    Unstable {
        /// Simulation time (s).
        time: f64,
        /// The entity (node, particle, element) or `energy`.
        entity: String,
        /// What was found.
        quantity: String,
    },
    /// A bad value given at run time (an input pressure, a parameter).
    #[error("{name}: {message}")]
    Input {
        /// The variable or argument.
        name: String,
        /// What is wrong.
        message: String,
    },
    /// Input/output failure.
    #[error("{path}: {source}")]
    Io {
        /// The path read or written.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// Result with the crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// A scene error at `key` of `file`.
    pub fn scene(
        file: impl Into<PathBuf>,
        key: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Error::Scene {
            file: file.into(),
            key: key.into(),
            message: message.into(),
        }
    }

    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}
