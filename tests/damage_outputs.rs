//! Issue 19.3: the spatial damage outputs of a load zone (`load.<zone>.damageDepth`,
//! `damagedVolume`, `breach`, src/metrics/damage.rs) on the slab of examples/scenes/slab.toml
//! (1.2 m × 0.12 m, 30 × 3 cells of 0.04 m, two triangles each: 180 elements of 0.0008 m³ at
//! unit thickness; zone `top` is its upper face). Elements are converted by hand (marked
//! inactive, as a conversion leaves them), so each case has an exact answer from the mesh
//! geometry; tolerances are round-off of coordinates of size 1 (1e-12).

use demfem::metrics::damage::zone_damage;
use demfem::scene::{build, Scene};
use demfem::world::World;
use std::path::Path;

fn slab() -> World {
    let scene = Scene::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/scenes/slab.toml"
    )))
    .unwrap();
    build::build(&scene).unwrap().0
}

/// Marks inactive every element whose reference centroid satisfies `pick`; returns how many.
fn convert(w: &mut World, pick: impl Fn(f64, f64) -> bool) -> usize {
    let f = w.fem.as_mut().unwrap();
    let mut n = 0;
    for e in &mut f.elems {
        let c = e.nodes[..3]
            .iter()
            .map(|&i| f.x0[i as usize])
            .sum::<nalgebra::Vector3<f64>>()
            / 3.0;
        if pick(c.x, c.y) {
            e.active = false;
            n += 1;
        }
    }
    n
}

const ELEMENT: f64 = 0.04 * 0.04 / 2.0;

#[test]
fn an_intact_slab_has_no_damage() {
    let d = zone_damage(&slab());
    assert_eq!(d.len(), 1);
    assert_eq!((d[0].depth, d[0].volume, d[0].breach), (0.0, 0.0, false));
}

#[test]
fn a_crater_of_the_top_row_is_one_cell_deep_and_no_breach() {
    let mut w = slab();
    let n = convert(&mut w, |x, y| (0.52..0.68).contains(&x) && y > 0.08);
    assert_eq!(n, 8);
    let d = zone_damage(&w)[0];
    assert!((d.depth - 0.04).abs() < 1e-12, "{d:?}");
    assert!((d.volume - n as f64 * ELEMENT).abs() < 1e-12, "{d:?}");
    assert!(!d.breach);
    // Two rows: twice as deep, still no breach.
    convert(&mut w, |x, y| (0.52..0.68).contains(&x) && y > 0.04);
    let d2 = zone_damage(&w)[0];
    assert!((d2.depth - 0.08).abs() < 1e-12 && !d2.breach, "{d2:?}");
}

#[test]
fn damage_through_the_thickness_is_a_breach() {
    let mut w = slab();
    let n = convert(&mut w, |x, _| (0.56..0.64).contains(&x));
    assert_eq!(n, 12);
    let d = zone_damage(&w)[0];
    assert!((d.depth - 0.12).abs() < 1e-12, "{d:?}");
    assert!((d.volume - 12.0 * ELEMENT).abs() < 1e-12);
    assert!(d.breach);
}

#[test]
fn a_spall_of_the_back_face_alone_has_volume_but_no_depth() {
    // What the slab's 0.5 kg and 2 kg charges convert: bottom elements at the supports.
    let mut w = slab();
    let n = convert(&mut w, |x, y| !(0.08..=1.12).contains(&x) && y < 0.04);
    assert_eq!(n, 8);
    let d = zone_damage(&w)[0];
    assert_eq!(d.depth, 0.0);
    assert!(!d.breach);
    assert!((d.volume - 8.0 * ELEMENT).abs() < 1e-12, "{d:?}");
}

#[test]
fn the_row_and_the_column_names_carry_them() {
    let mut w = slab();
    convert(&mut w, |x, _| (0.56..0.64).contains(&x));
    let o = w.outputs();
    let get = |n: &str| o.iter().find(|(k, _)| k == n).map(|(_, v)| *v).unwrap();
    assert!((get("load.top.damageDepth") - 0.12).abs() < 1e-12);
    assert!((get("load.top.damagedVolume") - 12.0 * ELEMENT).abs() < 1e-12);
    assert_eq!(get("load.top.breach"), 1.0);
}
