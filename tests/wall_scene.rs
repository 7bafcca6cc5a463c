//! Acceptance check of the wall scene (`examples/scenes/wall.toml`, Oñate et al. 2012 case 1 in
//! 2D): a bonded-DEM concrete box blown apart by a 600 MPa cavity pulse, its fragments hitting
//! an adaptive masonry wall that converts to particles where it fails. Run through
//! `demfem::run::run` as the CLI does; the run must end with part of the wall converted
//! (0 < damage.convertedFraction < 1), at least one fragment, |energy.balanceError| ≤ 0.05, no
//! NaN in series.csv and VTK frames written. The growth of the DEM region is printed.

use demfem::scene::Scene;
use std::path::Path;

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
    let out = std::env::temp_dir().join(format!("demfem_wall_scene_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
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
    let _ = std::fs::remove_dir_all(&out);
}
