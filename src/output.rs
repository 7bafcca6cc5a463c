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
    compress: bool,
}

/// Whether `name` is a frame file of this writer (`fem_NNNN.vtu`, `dem_NNNN.vtu`, `frames.pvd`).
fn is_frame_file(name: &str) -> bool {
    if name == "frames.pvd" {
        return true;
    }
    let Some(stem) = name.strip_suffix(".vtu") else {
        return false;
    };
    let digits = stem
        .strip_prefix("fem_")
        .or_else(|| stem.strip_prefix("dem_"));
    digits.is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
}

impl Frames {
    /// Frames go to `dir` (raw binary, no stale-frame removal: see [`Frames::create`]).
    pub fn new(dir: &Path) -> Self {
        Frames {
            dir: dir.to_path_buf(),
            entries: vec![],
            count: 0,
            compress: false,
        }
    }

    /// Frames of a fresh run go to `dir`: the frame files a previous run left there
    /// (`fem_NNNN.vtu`, `dem_NNNN.vtu`, `frames.pvd`) are removed first, so the folder holds
    /// only this run's frames; `compress` zlib-compresses the appended arrays.
    pub fn create(dir: &Path, compress: bool) -> Result<Self> {
        let list = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
        for entry in list {
            let entry = entry.map_err(|e| Error::io(dir, e))?;
            let name = entry.file_name();
            if name.to_str().is_some_and(is_frame_file) {
                let p = entry.path();
                std::fs::remove_file(&p).map_err(|e| Error::io(&p, e))?;
            }
        }
        let mut f = Frames::new(dir);
        f.compress = compress;
        Ok(f)
    }

    /// Frames go to `dir`, after `entries` written earlier in `count` sets (a resumed run).
    pub fn resume(dir: &Path, entries: Vec<(f64, String)>, count: usize) -> Self {
        Frames {
            dir: dir.to_path_buf(),
            entries,
            count,
            compress: false,
        }
    }

    /// The same writer, zlib-compressing the arrays when `compress`.
    pub fn compressed(mut self, compress: bool) -> Self {
        self.compress = compress;
        self
    }

    /// The frames written so far (time, file name) and the number of sets.
    pub fn written(&self) -> (&[(f64, String)], usize) {
        (&self.entries, self.count)
    }

    /// Writes the frames of `world` at its current time and rewrites `frames.pvd`.
    pub fn write(&mut self, world: &World) -> Result<()> {
        let k = self.count;
        self.count += 1;
        // A part with nothing to show (no active element or particle) gets no file at this
        // frame: meshio 5.3.5 reads no VTU without cells, not even one it wrote itself.
        if world
            .fem
            .as_ref()
            .is_some_and(|f| f.elems.iter().any(|e| e.active))
        {
            let name = format!("fem_{k:04}.vtu");
            write_bytes(&self.dir.join(&name), &fem_vtu(world, self.compress))?;
            self.entries.push((world.time, name));
        }
        if world
            .dem
            .as_ref()
            .is_some_and(|d| d.active.iter().any(|&a| a))
        {
            let name = format!("dem_{k:04}.vtu");
            write_bytes(&self.dir.join(&name), &dem_vtu(world, self.compress))?;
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
        write_bytes(&self.dir.join("frames.pvd"), pvd.as_bytes())
    }
}

fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(|e| Error::io(path, e))
}

/// A VTK XML UnstructuredGrid with its arrays in one appended raw block (`header_type`
/// UInt64: each array is its byte count then its bytes, or, compressed, the zlib header
/// [1 block, n, n, compressed size] then the zlib stream; an empty array is a zero count, or
/// [0 blocks, 0, 0]).
struct Vtu {
    xml: String,
    data: Vec<u8>,
    compress: bool,
}

/// Little-endian bytes of numbers.
trait Le: Copy {
    const TYPE: &'static str;
    fn put(self, out: &mut Vec<u8>);
}
impl Le for f64 {
    const TYPE: &'static str = "Float64";
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}
impl Le for i64 {
    const TYPE: &'static str = "Int64";
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}
impl Le for i32 {
    const TYPE: &'static str = "Int32";
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}
impl Le for u8 {
    const TYPE: &'static str = "UInt8";
    fn put(self, out: &mut Vec<u8>) {
        out.push(self);
    }
}

impl Vtu {
    fn new(points: usize, cells: usize, compress: bool) -> Self {
        let mut xml = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\"");
        if compress {
            xml.push_str(" compressor=\"vtkZLibDataCompressor\"");
        }
        let _ = writeln!(
            xml,
            ">\n<UnstructuredGrid>\n<Piece NumberOfPoints=\"{points}\" NumberOfCells=\"{cells}\">"
        );
        Vtu {
            xml,
            data: Vec::new(),
            compress,
        }
    }

    fn tag(&mut self, t: &str) {
        self.xml.push_str(t);
        self.xml.push('\n');
    }

    fn array<T: Le>(&mut self, name: &str, comps: usize, values: impl Iterator<Item = T>) {
        let mut raw = Vec::new();
        for v in values {
            v.put(&mut raw);
        }
        let _ = writeln!(
            self.xml,
            "<DataArray type=\"{}\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"appended\" offset=\"{}\"/>",
            T::TYPE,
            self.data.len()
        );
        let n = raw.len() as u64;
        if self.compress {
            if n == 0 {
                for h in [0u64, 0, 0] {
                    self.data.extend_from_slice(&h.to_le_bytes());
                }
                return;
            }
            let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
            // Writing to a Vec cannot fail.
            let _ = z.write_all(&raw);
            let packed = z.finish().unwrap_or_default();
            for h in [1u64, n, n, packed.len() as u64] {
                self.data.extend_from_slice(&h.to_le_bytes());
            }
            self.data.extend_from_slice(&packed);
        } else {
            self.data.extend_from_slice(&n.to_le_bytes());
            self.data.extend_from_slice(&raw);
        }
    }

    /// The cells: connectivity (local point indices), offsets, VTK types.
    fn cells(&mut self, conn: &[i64], per_cell: usize, ty: u8) {
        let n = conn.len() / per_cell.max(1);
        self.tag("<Cells>");
        self.array("connectivity", 1, conn.iter().copied());
        self.array("offsets", 1, (1..=n).map(|i| (i * per_cell) as i64));
        self.array("types", 1, std::iter::repeat_n(ty, n));
        self.tag("</Cells>");
    }

    fn finish(mut self) -> Vec<u8> {
        self.xml
            .push_str("</Piece>\n</UnstructuredGrid>\n<AppendedData encoding=\"raw\">\n_");
        let mut out = self.xml.into_bytes();
        out.extend_from_slice(&self.data);
        out.extend_from_slice(b"\n</AppendedData>\n</VTKFile>\n");
        out
    }
}

/// Von Mises stress of a stress tensor (Pa): √(3/2 s:s), s the deviator.
pub fn von_mises(s: &nalgebra::Matrix3<f64>) -> f64 {
    let p = s.trace() / 3.0;
    let dev = s - nalgebra::Matrix3::identity() * p;
    (1.5 * dev.component_mul(&dev).sum()).sqrt()
}

/// The FEM frame: the active elements only and the nodes they use (a converted element's
/// cell and its nodes, once no active element holds them, are left out); points at their
/// reference positions with `displacement` (ParaView's Warp By Vector gives the deformed
/// shape) and `velocity`; per cell `stress`, `von_mises`, `tresca`, `tresca_ratio`, `weight`,
/// `material` and `body` (indices of the scene's [[material]] and [[body]] tables).
fn fem_vtu(world: &World, compress: bool) -> Vec<u8> {
    let f = world.fem.as_ref().expect("fem");
    let npe = f.npe();
    let active: Vec<usize> = (0..f.elems.len()).filter(|&e| f.elems[e].active).collect();
    let mut local = vec![u32::MAX; f.x0.len()];
    let mut used: Vec<usize> = Vec::new();
    for &e in &active {
        for &n in &f.elems[e].nodes[..npe] {
            let n = n as usize;
            if local[n] == u32::MAX {
                local[n] = 0;
                used.push(n);
            }
        }
    }
    used.sort_unstable();
    for (k, &n) in used.iter().enumerate() {
        local[n] = k as u32;
    }
    let mut v = Vtu::new(used.len(), active.len(), compress);
    v.tag("<Points>");
    v.array(
        "Points",
        3,
        used.iter().flat_map(|&n| [f.x0[n].x, f.x0[n].y, f.x0[n].z]),
    );
    v.tag("</Points>\n<PointData Vectors=\"displacement\">");
    v.array(
        "displacement",
        3,
        used.iter().flat_map(|&n| [f.u[n].x, f.u[n].y, f.u[n].z]),
    );
    v.array(
        "velocity",
        3,
        used.iter().flat_map(|&n| [f.v[n].x, f.v[n].y, f.v[n].z]),
    );
    v.tag("</PointData>\n<CellData>");
    v.array(
        "stress",
        9,
        active
            .iter()
            .flat_map(|&e| f.state[e].stress.iter().copied().collect::<Vec<_>>()),
    );
    v.array(
        "von_mises",
        1,
        active.iter().map(|&e| von_mises(&f.state[e].stress)),
    );
    v.array(
        "tresca",
        1,
        active
            .iter()
            .map(|&e| crate::fem::tresca(&f.state[e].stress)),
    );
    v.array(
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
    v.array("weight", 1, active.iter().map(|&e| f.elems[e].weight));
    v.array(
        "material",
        1,
        active.iter().map(|&e| f.elems[e].material as i32),
    );
    v.array("body", 1, active.iter().map(|&e| f.elems[e].body as i32));
    v.tag("</CellData>");
    let conn: Vec<i64> = active
        .iter()
        .flat_map(|&e| {
            f.elems[e].nodes[..npe]
                .iter()
                .map(|&n| local[n as usize] as i64)
        })
        .collect();
    v.cells(&conn, npe, if npe == 3 { 5 } else { 10 });
    v.finish()
}

/// The DEM frame: the active particles as vertices, at their reference positions with
/// `displacement` (Warp By Vector gives the current ones), `radius`, `velocity`, `speed`,
/// `bond_damage`, `body`, `material`, `fragment` (connected piece over intact bonds, numbered
/// from 0 in order of the piece's smallest particle index) and `slave`.
fn dem_vtu(world: &World, compress: bool) -> Vec<u8> {
    let d = world.dem.as_ref().expect("dem");
    let ids: Vec<usize> = (0..d.len()).filter(|&i| d.active[i]).collect();
    // Bond damage per particle: broken / initial bonds.
    let mut total = vec![0u32; d.len()];
    let mut broken = vec![0u32; d.len()];
    let mut uf = crate::metrics::UnionFind::new(d.len());
    for b in &d.bonds {
        let (i, j) = (b.i as usize, b.j as usize);
        for p in [i, j] {
            total[p] += 1;
            if b.broken {
                broken[p] += 1;
            }
        }
        if !b.broken && d.active[i] && d.active[j] {
            uf.union(i, j);
        }
    }
    let mut label = vec![u32::MAX; d.len()];
    let mut fragment = Vec::with_capacity(ids.len());
    let mut next = 0u32;
    for &i in &ids {
        let r = uf.find(i);
        if label[r] == u32::MAX {
            label[r] = next;
            next += 1;
        }
        fragment.push(label[r] as i32);
    }
    let mut v = Vtu::new(ids.len(), ids.len(), compress);
    v.tag("<Points>");
    v.array(
        "Points",
        3,
        ids.iter()
            .flat_map(|&i| [d.x_ref[i].x, d.x_ref[i].y, d.x_ref[i].z]),
    );
    v.tag("</Points>\n<PointData Vectors=\"displacement\">");
    v.array(
        "displacement",
        3,
        ids.iter().flat_map(|&i| {
            let u = d.x[i] - d.x_ref[i];
            [u.x, u.y, u.z]
        }),
    );
    v.array("radius", 1, ids.iter().map(|&i| d.radius[i]));
    v.array(
        "velocity",
        3,
        ids.iter().flat_map(|&i| [d.v[i].x, d.v[i].y, d.v[i].z]),
    );
    v.array("speed", 1, ids.iter().map(|&i| d.v[i].norm()));
    v.array(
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
    v.array("body", 1, ids.iter().map(|&i| d.body[i] as i32));
    v.array("material", 1, ids.iter().map(|&i| d.material[i] as i32));
    v.array("fragment", 1, fragment.into_iter());
    // 1 for particles slaved to the mesh at the bridge's edge (they follow the elements and
    // carry no mass of their own), 0 for integrated ones.
    v.array(
        "slave",
        1,
        ids.iter().map(|&i| if d.slave[i] { 1u8 } else { 0u8 }),
    );
    v.tag("</PointData>");
    let conn: Vec<i64> = (0..ids.len() as i64).collect();
    v.cells(&conn, 1, 1);
    v.finish()
}
