//! The instantiation token: FNV-1a (128 bit) over the crate version and the text of the scene
//! that the archive carries in `resources/scene.toml`, formatted like a GUID. The packager
//! writes it into modelDescription.xml; `fmi3InstantiateCoSimulation` recomputes it from the
//! scene it finds and refuses a mismatch, so a modelDescription.xml never runs against another
//! scene or another build of the solver.

/// FNV-1a 128-bit offset basis.
const OFFSET: u128 = 0x6c62272e07bb014262b821756295c58d;
/// FNV-1a 128-bit prime, 2⁸⁸ + 2⁸ + 0x3b.
const PRIME: u128 = 0x0000000001000000000000000000013B;

/// FNV-1a 128-bit hash of `bytes`.
pub fn fnv1a_128(bytes: &[u8]) -> u128 {
    bytes
        .iter()
        .fold(OFFSET, |h, &b| (h ^ b as u128).wrapping_mul(PRIME))
}

/// The token of a scene text: `{xxxxxxxx-xxxx-xxxx-xxxx-xxxxxxxxxxxx}`.
pub fn token(scene_text: &str) -> String {
    token_of_bytes(scene_text.as_bytes())
}

/// The token of arbitrary bytes (the crate version is hashed in first, as for [`token`]).
pub fn token_of_bytes(content: &[u8]) -> String {
    let mut bytes = Vec::with_capacity(content.len() + 32);
    bytes.extend_from_slice(b"demfem ");
    bytes.extend_from_slice(env!("CARGO_PKG_VERSION").as_bytes());
    bytes.push(0);
    bytes.extend_from_slice(content);
    let h = format!("{:032x}", fnv1a_128(&bytes));
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &h[0..8],
        &h[8..12],
        &h[12..16],
        &h[16..20],
        &h[20..32]
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_vectors() {
        // The empty input gives the offset basis; "a" is the published FNV-1a 128 vector.
        assert_eq!(fnv1a_128(b""), OFFSET);
        assert_eq!(fnv1a_128(b"a"), 0xd228cb696f1a8caf78912b704e4a8964);
    }

    #[test]
    fn token_shape_and_sensitivity() {
        let t = token("x = 1\n");
        assert_eq!(t.len(), 38);
        assert!(t.starts_with('{') && t.ends_with('}'));
        assert_eq!(t.matches('-').count(), 4);
        assert_ne!(t, token("x = 2\n"));
        assert_eq!(t, token("x = 1\n"));
    }
}
