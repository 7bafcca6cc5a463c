//! Serialized states: FMU states (`fmi3DeserializeFMUState`) and CLI checkpoints, framed (magic,
//! format, token, checksum) and, to reach the decoder past the checksum, their bincode payloads
//! raw. Any input gives a state or an error message: no panic, and no allocation beyond a
//! small multiple of the input's length (bincode's limit is the payload's length).
#![no_main]

use demfem::checkpoint::Checkpoint;
use demfem::fmi::state::{self, Snapshot};
use libfuzzer_sys::fuzz_target;

/// The token the seeds were written with (tests/fuzz_regressions.rs writes them).
pub const TOKEN: &str = "{00000000-0000-0000-0000-000000000000}";

fuzz_target!(|data: &[u8]| {
    let _ = state::deserialize(data, TOKEN);
    let _ = state::decode::<Checkpoint>(data, demfem::checkpoint::MAGIC, demfem::checkpoint::FORMAT, TOKEN);
    let _ = state::decode_payload::<Snapshot>(data);
    let _ = state::decode_payload::<Checkpoint>(data);
});
