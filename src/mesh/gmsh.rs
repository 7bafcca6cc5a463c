//! Reading Gmsh meshes: MSH file format 4.1, ASCII or binary, parsed with the `mshio` crate.
//!
//! A 2D mesh is made of the file's 3-node triangles (Gmsh element type 2), a 3D mesh of its
//! 4-node tetrahedra (type 4). Physical groups become named groups: those of dimension
//! `dim − 1` (physical curves of 2-node lines in 2D, physical surfaces of 3-node triangles in
//! 3D) become `face_groups`, those of dimension `dim` become `cell_groups`. A group takes its
//! name from the `$PhysicalNames` section, or is called `"physical <tag>"` when unnamed.
//! Elements of lower dimensions that belong to no physical group are ignored, as are points.
//!
//! Only the nodes used by cells are kept, renumbered from 0 in their order of appearance in
//! the `$Nodes` section. The cells keep the node order of the file (whether they are well
//! oriented is checked elsewhere); in 2D the z coordinate is set to 0.
//!
//! Every problem (unreadable file, syntax error, unsupported element, missing node, …) is
//! reported as [`Error::Mesh`] naming the file and what is wrong; no input makes it panic.

use super::{Mesh, NONE};
use crate::error::{Error, Result};
use nalgebra::Vector3;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// Gmsh element type of 2-node lines.
const LINE: i32 = 1;
/// Gmsh element type of 3-node triangles.
const TRIANGLE: i32 = 2;
/// Gmsh element type of 4-node tetrahedra.
const TETRAHEDRON: i32 = 4;

/// Reads the Gmsh MSH 4.1 file (ASCII or binary) at `path` as a mesh of dimension `dim`
/// (2: triangles, 3: tetrahedra); coordinates are taken as they are (m).
///
/// # Errors
/// [`Error::Mesh`] (message naming the file) if `dim` is neither 2 nor 3, the file cannot be
/// read or is not valid MSH 4.1, it holds elements of dimension `dim` other than triangles
/// (2D) / tetrahedra (3D) or elements of a higher dimension, it has no such cells, an element
/// refers to a node missing from `$Nodes`, or a face of a face group is not a face of a cell.
pub fn read_msh(path: &Path, dim: usize) -> Result<Mesh> {
    let fail = |message: String| Error::Mesh {
        file: path.to_path_buf(),
        message,
    };
    if dim != 2 && dim != 3 {
        return Err(fail(format!(
            "cannot read a mesh of dimension {dim}: only 2 and 3 are supported"
        )));
    }
    // Only regular files: a device or a FIFO (`/dev/zero`) would be read without end.
    let meta = std::fs::metadata(path).map_err(|e| fail(format!("cannot read the file: {e}")))?;
    if !meta.is_file() {
        return Err(fail("not a regular file".into()));
    }
    let bytes = std::fs::read(path).map_err(|e| fail(format!("cannot read the file: {e}")))?;
    convert(&bytes, dim).map_err(fail)
}

/// [`read_msh`] on bytes already read (the `gmsh` fuzz target's entry): the mesh, or what is
/// wrong with it.
pub fn read_msh_bytes(bytes: &[u8], dim: usize) -> std::result::Result<Mesh, String> {
    if dim != 2 && dim != 3 {
        return Err(format!(
            "cannot read a mesh of dimension {dim}: only 2 and 3 are supported"
        ));
    }
    convert(bytes, dim)
}

/// Parses `bytes` with `mshio`, turning its errors and any panic into a message.
fn parse(bytes: &[u8]) -> std::result::Result<mshio::MshFile<u64, i32, f64>, String> {
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        mshio::parse_msh_bytes(bytes).map_err(|e| {
            // The backtrace runs from the innermost failure outward; print it outermost first.
            let mut what: Vec<String> = e
                .filter_msh_errors()
                .map(|(_, kind)| kind.to_string())
                .collect();
            what.reverse();
            what.dedup();
            let place = e
                .backtrace
                .first()
                .map(|(rest, _)| {
                    let offset = bytes.len().saturating_sub(rest.len());
                    let line = bytes[..offset].iter().filter(|&&b| b == b'\n').count() + 1;
                    let end = if rest.is_empty() {
                        ", where the file ends early"
                    } else {
                        ""
                    };
                    format!(" (at byte {offset}, line {line}{end})")
                })
                .unwrap_or_default();
            if what.is_empty() {
                what.push("syntax error".into());
            }
            format!("not a valid MSH 4.1 file: {}{place}", what.join(": "))
        })
    }));
    match outcome {
        Ok(result) => result,
        Err(panic) => {
            let why = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown reason".into());
            Err(format!(
                "not a valid MSH 4.1 file: the MSH parser failed ({why})"
            ))
        }
    }
}

/// Checks the line after `$MeshFormat` (`4.1 <file type> <data size>`) before `mshio` reads
/// it: `mshio` 0.4 unwraps the two integers (a number beyond i32 panics) and has no binary
/// reader for other data sizes (it panics too). Found by the `gmsh` fuzz target.
fn check_format_line(bytes: &[u8]) -> std::result::Result<(), String> {
    let start = bytes.trim_ascii_start();
    let rest = &start[b"$MeshFormat".len()..];
    let line = rest
        .trim_ascii_start()
        .split(|&b| b == b'\n')
        .next()
        .unwrap_or_default();
    let words: Vec<&[u8]> = line
        .split(|b| b.is_ascii_whitespace())
        .filter(|w| !w.is_empty())
        .collect();
    let bad = |what: &str| {
        Err(format!(
            "not a valid MSH 4.1 file: the $MeshFormat line \"{}\" {what}",
            String::from_utf8_lossy(&line[..line.len().min(80)]).trim_end()
        ))
    };
    match words.as_slice() {
        [_, ft, ds] => {
            if !matches!(*ft, b"0" | b"1") {
                return bad("has a file type other than 0 (ASCII) or 1 (binary)");
            }
            if !matches!(*ds, b"4" | b"8") {
                return bad("has a data size other than 4 or 8 bytes");
            }
            Ok(())
        }
        _ => bad("is not `version file-type data-size`"),
    }
}

/// Element types and words of a mesh of one dimension.
struct Kinds {
    dim: usize,
    cell_type: i32,
    cell_word: &'static str,
    cells_word: &'static str,
    face_type: i32,
    face_word: &'static str,
}

impl Kinds {
    fn of(dim: usize) -> Self {
        if dim == 2 {
            Kinds {
                dim,
                cell_type: TRIANGLE,
                cell_word: "triangle",
                cells_word: "triangles",
                face_type: LINE,
                face_word: "segment",
            }
        } else {
            Kinds {
                dim,
                cell_type: TETRAHEDRON,
                cell_word: "tetrahedron",
                cells_word: "tetrahedra",
                face_type: TRIANGLE,
                face_word: "triangle",
            }
        }
    }
}

/// An element as the file gives it: its tag and its node tags.
type Element = (u64, Vec<u64>);

/// What [`collect_elements`] finds: the cells, the cell groups (indices into the cells), the
/// faces of the face groups.
struct Elements {
    cells: Vec<Element>,
    cell_groups: BTreeMap<String, Vec<usize>>,
    face_groups: BTreeMap<String, Vec<Element>>,
}

/// What [`keep_used_nodes`] keeps: coordinates, Gmsh tags, and the new index of every file
/// node (NONE for those left out).
struct Kept {
    nodes: Vec<Vector3<f64>>,
    tags: Vec<u64>,
    new_index: Vec<usize>,
}

/// The physical groups of the file that make a mesh of dimension `dim`: the physical tags of
/// the entities of dimensions `dim − 1` and `dim`, and the group names.
struct Physical {
    tags: HashMap<(i32, i32), Vec<i32>>,
    names: BTreeMap<(i32, i32), String>,
}

impl Physical {
    fn of(
        msh: &mshio::MshFile<u64, i32, f64>,
        names: BTreeMap<(i32, i32), String>,
        dim: i32,
    ) -> Self {
        let mut tags: HashMap<(i32, i32), Vec<i32>> = HashMap::new();
        if let Some(entities) = &msh.data.entities {
            let curves = entities.curves.iter().map(|e| (1, e.tag, &e.physical_tags));
            let surfaces = entities
                .surfaces
                .iter()
                .map(|e| (2, e.tag, &e.physical_tags));
            let volumes = entities
                .volumes
                .iter()
                .map(|e| (3, e.tag, &e.physical_tags));
            for (d, tag, list) in curves.chain(surfaces).chain(volumes) {
                if (d == dim || d == dim - 1) && !list.is_empty() {
                    let entry = tags.entry((d, tag)).or_default();
                    entry.extend(list);
                    entry.sort_unstable();
                    entry.dedup();
                }
            }
        }
        Physical { tags, names }
    }

    fn name(&self, d: i32, tag: i32) -> String {
        self.names
            .get(&(d, tag))
            .cloned()
            .unwrap_or_else(|| format!("physical {tag}"))
    }

    /// Every group of dimension `d` (named or used by an entity), empty.
    fn groups<T>(&self, d: i32) -> BTreeMap<String, Vec<T>> {
        let mut out = BTreeMap::new();
        for &(dd, tag) in self.names.keys().filter(|(dd, _)| *dd == d) {
            out.entry(self.name(dd, tag)).or_insert_with(Vec::new);
        }
        for (&(dd, _), tags) in self.tags.iter().filter(|((dd, _), _)| *dd == d) {
            for &tag in tags {
                out.entry(self.name(dd, tag)).or_insert_with(Vec::new);
            }
        }
        out
    }
}

/// The cells (by node tag) of the file, the cell groups (indices into the cells) and the
/// faces (by node tag) of the face groups, by element block.
fn collect_elements(
    msh: &mshio::MshFile<u64, i32, f64>,
    physical: &Physical,
    k: &Kinds,
) -> std::result::Result<Elements, String> {
    let dim_i = k.dim as i32;
    let dim = k.dim;
    let mut cells: Vec<Element> = Vec::new();
    let mut cell_groups = physical.groups(dim_i);
    let mut face_groups = physical.groups(dim_i - 1);
    let Some(elements) = &msh.data.elements else {
        return Ok(Elements {
            cells,
            cell_groups,
            face_groups,
        });
    };
    for block in &elements.element_blocks {
        let d = block.entity_dim;
        let ty = block.element_type as i32;
        let described = || format!("{:?} (Gmsh element type {ty})", block.element_type);
        let first_tag = || block.elements.first().map_or(0, |e| e.element_tag);
        if d > dim_i {
            return Err(format!(
                "the file has {d}-dimensional elements ({}, entity {}, from Gmsh element {}) \
                 but a {dim}D mesh was asked for",
                described(),
                block.entity_tag,
                first_tag()
            ));
        }
        if d == dim_i {
            if ty != k.cell_type {
                return Err(format!(
                    "unsupported {d}-dimensional element type {} in entity {} (Gmsh element \
                     {}): only {} (type {}) are supported in {dim}D",
                    described(),
                    block.entity_tag,
                    first_tag(),
                    k.cells_word,
                    k.cell_type
                ));
            }
            let first = cells.len();
            cells.extend(
                block
                    .elements
                    .iter()
                    .map(|e| (e.element_tag, e.nodes.clone())),
            );
            for &tag in physical
                .tags
                .get(&(d, block.entity_tag))
                .into_iter()
                .flatten()
            {
                cell_groups
                    .entry(physical.name(d, tag))
                    .or_default()
                    .extend(first..cells.len());
            }
        } else if d == dim_i - 1 {
            let Some(tags) = physical.tags.get(&(d, block.entity_tag)) else {
                continue;
            };
            if ty != k.face_type {
                return Err(format!(
                    "unsupported element type {} in the physical group {} (entity {}, Gmsh \
                     element {}): faces must be {}s (type {})",
                    described(),
                    physical.name(d, tags[0]),
                    block.entity_tag,
                    first_tag(),
                    k.face_word,
                    k.face_type
                ));
            }
            for &tag in tags {
                face_groups
                    .entry(physical.name(d, tag))
                    .or_default()
                    .extend(
                        block
                            .elements
                            .iter()
                            .map(|e| (e.element_tag, e.nodes.clone())),
                    );
            }
        }
    }
    Ok(Elements {
        cells,
        cell_groups,
        face_groups,
    })
}

/// The nodes of the `$Nodes` section: their tags and coordinates in file order, and the
/// position of each tag.
struct FileNodes {
    tags: Vec<u64>,
    coordinates: Vec<Vector3<f64>>,
    index_of_tag: HashMap<u64, usize>,
}

fn read_nodes(
    bytes: &[u8],
    msh: &mshio::MshFile<u64, i32, f64>,
) -> std::result::Result<FileNodes, String> {
    let mut coordinates = Vec::new();
    let mut index_of_tag: HashMap<u64, usize> = HashMap::new();
    let mut tags = Vec::new();
    if let Some(nodes) = &msh.data.nodes {
        tags = node_tags(bytes, msh);
        for block in &nodes.node_blocks {
            coordinates.extend(block.nodes.iter().map(|n| Vector3::new(n.x, n.y, n.z)));
        }
        if tags.len() != coordinates.len() {
            return Err(format!(
                "the $Nodes section lists {} node tags for {} nodes",
                tags.len(),
                coordinates.len()
            ));
        }
        for (k, &tag) in tags.iter().enumerate() {
            if index_of_tag.insert(tag, k).is_some() {
                return Err(format!(
                    "node tag {tag} appears twice in the $Nodes section"
                ));
            }
        }
    }
    Ok(FileNodes {
        tags,
        coordinates,
        index_of_tag,
    })
}

/// The nodes the cells use, in file order: their coordinates (z = 0 in 2D), their tags, and
/// the new index of every file node (NONE for those left out).
fn keep_used_nodes(
    nodes: &FileNodes,
    cells: &[Element],
    k: &Kinds,
) -> std::result::Result<Kept, String> {
    let mut used = vec![false; nodes.coordinates.len()];
    for (element, list) in cells {
        for tag in list {
            match nodes.index_of_tag.get(tag) {
                Some(&i) => used[i] = true,
                None => {
                    return Err(format!(
                        "{} {element} (Gmsh element tag) refers to node {tag}, which is not in \
                         the $Nodes section",
                        k.cell_word
                    ))
                }
            }
        }
    }
    let mut new_index = vec![NONE; nodes.coordinates.len()];
    let mut kept = Vec::new();
    let mut kept_tags = Vec::new();
    for (i, x) in nodes
        .coordinates
        .iter()
        .enumerate()
        .filter(|&(i, _)| used[i])
    {
        if !x.iter().all(|v| v.is_finite()) {
            return Err(format!(
                "node {} has a non-finite coordinate ({}, {}, {})",
                nodes.tags[i], x.x, x.y, x.z
            ));
        }
        new_index[i] = kept.len();
        let z = if k.dim == 2 { 0.0 } else { x.z };
        kept.push(Vector3::new(x.x, x.y, z));
        kept_tags.push(nodes.tags[i]);
    }
    Ok(Kept {
        nodes: kept,
        tags: kept_tags,
        new_index,
    })
}

/// The face groups by new node index, each face checked to be made of cell nodes and to be a
/// face of some cell.
fn resolve_face_groups(
    face_groups: BTreeMap<String, Vec<Element>>,
    nodes: &FileNodes,
    new_index: &[usize],
    mesh_cells: &[[usize; 4]],
    k: &Kinds,
) -> std::result::Result<BTreeMap<String, Vec<[usize; 3]>>, String> {
    let (cell_word, face_word, dim) = (k.cell_word, k.face_word, k.dim);
    let mut by_index = BTreeMap::new();
    for (name, faces) in face_groups {
        let mut group = Vec::with_capacity(faces.len());
        for (element, list) in faces {
            let mut face = [NONE; 3];
            for (slot, tag) in list.iter().enumerate().take(3) {
                let index = nodes
                    .index_of_tag
                    .get(tag)
                    .map(|&i| new_index[i])
                    .filter(|&i| i != NONE);
                face[slot] = index.ok_or_else(|| {
                    let why = if nodes.index_of_tag.contains_key(tag) {
                        format!("belongs to no {cell_word}")
                    } else {
                        "is not in the $Nodes section".into()
                    };
                    format!(
                        "face group '{name}': {face_word} {element} (Gmsh element tag) refers \
                         to node {tag}, which {why}"
                    )
                })?;
            }
            group.push((element, face));
        }
        by_index.insert(name, group);
    }
    let sorted = |mut f: [usize; 3]| {
        f.sort_unstable();
        f
    };
    let mut wanted: HashMap<[usize; 3], bool> = by_index
        .values()
        .flatten()
        .map(|&(_, f)| (sorted(f), false))
        .collect();
    if !wanted.is_empty() {
        for c in mesh_cells {
            for skip in 0..=dim {
                let mut f = [NONE; 3];
                let others = (0..=dim).filter(|&j| j != skip);
                for (slot, j) in f.iter_mut().zip(others) {
                    *slot = c[j];
                }
                if let Some(found) = wanted.get_mut(&sorted(f)) {
                    *found = true;
                }
            }
        }
    }
    let mut out = BTreeMap::new();
    for (name, group) in by_index {
        if let Some((element, _)) = group.iter().find(|(_, f)| !wanted[&sorted(*f)]) {
            return Err(format!(
                "face group '{name}': {face_word} {element} (Gmsh element tag) is not a face of \
                 any {cell_word}"
            ));
        }
        out.insert(name, group.into_iter().map(|(_, f)| f).collect());
    }
    Ok(out)
}

/// Builds the mesh of dimension `dim` from the bytes of an MSH file.
fn convert(bytes: &[u8], dim: usize) -> std::result::Result<Mesh, String> {
    if !bytes.trim_ascii_start().starts_with(b"$MeshFormat") {
        return Err("not a Gmsh MSH file: it does not start with $MeshFormat".into());
    }
    check_format_line(bytes)?;
    let msh = parse(bytes)?;
    let kinds = Kinds::of(dim);
    let physical = Physical::of(&msh, physical_names(bytes)?, dim as i32);
    let Elements {
        cells,
        cell_groups,
        face_groups,
    } = collect_elements(&msh, &physical, &kinds)?;
    if cells.is_empty() {
        return Err(format!(
            "no {} (Gmsh element type {}, {dim}-dimensional elements) in the file: nothing to \
             make a {dim}D mesh of",
            kinds.cells_word, kinds.cell_type
        ));
    }
    let file_nodes = read_nodes(bytes, &msh)?;
    let Kept {
        nodes: mesh_nodes,
        tags: node_tags,
        new_index,
    } = keep_used_nodes(&file_nodes, &cells, &kinds)?;
    let local = |tag: &u64| new_index[file_nodes.index_of_tag[tag]];
    let mesh_cells: Vec<[usize; 4]> = cells
        .iter()
        .map(|(_, nodes)| std::array::from_fn(|k| nodes.get(k).map_or(NONE, local)))
        .collect();
    let face_groups =
        resolve_face_groups(face_groups, &file_nodes, &new_index, &mesh_cells, &kinds)?;
    Ok(Mesh {
        dim,
        nodes: mesh_nodes,
        cells: mesh_cells,
        face_groups,
        cell_groups,
        cell_tags: cells.iter().map(|(tag, _)| *tag).collect(),
        node_tags,
    })
}

/// The tags of all nodes of the file in their order in `$Nodes`. Read from the file itself
/// (mshio drops them when they are contiguous); if that fails, taken from mshio's map for
/// sparse tags or as consecutive numbers from the minimum tag.
fn node_tags(bytes: &[u8], msh: &mshio::MshFile<u64, i32, f64>) -> Vec<u64> {
    if let Some(tags) = scan_node_tags(bytes, &msh.header) {
        return tags;
    }
    let Some(nodes) = &msh.data.nodes else {
        return Vec::new();
    };
    let mut tags = Vec::new();
    let mut next = nodes.min_node_tag;
    for block in &nodes.node_blocks {
        match &block.node_tags {
            Some(map) => {
                let mut inverse = vec![0u64; block.nodes.len()];
                for (&tag, &k) in map {
                    if let Some(slot) = inverse.get_mut(k) {
                        *slot = tag;
                    }
                }
                tags.extend(inverse);
            }
            None => {
                for _ in &block.nodes {
                    tags.push(next);
                    next = next.saturating_add(1);
                }
            }
        }
    }
    tags
}

/// Reads the node tags of the `$Nodes` section directly (`None` if anything is off).
fn scan_node_tags(bytes: &[u8], header: &mshio::MshHeader) -> Option<Vec<u64>> {
    let start = section_start(bytes, "$Nodes")?;
    let mut reader = Reader {
        bytes,
        pos: start,
        binary: header.file_type == 1,
        size_t: header.size_t_size,
        big_endian: format!("{:?}", header.endianness) == "Some(Big)",
    };
    let blocks = reader.size_t()?;
    let total = reader.size_t()?;
    reader.size_t()?;
    reader.size_t()?;
    let mut tags = Vec::new();
    for _ in 0..blocks {
        reader.int()?;
        reader.int()?;
        if reader.int()? != 0 {
            return None;
        }
        let n = reader.size_t()?;
        for _ in 0..n {
            tags.push(reader.size_t()?);
        }
        for _ in 0..n.checked_mul(3)? {
            reader.float()?;
        }
    }
    (tags.len() as u64 == total).then_some(tags)
}

/// Offset just past the line `name` (leading and trailing blanks allowed), if there is one.
fn section_start(bytes: &[u8], name: &str) -> Option<usize> {
    let mut start = 0;
    while start < bytes.len() {
        let end = bytes[start..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |p| start + p);
        if bytes[start..end].trim_ascii() == name.as_bytes() {
            return Some((end + 1).min(bytes.len()));
        }
        start = end + 1;
    }
    None
}

/// A cursor over the numbers of an ASCII or binary MSH section.
struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
    binary: bool,
    size_t: usize,
    big_endian: bool,
}

impl Reader<'_> {
    /// The next whitespace-delimited ASCII token.
    fn token(&mut self) -> Option<&str> {
        let rest = self.bytes.get(self.pos..)?;
        let skip = rest.iter().position(|b| !b.is_ascii_whitespace())?;
        let rest = &rest[skip..];
        let len = rest
            .iter()
            .position(|b| b.is_ascii_whitespace())
            .unwrap_or(rest.len());
        self.pos += skip + len;
        std::str::from_utf8(&rest[..len]).ok()
    }

    /// The next `n` bytes as an unsigned integer of the file's byte order.
    fn raw(&mut self, n: usize) -> Option<u64> {
        if n == 0 || n > 8 {
            return None;
        }
        let chunk = self.bytes.get(self.pos..self.pos.checked_add(n)?)?;
        self.pos += n;
        let mut value = 0u64;
        for k in 0..n {
            let b = if self.big_endian {
                chunk[k]
            } else {
                chunk[n - 1 - k]
            };
            value = (value << 8) | u64::from(b);
        }
        Some(value)
    }

    fn size_t(&mut self) -> Option<u64> {
        if self.binary {
            self.raw(self.size_t)
        } else {
            self.token()?.parse().ok()
        }
    }

    fn int(&mut self) -> Option<i64> {
        if self.binary {
            self.raw(4).map(|v| i64::from(v as u32 as i32))
        } else {
            self.token()?.parse().ok()
        }
    }

    fn float(&mut self) -> Option<f64> {
        if self.binary {
            self.raw(8).map(f64::from_bits)
        } else {
            self.token()?.parse().ok()
        }
    }
}

/// The `$PhysicalNames` section (always ASCII): (dimension, tag) → name.
fn physical_names(bytes: &[u8]) -> std::result::Result<BTreeMap<(i32, i32), String>, String> {
    let mut names = BTreeMap::new();
    let Some(start) = section_start(bytes, "$PhysicalNames") else {
        return Ok(names);
    };
    let line0 = bytes[..start].iter().filter(|&&b| b == b'\n').count() + 1;
    let mut lines = bytes[start..]
        .split(|&b| b == b'\n')
        .map(|l| String::from_utf8_lossy(l).trim().to_string())
        .enumerate()
        .map(|(k, l)| (k + line0, l));
    let bad =
        |line: usize, what: &str| format!("malformed $PhysicalNames section, line {line}: {what}");
    let (line, count) = lines
        .next()
        .ok_or_else(|| bad(line0, "the section ends early"))?;
    let count: usize = count
        .parse()
        .map_err(|_| bad(line, "expected the number of names"))?;
    for _ in 0..count {
        let (line, text) = lines
            .next()
            .ok_or_else(|| bad(line0, "the section ends before all names are listed"))?;
        let mut fields = text.splitn(3, char::is_whitespace);
        let d: Option<i32> = fields.next().and_then(|f| f.parse().ok());
        let tag: Option<i32> = fields.next().and_then(|f| f.parse().ok());
        let name = fields.next().map(str::trim).and_then(|f| {
            f.strip_prefix('"')
                .and_then(|f| f.strip_suffix('"'))
                .map(str::to_string)
        });
        match (d, tag, name) {
            (Some(d), Some(tag), Some(name)) => {
                names.insert((d, tag), name);
            }
            _ => {
                return Err(bad(
                    line,
                    &format!("expected `dimension tag \"name\"`, found `{text}`"),
                ))
            }
        }
    }
    match lines.next() {
        Some((_, end)) if end == "$EndPhysicalNames" => Ok(names),
        Some((line, _)) => Err(bad(line, "expected $EndPhysicalNames after the names")),
        None => Err(bad(line0, "the section has no $EndPhysicalNames")),
    }
}
