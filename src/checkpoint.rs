//! CLI checkpoints: `demfem run --checkpoint-every T` saves the run's state every T seconds of
//! simulated time as `DIR/checkpoint-<time>.ckpt`, and `demfem run --resume FILE` carries on
//! from one. The state is the world the FMU's states carry (same serde types, same bincode
//! options, same framing as [`crate::fmi::state`]) plus the run loop's counters, so a resumed
//! run repeats the uninterrupted one bit for bit.
//!
//! File layout: `DEMFEMck` (8 bytes), [`FORMAT`] (u32 LE), the scene identity (u16 LE length +
//! UTF-8, see [`scene_identity`]), the FNV-1a 64 checksum of the payload (u64 LE), the payload.
//! A checkpoint of another scene, solver version or format version is refused, and a truncated
//! or altered one fails its checksum, each with a message naming the file. Writing is atomic:
//! a temporary file in the same folder, fsync, rename, fsync of the folder, so a crash
//! mid-write leaves the earlier checkpoints as they were.

use crate::error::{Error, Result};
use crate::fmi::state::{self, FrameError};
use crate::scene::{MeshCfg, Scene};
use crate::world::World;
use bincode::Options as _;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Magic bytes of a checkpoint file.
pub const MAGIC: &[u8; 8] = b"DEMFEMck";
/// Version of the checkpoint layout (3: particles' partial supports and the deferred bond
/// release in the energy account, as the FMU state's format 5; 2: lazy packings).
pub const FORMAT: u32 = 3;

/// What a checkpoint holds: the world and where the run loop stood.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The simulation state.
    pub world: World,
    /// Index of the next output row (row k is at k · output_interval).
    pub next_row: u64,
    /// Time of the next VTK frame (s).
    pub next_vtk: f64,
    /// VTK frames written so far: (time, file name), for `frames.pvd`.
    pub frames: Vec<(f64, String)>,
    /// Number of frame sets written (the next file index).
    pub frame_count: usize,
    /// Running largest |balance error| of the summary.
    pub worst_balance: f64,
    /// Running peak energy scale of the summary.
    pub peak_scale: f64,
}

/// The identity of a scene a checkpoint belongs to: FNV-1a 128 (formatted as the FMU's
/// instantiation token is) over the solver version, the scene's parsed content (so comments
/// and the file's location do not matter, any value does) and the bytes of the Gmsh files it
/// reads.
pub fn scene_identity(scene: &Scene) -> Result<String> {
    let mut bytes = state::options()
        .serialize(scene)
        .map_err(|e| Error::scene(&scene.path, "(top level)", e.to_string()))?;
    for b in &scene.bodies {
        if let MeshCfg::File { path, .. } = &b.mesh {
            let full = scene.resolve(path);
            bytes.extend(std::fs::read(&full).map_err(|e| Error::io(&full, e))?);
        }
    }
    Ok(crate::fmi::token::token_of_bytes(&bytes))
}

/// The file name of the checkpoint at time `t`.
pub fn file_name(t: f64) -> String {
    format!("checkpoint-{t:.6e}.ckpt")
}

/// What [`write`] serializes: a [`Checkpoint`] by reference (same serde layout), so saving
/// does not copy the world.
#[derive(Serialize)]
pub struct CheckpointRef<'a> {
    /// See [`Checkpoint::world`].
    pub world: &'a World,
    /// See [`Checkpoint::next_row`].
    pub next_row: u64,
    /// See [`Checkpoint::next_vtk`].
    pub next_vtk: f64,
    /// See [`Checkpoint::frames`].
    pub frames: &'a [(f64, String)],
    /// See [`Checkpoint::frame_count`].
    pub frame_count: usize,
    /// See [`Checkpoint::worst_balance`].
    pub worst_balance: f64,
    /// See [`Checkpoint::peak_scale`].
    pub peak_scale: f64,
}

/// Writes `ck` atomically into `dir` as [`file_name`]; returns its path.
pub fn write(dir: &Path, ck: &CheckpointRef<'_>, identity: &str) -> Result<PathBuf> {
    let bytes = state::encode(ck, MAGIC, FORMAT, identity).map_err(|e| Error::Input {
        name: "checkpoint".into(),
        message: e,
    })?;
    let path = dir.join(file_name(ck.world.time));
    let tmp = dir.join(format!(".{}.tmp", file_name(ck.world.time)));
    {
        let mut f = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        f.write_all(&bytes).map_err(|e| Error::io(&tmp, e))?;
        f.sync_all().map_err(|e| Error::io(&tmp, e))?;
    }
    std::fs::rename(&tmp, &path).map_err(|e| Error::io(&path, e))?;
    // The rename is durable once the folder's entry is.
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(path)
}

/// Reads the checkpoint `file` for the scene of identity `identity`.
pub fn read(file: &Path, identity: &str) -> Result<Checkpoint> {
    let bytes = std::fs::read(file).map_err(|e| Error::io(file, e))?;
    let refuse = |message: String| Error::Input {
        name: file.display().to_string(),
        message,
    };
    let mut ck: Checkpoint = state::decode(&bytes, MAGIC, FORMAT, identity).map_err(|e| {
        refuse(match e {
            FrameError::NotOurs => format!(
                "not a demfem checkpoint ({} bytes, no DEMFEMck header)",
                bytes.len()
            ),
            FrameError::Format(f, want) => format!(
                "checkpoint format version {f}; this demfem reads version {want} (rerun from the start)"
            ),
            FrameError::Token(t) => format!(
                "the checkpoint belongs to another scene or solver version (identity {t}; this scene and solver give {identity})"
            ),
            FrameError::Corrupt(m) => format!("truncated or corrupt checkpoint: {m}"),
        })
    })?;
    ck.world.rebuild_caches();
    Ok(ck)
}
