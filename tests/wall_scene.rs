//! Oracles: FEM-EN-2 (5 % hard limit with conversions), acceptance of the wall case.
//!
//! Acceptance check of the wall scene (`examples/scenes/wall.toml`, Oñate et al. 2012 case 1 in
//! 2D): a bonded-DEM concrete box blown apart by a 600 MPa cavity pulse, its fragments hitting
//! an adaptive masonry wall that converts to particles where it fails. Run through
//! `demfem::run::run` as the CLI does; the run must end with part of the wall converted
//! (0 < damage.convertedFraction < 1), at least one fragment, |energy.balanceError| ≤ 0.05, no
//! NaN in series.csv and VTK frames written. The growth of the DEM region is printed.

use demfem::scene::Scene;
use std::path::Path;
#[path = "common/scratch.rs"]
mod scratch;
use scratch::Scratch;
#[path = "common/oracle.rs"]
mod oracle;

fn column(header: &[&str], name: &str) -> usize {
    header
        .iter()
        .position(|h| *h == name)
        .unwrap_or_else(|| panic!("series.csv has no column {name}"))
}

#[test]
fn wall_scene_acceptance() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes/wall.toml");
    let scene = Scene::load(&path).expect("wall.toml loads");
    let dir = Scratch::new("wall-scene");
    let out = dir.join("out");
    let summary = demfem::run::run(&scene, &out, |_, _| {}).expect("wall scene runs");
    println!("{summary}");
    assert!(
        summary.stopped.is_none(),
        "run stopped: {:?}",
        summary.stopped
    );

    let text = std::fs::read_to_string(out.join("series.csv")).expect("series.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse::<f64>().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    assert!(rows.len() > 100, "{} rows", rows.len());
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), header.len(), "row {k} has {} fields", r.len());
        if let Some(c) = r.iter().position(|v| !v.is_finite()) {
            panic!("row {k}: {} is not finite", header[c]);
        }
    }
    let (t, conv, frag) = (
        column(&header, "time"),
        column(&header, "damage.convertedFraction"),
        column(&header, "fragments.count"),
    );
    let (bal, parts, elems) = (
        column(&header, "energy.balanceError"),
        column(&header, "solver.particles"),
        column(&header, "solver.elements"),
    );
    let last = rows.last().unwrap();
    let worst_bal = rows.iter().map(|r| r[bal].abs()).fold(0.0, f64::max);
    let first = rows.iter().find(|r| r[conv] > 0.0).map(|r| r[t]);
    match first {
        Some(t0) => println!("first conversion: convertedFraction > 0 from t = {t0:.4e} s"),
        None => println!("no conversion"),
    }

    // VTK frames: one pair per vtk_interval, indexed by frames.pvd.
    let pvd = std::fs::read_to_string(out.join("frames.pvd")).expect("frames.pvd");
    let mut frame_times: Vec<f64> = Vec::new();
    for part in pvd.split("timestep=\"").skip(1) {
        let tt: f64 = part.split('"').next().unwrap().parse().unwrap();
        let file = part
            .split("file=\"")
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap();
        let meta = std::fs::metadata(out.join(file)).expect("frame file exists");
        assert!(meta.len() > 0, "{file} is empty");
        if frame_times.last() != Some(&tt) {
            frame_times.push(tt);
        }
    }
    println!("time (s)     convertedFraction  particles  elements  fragments  balanceError");
    for &ft in &frame_times {
        let r = rows
            .iter()
            .min_by(|a, b| (a[t] - ft).abs().total_cmp(&(b[t] - ft).abs()))
            .unwrap();
        println!(
            "{:.4e}   {:.5}            {:>8}   {:>7}   {:>6}     {:+.3e}",
            r[t], r[conv], r[parts], r[elems], r[frag], r[bal]
        );
    }
    println!(
        "end: convertedFraction {:.5}, fragments {}, balanceError {:+.3e} (worst over the rows {:.3e}), {} VTK frame times",
        last[conv],
        last[frag],
        last[bal],
        worst_bal,
        frame_times.len()
    );
    let expected_frames =
        (scene.scene.end_time / scene.scene.vtk_interval.unwrap()).round() as usize + 1;
    assert!(
        frame_times.len() >= expected_frames - 1,
        "{} frame times, expected {expected_frames}",
        frame_times.len()
    );
    assert!(
        last[conv] > 0.0 && last[conv] < 1.0,
        "convertedFraction {}",
        last[conv]
    );
    assert!(last[frag] >= 1.0, "fragments.count {}", last[frag]);
    assert!(last[bal].abs() <= 0.05, "balanceError {}", last[bal]);
}

/// §5.4 momentum bookkeeping of the wall case: the momentum delivered to the wall equals the
/// fragments' momentum change (CPL-IMP-type bookkeeping, 1 %). With the wall's base support
/// removed (supports are the only external force besides the cavity pressure, whose net
/// impulse on the closed cavity is computed from the zone's force per pascal), over the whole
/// 4 ms: p_wall(t) + (p_box(t) − p_box(0)) = I_zone, asserted to 1 % of |p_wall| at the end
/// and at every 0.25 ms after the first impact. The wall's momentum counts its nodes and its
/// integrated particles (converted regions); slaved particles carry no mass of their own.
#[test]
#[ignore = "the 4 ms wall case (≈ the acceptance run); make validate"]
fn wall_momentum_equals_the_fragments_momentum_change() {
    use nalgebra::Vector3;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes/wall.toml");
    let mut scene = Scene::load(&path).expect("wall.toml loads");
    scene.supports.clear();
    let (mut w, _) = demfem::scene::build::build(&scene).expect("builds");
    demfem::step::prime(&mut w);
    let box_id = scene.bodies.iter().position(|b| b.name == "box").unwrap() as u32;
    let parts = |w: &demfem::world::World| {
        let (mut pb, mut pw) = (Vector3::zeros(), Vector3::zeros());
        if let Some(f) = &w.fem {
            for (m, v) in f.mass.iter().zip(&f.v) {
                pw += *m * v;
            }
        }
        if let Some(d) = &w.dem {
            for i in 0..d.len() {
                if d.active[i] && !d.slave[i] {
                    if d.body[i] == box_id {
                        pb += d.mass[i] * d.v[i];
                    } else {
                        pw += d.mass[i] * d.v[i];
                    }
                }
            }
        }
        (pb, pw)
    };
    let z = &w.zones[0];
    let f1: Vector3<f64> = -(z.faces.iter().map(|f| f.1).sum::<Vector3<f64>>()
        + z.particles.iter().map(|p| p.1).sum::<Vector3<f64>>());
    let impulse = f1 * 0.5 * 600e6 * 2e-5;
    let (pb0, _) = parts(&w);
    let mut st = demfem::step::Stepper::new();
    let mut worst: f64 = 0.0;
    let mut k = 0;
    while w.time < 4e-3 - 1e-12 {
        st.advance(&mut w, 2.5e-4).expect("wall case runs");
        k += 1;
        let (pb, pw) = parts(&w);
        let defect = (pw + (pb - pb0) - impulse).norm();
        println!(
            "t = {:.2e} s: |p_wall| {:.4e} N·s/m, |Δp_box| {:.4e}, defect {defect:.3e}",
            w.time,
            pw.norm(),
            (pb - pb0).norm()
        );
        if k >= 10 {
            // after 2.5 ms: the fragments have reached the wall.
            assert!(pw.norm() > 0.0, "nothing reached the wall");
            worst = worst.max(defect / pw.norm());
        }
    }
    oracle::report(
        "WALL-MOMENTUM",
        "wall_momentum_equals_the_fragments_momentum_change",
        "1e-2",
        format!("{worst:.2e}"),
    );
    assert!(
        worst <= 0.01,
        "momentum bookkeeping off by {worst:.3e} of the wall's momentum"
    );
}
