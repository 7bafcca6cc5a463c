//! Output files: `series.csv` (one row per output time, first column `time`, then the columns
//! named like the FMU outputs) and VTK XML frames for ParaView (`fem_NNNN.vtu` with nodes,
//! elements, displacement and stress; `dem_NNNN.vtu` with particles, velocity and bond damage;
//! `frames.pvd` indexing them by time). Numbers are written in Rust's shortest round-trip form,
//! so a value read back is bit-equal to the one computed.

use crate::error::{Error, Result};
use crate::world::World;
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writer of `series.csv`.
pub struct Series {
    out: BufWriter<File>,
    path: PathBuf,
    columns: Vec<String>,
}

impl Series {
    /// Creates `dir/series.csv` with the header of `world`'s outputs.
    pub fn create(dir: &Path, world: &World) -> Result<Self> {
        let path = dir.join("series.csv");
        let f = File::create(&path).map_err(|e| Error::io(&path, e))?;
        let columns: Vec<String> = world.outputs().into_iter().map(|(n, _)| n).collect();
        let mut s = Series {
            out: BufWriter::new(f),
            path,
            columns,
        };
        let header = std::iter::once("time".to_string())
            .chain(s.columns.iter().cloned())
            .collect::<Vec<_>>()
            .join(",");
        writeln!(s.out, "{header}").map_err(|e| Error::io(&s.path, e))?;
        Ok(s)
    }

    /// Reopens `dir/series.csv` for a run resumed at `world`'s time: keeps the header and the
    /// rows before that time (refusing a file with other columns), then writes the row at that
    /// time. Without a file, starts one with the header. Either way the file ends up as the
    /// uninterrupted run's would be.
    pub fn resume(dir: &Path, world: &World) -> Result<Self> {
        let path = dir.join("series.csv");
        let mut kept = String::new();
        if path.exists() {
            let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
            let mut lines = text.lines();
            let want = std::iter::once("time".to_string())
                .chain(world.outputs().into_iter().map(|(n, _)| n))
                .collect::<Vec<_>>()
                .join(",");
            if lines.next() != Some(want.as_str()) {
                return Err(Error::Input {
                    name: path.display().to_string(),
                    message: "has other columns than this scene's outputs: resume into another --out folder".into(),
                });
            }
            let columns = want.split(',').count();
            for l in lines {
                // A row cut short by a crash has fewer columns: it and what follows go.
                let t: Option<f64> = l.split(',').next().and_then(|t| t.parse().ok());
                match t.filter(|_| l.split(',').count() == columns) {
                    Some(t) if t < world.time => {
                        kept.push_str(l);
                        kept.push('\n');
                    }
                    _ => break,
                }
            }
        }
        let mut s = Series::create(dir, world)?;
        s.out
            .write_all(kept.as_bytes())
            .map_err(|e| Error::io(&s.path, e))?;
        s.row(world)?;
        Ok(s)
    }

    /// Appends the row of `world` at its current time.
    pub fn row(&mut self, world: &World) -> Result<()> {
        let o = world.outputs();
        let mut line = format!("{}", world.time);
        for (name, v) in &o {
            debug_assert!(self.columns.contains(name));
            let _ = write!(line, ",{v}");
        }
        writeln!(self.out, "{line}").map_err(|e| Error::io(&self.path, e))?;
        self.out.flush().map_err(|e| Error::io(&self.path, e))
    }
}

/// Writer of VTK frames and their `.pvd` index.
pub struct Frames {
    dir: PathBuf,
    entries: Vec<(f64, String)>,
    count: usize,
}

impl Frames {
    /// Frames go to `dir`.
    pub fn new(dir: &Path) -> Self {
        Frames {
            dir: dir.to_path_buf(),
            entries: vec![],
            count: 0,
        }
    }

    /// Frames go to `dir`, after `entries` written earlier in `count` sets (a resumed run).
    pub fn resume(dir: &Path, entries: Vec<(f64, String)>, count: usize) -> Self {
        Frames {
            dir: dir.to_path_buf(),
            entries,
            count,
        }
    }

    /// The frames written so far (time, file name) and the number of sets.
    pub fn written(&self) -> (&[(f64, String)], usize) {
        (&self.entries, self.count)
    }

    /// Writes the frames of `world` at its current time and rewrites `frames.pvd`.
    pub fn write(&mut self, world: &World) -> Result<()> {
        let k = self.count;
        self.count += 1;
        if world.fem.is_some() {
            let name = format!("fem_{k:04}.vtu");
            write_file(&self.dir.join(&name), &fem_vtu(world))?;
            self.entries.push((world.time, name));
        }
        if world.dem.is_some() {
            let name = format!("dem_{k:04}.vtu");
            write_file(&self.dir.join(&name), &dem_vtu(world))?;
            self.entries.push((world.time, name));
        }
        let mut pvd = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n");
        for (t, name) in &self.entries {
            let part = if name.starts_with("fem") { 0 } else { 1 };
            let _ = writeln!(
                pvd,
                "<DataSet timestep=\"{t}\" part=\"{part}\" file=\"{name}\"/>"
            );
        }
        pvd.push_str("</Collection>\n</VTKFile>\n");
        write_file(&self.dir.join("frames.pvd"), &pvd)
    }
}

fn write_file(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| Error::io(path, e))
}

fn array(out: &mut String, name: &str, comps: usize, values: impl Iterator<Item = f64>) {
    let _ = writeln!(out, "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"ascii\">");
    for (i, v) in values.enumerate() {
        let _ = write!(out, "{v} ");
        if i % 12 == 11 {
            out.push('\n');
        }
    }
    out.push_str("\n</DataArray>\n");
}

fn fem_vtu(world: &World) -> String {
    let f = world.fem.as_ref().expect("fem");
    let npe = f.npe();
    let active: Vec<usize> = (0..f.elems.len()).filter(|&e| f.elems[e].active).collect();
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">", f.x0.len(), active.len());
    s.push_str("<Points>\n");
    array(
        &mut s,
        "Points",
        3,
        f.x0.iter().zip(&f.u).flat_map(|(x, u)| {
            let p = x + u;
            [p.x, p.y, p.z]
        }),
    );
    s.push_str("</Points>\n<PointData>\n");
    array(
        &mut s,
        "displacement",
        3,
        f.u.iter().flat_map(|u| [u.x, u.y, u.z]),
    );
    array(
        &mut s,
        "velocity",
        3,
        f.v.iter().flat_map(|u| [u.x, u.y, u.z]),
    );
    s.push_str("</PointData>\n<CellData>\n");
    array(
        &mut s,
        "stress",
        9,
        active
            .iter()
            .flat_map(|&e| f.state[e].stress.iter().copied().collect::<Vec<_>>()),
    );
    array(
        &mut s,
        "tresca",
        1,
        active
            .iter()
            .map(|&e| crate::fem::tresca(&f.state[e].stress)),
    );
    array(
        &mut s,
        "tresca_ratio",
        1,
        active.iter().map(|&e| {
            crate::fem::tresca(&f.state[e].stress)
                / world
                    .tresca_strength
                    .get(f.elems[e].material as usize)
                    .copied()
                    .unwrap_or(f64::INFINITY)
        }),
    );
    array(
        &mut s,
        "weight",
        1,
        active.iter().map(|&e| f.elems[e].weight),
    );
    s.push_str(
        "</CellData>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n",
    );
    for &e in &active {
        for k in 0..npe {
            let _ = write!(s, "{} ", f.elems[e].nodes[k]);
        }
    }
    s.push_str("\n</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
    for (i, _) in active.iter().enumerate() {
        let _ = write!(s, "{} ", (i + 1) * npe);
    }
    s.push_str("\n</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n");
    let ty = if npe == 3 { 5 } else { 10 };
    for _ in &active {
        let _ = write!(s, "{ty} ");
    }
    s.push_str("\n</DataArray>\n</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    s
}

fn dem_vtu(world: &World) -> String {
    let d = world.dem.as_ref().expect("dem");
    let ids: Vec<usize> = (0..d.len()).filter(|&i| d.active[i]).collect();
    // Bond damage per particle: broken / initial bonds.
    let mut total = vec![0u32; d.len()];
    let mut broken = vec![0u32; d.len()];
    for b in &d.bonds {
        for p in [b.i as usize, b.j as usize] {
            total[p] += 1;
            if b.broken {
                broken[p] += 1;
            }
        }
    }
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">", ids.len(), ids.len());
    s.push_str("<Points>\n");
    array(
        &mut s,
        "Points",
        3,
        ids.iter().flat_map(|&i| [d.x[i].x, d.x[i].y, d.x[i].z]),
    );
    s.push_str("</Points>\n<PointData>\n");
    array(&mut s, "radius", 1, ids.iter().map(|&i| d.radius[i]));
    array(
        &mut s,
        "velocity",
        3,
        ids.iter().flat_map(|&i| [d.v[i].x, d.v[i].y, d.v[i].z]),
    );
    array(&mut s, "speed", 1, ids.iter().map(|&i| d.v[i].norm()));
    array(
        &mut s,
        "displacement",
        3,
        ids.iter().flat_map(|&i| {
            let u = d.x[i] - d.x_ref[i];
            [u.x, u.y, u.z]
        }),
    );
    array(
        &mut s,
        "bond_damage",
        1,
        ids.iter().map(|&i| {
            if total[i] > 0 {
                broken[i] as f64 / total[i] as f64
            } else {
                0.0
            }
        }),
    );
    array(&mut s, "body", 1, ids.iter().map(|&i| d.body[i] as f64));
    // 1 for particles slaved to the mesh at the bridge's edge (they follow the elements and
    // carry no mass of their own), 0 for integrated ones.
    array(
        &mut s,
        "slave",
        1,
        ids.iter().map(|&i| if d.slave[i] { 1.0 } else { 0.0 }),
    );
    s.push_str("</PointData>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    for k in 0..ids.len() {
        let _ = write!(s, "{k} ");
    }
    s.push_str("\n</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
    for k in 0..ids.len() {
        let _ = write!(s, "{} ", k + 1);
    }
    s.push_str("\n</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n");
    for _ in 0..ids.len() {
        s.push_str("1 ");
    }
    s.push_str("\n</DataArray>\n</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    s
}
