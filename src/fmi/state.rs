//! FMU states: a [`Snapshot`] holds everything an instance needs to carry on from a point
//! (mode, parameters, inputs, the world or a load FMU's time, start and stop times); an
//! [`FmuState`] is the `fmi3FMUState` the importer holds.
//!
//! Serialized form: `DEMFEMst` (8 bytes), format version (u32 LE), the instantiation token
//! (u16 LE length + UTF-8), an FNV-1a 64 checksum of the payload (u64 LE), then the snapshot
//! in bincode 1 (fixed-width little-endian integers, f64 bit patterns as they are). A state of
//! another scene, solver version or format is refused with a message rather than misread, and
//! truncated or altered bytes fail the checksum before they are decoded (the decoder trusts
//! the indices inside a world; the checksum is what keeps corrupt ones out). CLI checkpoints
//! ([`crate::checkpoint`]) use the same framing. The world's caches, which serde does not
//! store, are rebuilt after deserialization, so a restored world steps bit-equally.

use super::mode::Mode;
use crate::world::World;
use bincode::Options;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::collections::BTreeMap;

/// Magic bytes of a serialized state.
pub const MAGIC: &[u8; 8] = b"DEMFEMst";
/// Version of the serialized layout.
/// 2: payload checksum added. 3: no cached output row (outputs are computed when read); a
/// load FMU's time instead of an empty world. 4: lazy packings (the coupling holds the lattice
/// of its adaptive bodies; particles are created as elements convert). 5: particles' partial
/// supports (`Dem::fixed_dof`) and the energy account's deferred bond release
/// (`Energy::bonds_pending`).
pub const FORMAT: u32 = 5;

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
    /// The time of a load FMU, once initialized (its only state; outputs are recomputed).
    pub load_time: Option<f64>,
    /// startTime of fmi3EnterInitializationMode.
    pub start_time: f64,
    /// stopTime, when defined.
    pub stop_time: Option<f64>,
}

impl Snapshot {
    /// Simulation time of the state (s).
    pub fn time(&self) -> f64 {
        self.world
            .as_ref()
            .map(|w| w.time)
            .or(self.load_time)
            .unwrap_or(self.start_time)
    }
}

/// A parameter value.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Value {
    /// Float64 parameter.
    F64(f64),
    /// UInt64 parameter.
    U64(u64),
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

/// The bincode options of every serialized demfem state (FMU states and CLI checkpoints):
/// fixed-width little-endian integers, f64 bit patterns as they are, no trailing bytes.
pub fn options() -> impl Options {
    bincode::DefaultOptions::new()
        .with_fixint_encoding()
        .with_little_endian()
        .reject_trailing_bytes()
}

/// Bytes before the token: magic (8), format (u32), token length (u16).
const HEAD: usize = 14;

/// FNV-1a 64-bit hash, the payload checksum of a framed state.
pub fn fnv1a_64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325_u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Frames `value`: `magic`, `format` (u32 LE), `token` (u16 LE length + UTF-8), the FNV-1a 64
/// checksum of the payload (u64 LE), then the payload in bincode ([`options`]).
pub fn encode<T: Serialize>(
    value: &T,
    magic: &[u8; 8],
    format: u32,
    token: &str,
) -> Result<Vec<u8>, String> {
    let payload = options()
        .serialize(value)
        .map_err(|e| format!("cannot serialize the state: {e}"))?;
    let t = token.as_bytes();
    let tlen = u16::try_from(t.len()).map_err(|_| "instantiation token too long".to_string())?;
    let mut out = Vec::with_capacity(HEAD + t.len() + 8 + payload.len());
    out.extend_from_slice(magic);
    out.extend_from_slice(&format.to_le_bytes());
    out.extend_from_slice(&tlen.to_le_bytes());
    out.extend_from_slice(t);
    out.extend_from_slice(&fnv1a_64(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    Ok(out)
}

/// Why framed bytes were refused.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FrameError {
    /// Not this kind of file (too short or wrong magic).
    NotOurs,
    /// Another format version: (found, expected).
    Format(u32, u32),
    /// Another scene or solver build: the token found.
    Token(String),
    /// Truncated, checksum mismatch, or undecodable payload.
    Corrupt(String),
}

/// Reads bytes framed by [`encode`]: checks magic, format, token and checksum before the
/// payload is decoded, so corrupt bytes never reach the decoder. The decoder's allocations
/// are bounded by the payload's length ([`decode_payload`]).
pub fn decode<T: serde::de::DeserializeOwned>(
    bytes: &[u8],
    magic: &[u8; 8],
    format: u32,
    token: &str,
) -> Result<T, FrameError> {
    let Some(head) = bytes.get(..HEAD) else {
        return Err(FrameError::NotOurs);
    };
    if &head[..8] != magic {
        return Err(FrameError::NotOurs);
    }
    let found = u32::from_le_bytes(head[8..12].try_into().expect("4 bytes"));
    if found != format {
        return Err(FrameError::Format(found, format));
    }
    let tlen = u16::from_le_bytes(head[12..14].try_into().expect("2 bytes")) as usize;
    let t = bytes
        .get(HEAD..HEAD + tlen)
        .ok_or_else(|| FrameError::Corrupt(format!("truncated at {} bytes", bytes.len())))?;
    if t != token.as_bytes() {
        return Err(FrameError::Token(String::from_utf8_lossy(t).into_owned()));
    }
    let sum = bytes
        .get(HEAD + tlen..HEAD + tlen + 8)
        .ok_or_else(|| FrameError::Corrupt(format!("truncated at {} bytes", bytes.len())))?;
    let sum = u64::from_le_bytes(sum.try_into().expect("8 bytes"));
    let payload = &bytes[HEAD + tlen + 8..];
    if fnv1a_64(payload) != sum {
        return Err(FrameError::Corrupt(format!(
            "checksum mismatch over {} payload bytes (truncated or altered)",
            payload.len()
        )));
    }
    decode_payload(payload).map_err(FrameError::Corrupt)
}

/// Decodes a bincode payload. The limit is the payload's own length: bincode refuses any
/// length prefix that asks for more bytes than remain, so no input makes it allocate more than
/// a small multiple of its size (the fuzz target `state` runs this on arbitrary bytes).
pub fn decode_payload<T: serde::de::DeserializeOwned>(payload: &[u8]) -> Result<T, String> {
    options()
        .with_limit(payload.len() as u64)
        .deserialize(payload)
        .map_err(|e| e.to_string())
}

/// Serializes `s` for the FMU with instantiation token `token`.
pub fn serialize(s: &Snapshot, token: &str) -> Result<Vec<u8>, String> {
    encode(s, MAGIC, FORMAT, token).map_err(|e| format!("cannot serialize the FMU state: {e}"))
}

/// Reads a state serialized by [`serialize`] for the FMU with token `token`.
pub fn deserialize(bytes: &[u8], token: &str) -> Result<Snapshot, String> {
    let mut s: Snapshot = decode(bytes, MAGIC, FORMAT, token).map_err(|e| match e {
        FrameError::NotOurs if bytes.len() < HEAD => format!(
            "{} bytes are too few for a serialized FMU state",
            bytes.len()
        ),
        FrameError::NotOurs => {
            "these bytes are not a serialized demfem FMU state (wrong magic)".into()
        }
        FrameError::Format(f, want) => {
            format!("serialized FMU state of format {f}; this FMU reads format {want}")
        }
        FrameError::Token(t) => format!(
            "the serialized FMU state belongs to the FMU with token {t}, not to this one ({token})"
        ),
        FrameError::Corrupt(m) => format!("corrupt serialized FMU state: {m}"),
    })?;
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
