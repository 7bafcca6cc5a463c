//! Load fields: one pressure history per load zone of a scene, made from a charge (the
//! Kingery–Bulmash model of [`super::blast`]) or from pressure histories at gauge points (a
//! CSV exported by a fluid or blast code). It is what the load FMU (`demfem package-load`)
//! evaluates: its outputs `load.<zone>.pressure` are [`ZoneLoad::pressure`] of time.
//!
//! A zone's history is a weighted sum of histories, Σ w_k p_k(t):
//! - charge, rule [`ZoneRule::Area`] (default): the Kingery–Bulmash field integrated over
//!   each face of the zone by adaptive quadrature ([`face_points`]): a face is split (segments
//!   in halves, triangles in four) until every piece is small against its distance to the
//!   charge and splitting it further changes its impulse by less than [`QUAD_TOL`]; each
//!   piece gives one Friedlander pulse (its own distance, angle of incidence and arrival time)
//!   weighted by its area share. The zone's pressure times its area is then the total normal
//!   force of the face pressures, the quantity a uniform zone pressure can carry exactly (for
//!   a plane zone), and it does not depend on the mesh: a charge close to a large face is not
//!   sampled at the face's centroid only. Surface particles are points (their own share).
//! - charge, rule [`ZoneRule::Nearest`]: the pulse of the quadrature point closest to the
//!   charge, for the whole zone (conservative: highest peak, earliest arrival).
//! - gauges, [`GaugeRule::InverseDistance`] (default): the gauges' histories (piecewise linear
//!   in time between samples, zero outside a gauge's time range) weighted by 1/d² from the
//!   zone's area centroid, normalised; a gauge within 1e-9 m of the centroid takes it alone.
//! - gauges, [`GaugeRule::Nearest`]: the history of the gauge nearest to the centroid.

use super::blast::{face_history, Charge, RangePolicy};
use super::History;
use crate::world::World;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// One term of a zone's history.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Term {
    /// Weight (dimensionless; the weights of a zone sum to 1).
    pub weight: f64,
    /// History (Pa).
    pub history: History,
}

/// The pressure history of one zone.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ZoneLoad {
    /// Zone name (output `load.<name>.pressure`).
    pub name: String,
    /// Terms, summed.
    pub terms: Vec<Term>,
}

impl ZoneLoad {
    /// p(t) (Pa).
    pub fn pressure(&self, t: f64) -> f64 {
        self.terms
            .iter()
            .map(|k| k.weight * k.history.pressure(t))
            .sum()
    }

    /// ∫₀ᵗ p dt (Pa·s).
    pub fn impulse(&self, t: f64) -> f64 {
        self.terms
            .iter()
            .map(|k| k.weight * k.history.impulse(t))
            .sum()
    }

    /// Maximum of p over `n + 1` equally spaced samples of [0, t_end] (for reports; the peak
    /// of a sum of pulses with different arrivals is not a sum of peaks).
    pub fn sampled_peak(&self, t_end: f64, n: usize) -> f64 {
        (0..=n)
            .map(|k| self.pressure(t_end * k as f64 / n as f64))
            .fold(0.0, f64::max)
    }
}

/// The load field of a scene: one history per zone, in the scene's zone order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LoadField {
    /// Name of the scene the field was made for.
    pub scene: String,
    /// What it was made from (for the FMU's description).
    pub source: String,
    /// End time of the default experiment (s).
    pub end_time: f64,
    /// Output interval of the default experiment (s).
    pub output_interval: f64,
    /// Bounding box of the scene's structure at t = 0, [min, max] (m): what a caller checks a
    /// charge position against (absent in fields written before it existed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bounds: Option<[[f64; 3]; 2]>,
    /// Zones.
    #[serde(rename = "zone")]
    pub zones: Vec<ZoneLoad>,
    /// The charge the zones' histories were made from, when they were (the start values of a
    /// parameterised load FMU's `charge.*` parameters).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub charge: Option<ChargeSpec>,
    /// The zones' faces (reference configuration), so that the histories can be made again
    /// for another charge (a parameterised load FMU); empty for a gauge field.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub geometry: Vec<ZoneGeometry>,
    /// The structure's boundary (mesh faces seen by one element only: triangles in 3D,
    /// segments in 2D), for refusing a charge inside the structure; empty for a gauge field.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub boundary: Vec<Vec<[f64; 3]>>,
}

/// The charge of a charge field, and how its histories were made.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChargeSpec {
    /// TNT-equivalent mass (kg).
    pub mass: f64,
    /// Centre (m); z = 0 in 2D.
    pub position: [f64; 3],
    /// Free air or surface burst.
    pub burst: super::blast::Burst,
    /// Zone rule: `area` or `nearest`.
    pub rule: ZoneRule,
    /// Out-of-range scaled distances are clamped (true) or refused (false).
    pub clamp: bool,
}

impl ChargeSpec {
    /// The charge.
    pub fn charge(&self) -> Charge {
        Charge {
            mass: self.mass,
            position: Vector3::from(self.position),
            burst: self.burst,
        }
    }

    /// The policy for out-of-range scaled distances.
    pub fn policy(&self) -> RangePolicy {
        if self.clamp {
            RangePolicy::Clamp
        } else {
            RangePolicy::Error
        }
    }
}

/// One face of a zone as stored in a load field: vertices and area vector A·n (m²).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PatchSpec {
    /// Vertices (1 for a surface particle, 2 for a 2D segment, 3 for a triangle) (m).
    pub vertices: Vec<[f64; 3]>,
    /// Area vector (m²).
    pub area: [f64; 3],
}

/// The faces of one zone, as stored in a load field.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZoneGeometry {
    /// Zone name.
    pub name: String,
    /// Faces.
    pub patches: Vec<PatchSpec>,
}

impl ZoneGeometry {
    fn to_patches(&self) -> Vec<Patch> {
        self.patches
            .iter()
            .map(|p| {
                (
                    p.vertices.iter().map(|v| Vector3::from(*v)).collect(),
                    Vector3::from(p.area),
                )
            })
            .collect()
    }
}

impl LoadField {
    /// Reads a field from its TOML text.
    pub fn parse(text: &str) -> Result<LoadField, String> {
        let f: LoadField = toml::from_str(text).map_err(|e| e.to_string())?;
        for z in &f.zones {
            for (k, t) in z.terms.iter().enumerate() {
                t.history
                    .validate()
                    .map_err(|e| format!("zone {} term {k}: {e}", z.name))?;
                if !(t.weight.is_finite() && t.weight >= 0.0) {
                    return Err(format!("zone {} term {k}: weight {}", z.name, t.weight));
                }
            }
        }
        if f.charge.is_some() {
            let names: Vec<&str> = f.zones.iter().map(|z| z.name.as_str()).collect();
            let geo: Vec<&str> = f.geometry.iter().map(|z| z.name.as_str()).collect();
            if names != geo {
                return Err(format!(
                    "a charge field needs the faces of every zone, in zone order: zones {names:?}, geometry {geo:?}"
                ));
            }
        }
        let bad = |v: &[f64; 3]| v.iter().any(|x| !x.is_finite());
        let patch_bad = f
            .geometry
            .iter()
            .flat_map(|g| &g.patches)
            .any(|p| p.vertices.is_empty() || p.vertices.iter().any(bad) || bad(&p.area));
        if patch_bad || f.boundary.iter().flatten().any(bad) {
            return Err(
                "the stored zone faces or boundary hold a non-finite coordinate or an empty face"
                    .into(),
            );
        }
        Ok(f)
    }

    /// The dimension of the stored structure: 3 when its boundary is made of triangles, 2 for
    /// segments.
    fn boundary_dim(&self) -> usize {
        if self.boundary.first().is_some_and(|f| f.len() == 3) {
            3
        } else {
            2
        }
    }

    /// Whether `p` lies inside the stored structure (the crossing number of a ray from `p`
    /// through the boundary is odd; the ray's direction is fixed and irrational against the
    /// axes so that it misses edges and vertices of meshes on grids). False without a
    /// stored boundary.
    pub fn inside_structure(&self, p: &Vector3<f64>) -> bool {
        if self.boundary.is_empty() {
            return false;
        }
        let mut crossings = 0usize;
        if self.boundary_dim() == 3 {
            let d = Vector3::new(0.573_261_9, 0.618_033_9, 0.538_516_5).normalize();
            for f in &self.boundary {
                let [a, b, c] = [f[0], f[1], f[2]].map(Vector3::from);
                // Möller–Trumbore.
                let (e1, e2) = (b - a, c - a);
                let h = d.cross(&e2);
                let det = e1.dot(&h);
                if det.abs() < 1e-300 {
                    continue;
                }
                let s = p - a;
                let u = s.dot(&h) / det;
                let q = s.cross(&e1);
                let v = d.dot(&q) / det;
                let t = e2.dot(&q) / det;
                if (0.0..=1.0).contains(&u) && v >= 0.0 && u + v <= 1.0 && t > 0.0 {
                    crossings += 1;
                }
            }
        } else {
            // Ray along +x rotated slightly: crossing number against segments in the xy plane.
            let (dx, dy) = (0.999_847_7, 0.017_452_4);
            for f in &self.boundary {
                let (a, b) = (f[0], f[1]);
                let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
                let det = ex * dy - ey * dx;
                if det.abs() < 1e-300 {
                    continue;
                }
                let (sx, sy) = (a[0] - p.x, a[1] - p.y);
                // p + t d = a + u e
                let t = (sx * ey - sy * ex) / -det;
                let u = (sx * dy - sy * dx) / -det;
                if t > 0.0 && (0.0..=1.0).contains(&u) {
                    crossings += 1;
                }
            }
        }
        crossings % 2 == 1
    }

    /// The field of another charge on the same zones (a parameterised load FMU leaving
    /// initialization): refuses a mass that is not > 0, a centre inside the structure, a
    /// scaled distance out of the fits' range (unless the field clamps), with the reason.
    /// Returns the field and the clamp warnings.
    pub fn recharged(&self, charge: &Charge) -> Result<(LoadField, Vec<String>), String> {
        let spec = self.charge.as_ref().ok_or(
            "this load field was made from gauges, not from a charge: it has no charge parameters",
        )?;
        if !(charge.mass.is_finite() && charge.mass > 0.0) {
            return Err(format!(
                "charge.mass = {} kg: the TNT-equivalent mass must be finite and > 0",
                charge.mass
            ));
        }
        let p = charge.position;
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            return Err(format!(
                "charge position ({}, {}, {}) is not finite",
                p.x, p.y, p.z
            ));
        }
        if self.inside_structure(&p) {
            return Err(format!(
                "the charge centre ({}, {}, {}) m is inside the structure of scene {}: a charge must be outside the material it loads",
                p.x, p.y, p.z, self.scene
            ));
        }
        let zones: Vec<(String, Vec<Patch>)> = self
            .geometry
            .iter()
            .map(|g| (g.name.clone(), g.to_patches()))
            .collect();
        let (z, warnings) = charge_zones(&zones, &self.scene, charge, spec.rule, spec.policy())
            .map_err(|e| {
                if spec.clamp {
                    e
                } else {
                    format!("{e} (this load FMU was packaged without --clamp)")
                }
            })?;
        let mut f = self.clone();
        f.source = describe_charge(charge, spec.rule);
        f.zones = z;
        f.charge = Some(ChargeSpec {
            mass: charge.mass,
            position: [p.x, p.y, p.z],
            ..spec.clone()
        });
        Ok((f, warnings))
    }

    /// The TOML text of the field.
    pub fn to_toml(&self) -> Result<String, String> {
        toml::to_string(self).map_err(|e| e.to_string())
    }

    /// The pressures of all zones at `t` (Pa).
    pub fn pressures(&self, t: f64) -> Vec<f64> {
        self.zones.iter().map(|z| z.pressure(t)).collect()
    }

    /// What makes this field load nothing worth running, one message per zone, with the
    /// numbers: a blast that arrives at or after the end time, or a zone peak over
    /// [0, end time] below `floor` (Pa). The caller shows them as warnings (errors under
    /// `--strict`).
    pub fn weak_load_warnings(&self, floor: f64) -> Vec<String> {
        let mut out = Vec::new();
        for z in &self.zones {
            let arrival = z
                .terms
                .iter()
                .filter(|t| t.weight > 0.0)
                .map(|t| t.history.arrival())
                .fold(f64::INFINITY, f64::min);
            if arrival >= self.end_time {
                out.push(format!(
                    "load zone {}: the load arrives at {arrival:.4e} s, not before the end time {:.4e} s: the zone sees no pressure",
                    z.name, self.end_time
                ));
                continue;
            }
            let peak = z.sampled_peak(self.end_time, 20000);
            if peak < floor {
                out.push(format!(
                    "load zone {}: peak {peak:.4e} Pa (impulse {:.4e} Pa s by {:.4e} s) is below the floor {floor:.4e} Pa",
                    z.name,
                    z.impulse(self.end_time),
                    self.end_time
                ));
            }
        }
        out
    }
}

/// Prints the [`LoadField::weak_load_warnings`] of `field` against `floor` on stderr, or,
/// under `strict`, returns them as the error (what `demfem package-load --strict` refuses).
pub fn report_weak_load(field: &LoadField, floor: f64, strict: bool) -> Result<(), String> {
    if !(floor.is_finite() && floor >= 0.0) {
        return Err(format!(
            "--min-peak: expected a pressure ≥ 0 (Pa), got {floor}"
        ));
    }
    let weak = field.weak_load_warnings(floor);
    if strict && !weak.is_empty() {
        return Err(format!(
            "scene {}: {} (--strict)",
            field.scene,
            weak.join("; ")
        ));
    }
    for w in &weak {
        eprintln!("warning: scene {}: {w}", field.scene);
    }
    Ok(())
}

/// Default floor of [`LoadField::weak_load_warnings`] (Pa): 1 kPa, 1 % of the atmosphere —
/// the side-on overpressure that breaks some windows; a structural load below it is most
/// likely a charge placed for another scene.
pub const PEAK_FLOOR: f64 = 1e3;

/// A facet of a zone: centroid (m) and area vector A·n, n the outward normal (m²).
pub type Facet = (Vector3<f64>, Vector3<f64>);

/// The facets of zone `zi` of a built world in the reference configuration: its mesh faces
/// (centroid of the face's nodes) and its surface particles (particle centre).
pub fn zone_facets(world: &World, zi: usize) -> Vec<Facet> {
    let z = &world.zones[zi];
    let mut out = Vec::with_capacity(z.faces.len() + z.particles.len());
    if let Some(f) = &world.fem {
        for (nodes, area) in &z.faces {
            let used: Vec<usize> = nodes
                .iter()
                .filter(|&&n| n != u32::MAX)
                .map(|&n| n as usize)
                .collect();
            let c = used.iter().map(|&n| f.x0[n]).sum::<Vector3<f64>>() / used.len() as f64;
            out.push((c, *area));
        }
    }
    if let Some(d) = &world.dem {
        for (i, area) in &z.particles {
            out.push((d.x_ref[*i as usize], *area));
        }
    }
    out
}

/// Area centroid of a zone's facets (m).
pub fn area_centroid(facets: &[Facet]) -> Vector3<f64> {
    let a: f64 = facets.iter().map(|f| f.1.norm()).sum();
    if a > 0.0 {
        facets
            .iter()
            .map(|f| f.0 * f.1.norm())
            .sum::<Vector3<f64>>()
            / a
    } else {
        facets.iter().map(|f| f.0).sum::<Vector3<f64>>() / facets.len().max(1) as f64
    }
}

/// How a charge's load on a zone's facets becomes the zone's history.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ZoneRule {
    /// Area-weighted sum of the pulses over the zone's faces (force-equivalent).
    Area,
    /// The pulse of the quadrature point nearest to the charge.
    Nearest,
}

/// A face of a zone for the quadrature: its vertices (1 for a surface particle, 2 for a 2D
/// segment, 3 for a 3D triangle) and its area vector A·n (m²).
pub type Patch = (Vec<Vector3<f64>>, Vector3<f64>);

/// The faces of zone `zi` of a built world in the reference configuration, with their
/// vertices: mesh faces, then surface particles (points).
pub fn zone_patches(world: &World, zi: usize) -> Vec<Patch> {
    let z = &world.zones[zi];
    let mut out = Vec::with_capacity(z.faces.len() + z.particles.len());
    if let Some(f) = &world.fem {
        for (nodes, area) in &z.faces {
            let v = nodes
                .iter()
                .filter(|&&n| n != u32::MAX)
                .map(|&n| f.x0[n as usize])
                .collect();
            out.push((v, *area));
        }
    }
    if let Some(d) = &world.dem {
        for (i, area) in &z.particles {
            out.push((vec![d.x_ref[*i as usize]], *area));
        }
    }
    out
}

/// Relative change of a piece's impulse under one more split below which the quadrature of
/// [`face_points`] stops (with the size rule [`QUAD_SIZE`]).
pub const QUAD_TOL: f64 = 1e-2;
/// A piece is split while it is larger than this fraction of its distance to the charge: the
/// field varies on the scale of the distance, so pieces small against it are sampled well at
/// their centroid.
pub const QUAD_SIZE: f64 = 0.5;
/// Deepest split of a face (segments: 2^20 pieces at most, triangles: 4^9).
const QUAD_DEPTH_2D: u32 = 20;
const QUAD_DEPTH_3D: u32 = 9;

fn centroid(v: &[Vector3<f64>]) -> Vector3<f64> {
    v.iter().sum::<Vector3<f64>>() / v.len() as f64
}

fn split(v: &[Vector3<f64>]) -> Vec<Vec<Vector3<f64>>> {
    match v.len() {
        2 => {
            let m = 0.5 * (v[0] + v[1]);
            vec![vec![v[0], m], vec![m, v[1]]]
        }
        3 => {
            let (a, b, c) = (v[0], v[1], v[2]);
            let (ab, bc, ca) = (0.5 * (a + b), 0.5 * (b + c), 0.5 * (c + a));
            vec![
                vec![a, ab, ca],
                vec![ab, b, bc],
                vec![ca, bc, c],
                vec![ab, bc, ca],
            ]
        }
        _ => vec![v.to_vec()],
    }
}

fn size(v: &[Vector3<f64>]) -> f64 {
    let mut h: f64 = 0.0;
    for i in 0..v.len() {
        for j in i + 1..v.len() {
            h = h.max((v[i] - v[j]).norm());
        }
    }
    h
}

/// A quadrature point of a face: position (m) and share of the face's area.
pub type QuadPoint = (Vector3<f64>, f64);

/// Quadrature points of the charge's field over one face: (point, share of the face's area),
/// shares summing to 1. Adaptive: a piece is split while it is larger than [`QUAD_SIZE`] times
/// its distance to the charge, or while splitting changes its impulse by more than
/// [`QUAD_TOL`]; the accepted pieces' children are the points. Errors (policy `Error`) when a
/// point's scaled distance is out of the fits' range; the first clamp warning otherwise.
pub fn face_points(
    charge: &Charge,
    patch: &Patch,
    policy: RangePolicy,
) -> Result<(Vec<QuadPoint>, Option<String>), String> {
    let (verts, a) = patch;
    let area = a.norm();
    let n = if area > 0.0 { a / area } else { *a };
    let depth_max = if verts.len() == 3 {
        QUAD_DEPTH_3D
    } else {
        QUAD_DEPTH_2D
    };
    let mut warning = None;
    let mut impulse = |c: &Vector3<f64>| -> Result<f64, String> {
        let (h, _, w) = face_history(charge, c, &n, policy).map_err(|e| {
            format!(
                "{e} at the face point ({:.4}, {:.4}, {:.4}) (--clamp uses the fits' limit there)",
                c.x, c.y, c.z
            )
        })?;
        if warning.is_none() {
            warning = w;
        }
        Ok(h.impulse(f64::INFINITY))
    };
    let mut out = Vec::new();
    // Work list of (vertices, share, depth).
    let mut work = vec![(verts.clone(), 1.0, 0u32)];
    while let Some((v, share, depth)) = work.pop() {
        if v.len() < 2 {
            out.push((centroid(&v), share));
            continue;
        }
        let c = centroid(&v);
        let kids = split(&v);
        let ks = share / kids.len() as f64;
        if depth >= depth_max {
            out.extend(kids.iter().map(|k| (centroid(k), ks)));
            continue;
        }
        let r = (charge.position - c).norm();
        let coarse = impulse(&c)?;
        let mut fine = 0.0;
        for k in &kids {
            fine += impulse(&centroid(k))? / kids.len() as f64;
        }
        if size(&v) <= QUAD_SIZE * r && (coarse - fine).abs() <= QUAD_TOL * fine.abs() {
            out.extend(kids.iter().map(|k| (centroid(k), ks)));
        } else {
            work.extend(kids.into_iter().map(|k| (k, ks, depth + 1)));
        }
    }
    Ok((out, warning))
}

/// The load field of a charge on the zones of `world` (built from scene `name`). Returns the
/// field and the warnings (clamped scaled distances), one per zone at most.
pub fn from_charge(
    world: &World,
    name: &str,
    charge: &Charge,
    rule: ZoneRule,
    policy: RangePolicy,
) -> Result<(Vec<ZoneLoad>, Vec<String>), String> {
    let zones: Vec<(String, Vec<Patch>)> = (0..world.zones.len())
        .map(|zi| (world.zones[zi].name.clone(), zone_patches(world, zi)))
        .collect();
    charge_zones(&zones, name, charge, rule, policy)
}

/// The load field of a charge on zones given by their faces (name, faces).
pub fn charge_zones(
    zones_in: &[(String, Vec<Patch>)],
    name: &str,
    charge: &Charge,
    rule: ZoneRule,
    policy: RangePolicy,
) -> Result<(Vec<ZoneLoad>, Vec<String>), String> {
    let mut zones = Vec::new();
    let mut warnings = Vec::new();
    for (zname, patches) in zones_in {
        if patches.is_empty() {
            return Err(format!("scene {name}: load zone {zname} has no faces"));
        }
        let total: f64 = patches.iter().map(|f| f.1.norm()).sum();
        // (point, normal, weight in the zone)
        let mut points: Vec<(Vector3<f64>, Vector3<f64>, f64)> = Vec::new();
        let mut warned = None;
        for p in patches {
            let area = p.1.norm();
            let n = if area > 0.0 { p.1 / area } else { p.1 };
            let w_face = if total > 0.0 {
                area / total
            } else {
                1.0 / patches.len() as f64
            };
            let (pts, w) =
                face_points(charge, p, policy).map_err(|e| format!("load zone {zname}: {e}"))?;
            if warned.is_none() {
                warned = w;
            }
            points.extend(pts.into_iter().map(|(c, s)| (c, n, s * w_face)));
        }
        if rule == ZoneRule::Nearest {
            let best = *points
                .iter()
                .min_by(|a, b| {
                    (a.0 - charge.position)
                        .norm()
                        .total_cmp(&(b.0 - charge.position).norm())
                })
                .expect("not empty");
            points = vec![(best.0, best.1, 1.0)];
        }
        let mut terms = Vec::with_capacity(points.len());
        for (c, n, weight) in points {
            let (h, _, _) = face_history(charge, &c, &n, policy)
                .map_err(|e| format!("load zone {zname}: {e}"))?;
            terms.push(Term { weight, history: h });
        }
        if let Some(w) = warned {
            warnings.push(format!("load zone {zname}: {w}"));
        }
        zones.push(ZoneLoad {
            name: zname.clone(),
            terms,
        });
    }
    Ok((zones, warnings))
}

/// The structure's boundary at t = 0: the faces of the mesh elements seen by one element only
/// (triangles in 3D, segments in 2D), as vertex lists.
pub fn boundary(world: &World) -> Vec<Vec<[f64; 3]>> {
    let Some(f) = &world.fem else {
        return vec![];
    };
    let mut count: std::collections::HashMap<Vec<u32>, (usize, Vec<u32>)> =
        std::collections::HashMap::new();
    for e in &f.elems {
        let n = e.nodes;
        let faces: Vec<Vec<u32>> = if world.dim == 3 {
            vec![
                vec![n[0], n[1], n[2]],
                vec![n[0], n[1], n[3]],
                vec![n[0], n[2], n[3]],
                vec![n[1], n[2], n[3]],
            ]
        } else {
            vec![vec![n[0], n[1]], vec![n[1], n[2]], vec![n[2], n[0]]]
        };
        for face in faces {
            let mut key = face.clone();
            key.sort_unstable();
            count.entry(key).or_insert((0, face)).0 += 1;
        }
    }
    let mut out: Vec<Vec<[f64; 3]>> = count
        .into_values()
        .filter(|(c, _)| *c == 1)
        .map(|(_, face)| {
            face.iter()
                .map(|&i| {
                    let x = f.x0[i as usize];
                    [x.x, x.y, x.z]
                })
                .collect()
        })
        .collect();
    // A stable order: the same scene gives the same load.toml (and token).
    out.sort_by(|a, b| {
        a.iter()
            .flatten()
            .zip(b.iter().flatten())
            .map(|(x, y)| x.total_cmp(y))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    out
}

fn describe_charge(c: &Charge, rule: ZoneRule) -> String {
    let p = c.position;
    format!(
        "Kingery-Bulmash {} burst of {} kg TNT at ({}, {}, {}), {} rule",
        match c.burst {
            super::blast::Burst::FreeAir => "free-air",
            super::blast::Burst::Surface => "surface",
        },
        c.mass,
        p.x,
        p.y,
        p.z,
        match rule {
            ZoneRule::Area => "area-weighted",
            ZoneRule::Nearest => "nearest-face",
        }
    )
}

/// Bounding box of a world's nodes and particles at t = 0, [min, max] (m); None when empty.
pub fn bounds(world: &World) -> Option<[[f64; 3]; 2]> {
    let pts = world
        .fem
        .iter()
        .flat_map(|f| f.x0.iter())
        .chain(world.dem.iter().flat_map(|d| d.x_ref.iter()));
    let mut b: Option<[[f64; 3]; 2]> = None;
    for p in pts {
        let q = [p.x, p.y, p.z];
        let e = b.get_or_insert([q, q]);
        for k in 0..3 {
            e[0][k] = e[0][k].min(q[k]);
            e[1][k] = e[1][k].max(q[k]);
        }
    }
    b
}

/// One gauge: a point and its samples (t, p), t increasing.
#[derive(Clone, Debug, PartialEq)]
pub struct Gauge {
    /// Position (m).
    pub point: Vector3<f64>,
    /// Samples: time (s), pressure (Pa).
    pub samples: Vec<[f64; 2]>,
}

/// Reads a gauge CSV: a header line naming the columns x, y, z, t, p (any order, more columns
/// ignored), then one row per sample. Rows of one gauge share (x, y, z) exactly; their times
/// must increase. Pressures must be finite and ≥ 0 (overpressure; negative phases are not
/// carried by the FMU's inputs).
pub fn parse_gauges(text: &str, what: &str) -> Result<Vec<Gauge>, String> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let (_, header) = lines
        .next()
        .ok_or_else(|| format!("{what}: empty file, expected a header x,y,z,t,p"))?;
    let cols: Vec<String> = header
        .split(',')
        .map(|c| c.trim().to_ascii_lowercase())
        .collect();
    let col = |n: &str| {
        cols.iter()
            .position(|c| c == n)
            .ok_or_else(|| format!("{what}: the header has no column {n} (found {cols:?})"))
    };
    let (ix, iy, iz, it, ip) = (col("x")?, col("y")?, col("z")?, col("t")?, col("p")?);
    let mut gauges: Vec<Gauge> = Vec::new();
    for (ln, l) in lines {
        let f: Vec<&str> = l.split(',').map(|s| s.trim()).collect();
        let num = |i: usize, n: &str| -> Result<f64, String> {
            let s = f
                .get(i)
                .ok_or_else(|| format!("{what}:{}: missing column {n}", ln + 1))?;
            let v: f64 = s
                .parse()
                .map_err(|_| format!("{what}:{}: {n} = {s:?} is not a number", ln + 1))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(format!("{what}:{}: {n} = {v} is not finite", ln + 1))
            }
        };
        let p = Vector3::new(num(ix, "x")?, num(iy, "y")?, num(iz, "z")?);
        let (t, pr) = (num(it, "t")?, num(ip, "p")?);
        if pr < 0.0 {
            return Err(format!(
                "{what}:{}: p = {pr} Pa: pressures must be ≥ 0 (overpressure)",
                ln + 1
            ));
        }
        match gauges.iter_mut().find(|g| g.point == p) {
            Some(g) => {
                if t <= g.samples.last().expect("not empty")[0] {
                    return Err(format!(
                        "{what}:{}: t = {t} s does not increase for the gauge at ({}, {}, {})",
                        ln + 1,
                        p.x,
                        p.y,
                        p.z
                    ));
                }
                g.samples.push([t, pr]);
            }
            None => gauges.push(Gauge {
                point: p,
                samples: vec![[t, pr]],
            }),
        }
    }
    if gauges.is_empty() {
        return Err(format!("{what}: no samples after the header"));
    }
    Ok(gauges)
}

/// How gauges map onto a zone.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GaugeRule {
    /// Inverse-distance (1/d²) weights from the zone's area centroid.
    InverseDistance,
    /// The gauge nearest to the zone's area centroid.
    Nearest,
}

/// Weights of the gauges for a zone centroid `c`.
pub fn gauge_weights(gauges: &[Gauge], c: &Vector3<f64>, rule: GaugeRule) -> Vec<f64> {
    let d: Vec<f64> = gauges.iter().map(|g| (g.point - c).norm()).collect();
    let nearest = d
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map(|(i, _)| i)
        .expect("at least one gauge");
    let mut w = vec![0.0; gauges.len()];
    if rule == GaugeRule::Nearest || d[nearest] < 1e-9 {
        w[nearest] = 1.0;
        return w;
    }
    let s: f64 = d.iter().map(|x| 1.0 / (x * x)).sum();
    for (wi, x) in w.iter_mut().zip(&d) {
        *wi = 1.0 / (x * x) / s;
    }
    w
}

/// The load field of gauge histories on the zones of `world`.
pub fn from_gauges(world: &World, gauges: &[Gauge], rule: GaugeRule) -> Vec<ZoneLoad> {
    world
        .zones
        .iter()
        .enumerate()
        .map(|(zi, z)| {
            let c = area_centroid(&zone_facets(world, zi));
            let w = gauge_weights(gauges, &c, rule);
            ZoneLoad {
                name: z.name.clone(),
                terms: gauges
                    .iter()
                    .zip(w)
                    .filter(|(_, w)| *w > 0.0)
                    .map(|(g, weight)| Term {
                        weight,
                        history: History::Table {
                            points: g.samples.clone(),
                        },
                    })
                    .collect(),
            }
        })
        .collect()
}

/// Where a scene's load field comes from.
#[derive(Clone, Debug)]
pub enum FieldSource {
    /// A charge, with the rule for zones and the policy for out-of-range Z.
    Charge(Charge, ZoneRule, RangePolicy),
    /// Gauges, with the mapping rule; `what` names the file in the field's description.
    Gauges(Vec<Gauge>, GaugeRule, String),
}

/// The load field of `scene` (built once to find its zones' faces) from `source`, and the
/// warnings to show (clamped scaled distances).
pub fn for_scene(
    scene: &crate::scene::Scene,
    source: &FieldSource,
) -> crate::Result<(LoadField, Vec<String>)> {
    let (world, _) = crate::scene::build::build(scene)?;
    let name = scene.scene.name.clone();
    let bad = |message: String| crate::Error::Input {
        name: "load field".into(),
        message,
    };
    let mut charge = None;
    let (zones, warnings, what) = match source {
        FieldSource::Charge(c, rule, policy) => {
            let probe = LoadField {
                scene: name.clone(),
                source: String::new(),
                end_time: 0.0,
                output_interval: 0.0,
                bounds: None,
                zones: vec![],
                charge: None,
                geometry: vec![],
                boundary: boundary(&world),
            };
            if probe.inside_structure(&c.position) {
                let p = c.position;
                return Err(bad(format!(
                    "the charge centre ({}, {}, {}) m is inside the structure of scene {name}: a charge must be outside the material it loads",
                    p.x, p.y, p.z
                )));
            }
            let (z, w) = from_charge(&world, &name, c, *rule, *policy).map_err(bad)?;
            let p = c.position;
            charge = Some(ChargeSpec {
                mass: c.mass,
                position: [p.x, p.y, p.z],
                burst: c.burst,
                rule: *rule,
                clamp: *policy == RangePolicy::Clamp,
            });
            (z, w, describe_charge(c, *rule))
        }
        FieldSource::Gauges(g, rule, file) => (
            from_gauges(&world, g, *rule),
            vec![],
            format!(
                "{} gauges of {file}, {} mapping",
                g.len(),
                match rule {
                    GaugeRule::InverseDistance => "inverse-distance",
                    GaugeRule::Nearest => "nearest-gauge",
                }
            ),
        ),
    };
    if zones.is_empty() {
        return Err(bad(format!("scene {name} has no load zones")));
    }
    Ok((
        LoadField {
            scene: name,
            source: what,
            end_time: scene.scene.end_time,
            output_interval: scene.scene.output_interval,
            bounds: bounds(&world),
            zones,
            geometry: if charge.is_some() {
                (0..world.zones.len())
                    .map(|zi| ZoneGeometry {
                        name: world.zones[zi].name.clone(),
                        patches: zone_patches(&world, zi)
                            .into_iter()
                            .map(|(v, a)| PatchSpec {
                                vertices: v.iter().map(|x| [x.x, x.y, x.z]).collect(),
                                area: [a.x, a.y, a.z],
                            })
                            .collect(),
                    })
                    .collect()
            } else {
                vec![]
            },
            boundary: if charge.is_some() {
                boundary(&world)
            } else {
                vec![]
            },
            charge,
        },
        warnings,
    ))
}
