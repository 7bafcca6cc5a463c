//! Gmsh MSH 4.1 files (ASCII and binary), as a 2D or a 3D mesh: any input gives a mesh or an
//! error message. The first byte picks the dimension.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&first, bytes)) = data.split_first() else {
        return;
    };
    let dim = if first & 1 == 0 { 2 } else { 3 };
    let _ = demfem::mesh::gmsh::read_msh_bytes(bytes, dim);
});
