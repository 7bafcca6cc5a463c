//! FMU states: a [`Snapshot`] holds everything an instance needs to carry on from a point
//! (mode, parameters, inputs, the world, the cached outputs, start and stop times); an
//! [`FmuState`] is the `fmi3FMUState` the importer holds.
//!
//! Serialized form: `DEMFEMst` (8 bytes), format version (u32 LE), the instantiation token
//! (u16 LE length + UTF-8), then the snapshot in bincode 1 (fixed-width little-endian
//! integers, f64 bit patterns as they are). A state of another scene, solver version or format
//! is refused with a message rather than misread. The world's caches, which serde does not
//! store, are rebuilt after deserialization, so a restored world steps bit-equally.

use super::instance::{Mode, Value};
use crate::world::World;
use bincode::Options;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::collections::BTreeMap;

/// Magic bytes of a serialized state.
pub const MAGIC: &[u8; 8] = b"DEMFEMst";
/// Version of the serialized layout.
pub const FORMAT: u32 = 1;

/// Everything an instance needs to carry on.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Snapshot {
    /// Mode of the state machine.
    pub mode: Mode,
    /// Parameter values by value reference.
    pub params: BTreeMap<u32, Value>,
    /// Input pressures per zone (Pa).
    pub inputs: Vec<f64>,
    /// The world, once built.
    pub world: Option<World>,
    /// The cached output row.
    pub outputs: Option<Vec<f64>>,
    /// startTime of fmi3EnterInitializationMode.
    pub start_time: f64,
    /// stopTime, when defined.
    pub stop_time: Option<f64>,
}

impl Snapshot {
    /// Simulation time of the state (s).
    pub fn time(&self) -> f64 {
        self.world.as_ref().map_or(self.start_time, |w| w.time)
    }
}

/// Magic number of a live state.
const TAG: u64 = 0x6465_6d66_656d_5331;

/// An `fmi3FMUState`: a snapshot and, once asked for, its serialized bytes.
pub struct FmuState {
    tag: u64,
    /// The state.
    pub snapshot: Snapshot,
    serialized: RefCell<Option<Vec<u8>>>,
}

impl FmuState {
    /// Wraps a snapshot.
    pub fn new(snapshot: Snapshot) -> Self {
        FmuState {
            tag: TAG,
            snapshot,
            serialized: RefCell::new(None),
        }
    }

    /// Whether this looks like a live state.
    pub fn is_live(&self) -> bool {
        self.tag == TAG
    }

    /// Marks it dead (just before it is freed).
    pub fn kill(&mut self) {
        self.tag = 0;
    }

    /// Replaces the snapshot (fmi3GetFMUState on an existing state).
    pub fn replace(&mut self, snapshot: Snapshot) {
        self.snapshot = snapshot;
        *self.serialized.get_mut() = None;
    }

    /// The serialized bytes (computed once per snapshot).
    pub fn bytes(&self, token: &str) -> Result<std::cell::Ref<'_, Vec<u8>>, String> {
        if self.serialized.borrow().is_none() {
            let b = serialize(&self.snapshot, token)?;
            *self.serialized.borrow_mut() = Some(b);
        }
        Ok(std::cell::Ref::map(self.serialized.borrow(), |b| {
            b.as_ref().expect("just set")
        }))
    }
}

fn options() -> impl Options {
    bincode::DefaultOptions::new()
        .with_fixint_encoding()
        .with_little_endian()
        .reject_trailing_bytes()
}

/// Serializes `s` for the FMU with instantiation token `token`.
pub fn serialize(s: &Snapshot, token: &str) -> Result<Vec<u8>, String> {
    let payload = options()
        .serialize(s)
        .map_err(|e| format!("cannot serialize the FMU state: {e}"))?;
    let t = token.as_bytes();
    let tlen = u16::try_from(t.len()).map_err(|_| "instantiation token too long".to_string())?;
    let mut out = Vec::with_capacity(14 + t.len() + payload.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT.to_le_bytes());
    out.extend_from_slice(&tlen.to_le_bytes());
    out.extend_from_slice(t);
    out.extend_from_slice(&payload);
    Ok(out)
}

/// Reads a state serialized by [`serialize`] for the FMU with token `token`.
pub fn deserialize(bytes: &[u8], token: &str) -> Result<Snapshot, String> {
    let head = bytes.get(..14).ok_or_else(|| {
        format!(
            "{} bytes are too few for a serialized FMU state",
            bytes.len()
        )
    })?;
    if &head[..8] != MAGIC {
        return Err("these bytes are not a serialized demfem FMU state (wrong magic)".into());
    }
    let format = u32::from_le_bytes(head[8..12].try_into().expect("4 bytes"));
    if format != FORMAT {
        return Err(format!(
            "serialized FMU state of format {format}; this FMU reads format {FORMAT}"
        ));
    }
    let tlen = u16::from_le_bytes(head[12..14].try_into().expect("2 bytes")) as usize;
    let t = bytes
        .get(14..14 + tlen)
        .ok_or("truncated serialized FMU state")?;
    if t != token.as_bytes() {
        return Err(format!(
            "the serialized FMU state belongs to the FMU with token {}, not to this one ({token})",
            String::from_utf8_lossy(t)
        ));
    }
    let payload = &bytes[14 + tlen..];
    let mut s: Snapshot = options()
        .with_limit(payload.len() as u64)
        .deserialize(payload)
        .map_err(|e| format!("corrupt serialized FMU state: {e}"))?;
    if !matches!(
        s.mode,
        Mode::Instantiated | Mode::InitializationMode | Mode::StepMode | Mode::Terminated
    ) {
        return Err(format!(
            "corrupt serialized FMU state: mode {:?} cannot be saved",
            s.mode
        ));
    }
    if let Some(w) = &mut s.world {
        w.rebuild_caches();
    }
    Ok(s)
}
