//! The output row: ONE table of the scalar outputs (name, quantity and unit, range, kind,
//! description) and the names of the per-monitor and per-zone outputs, used by the FMU's
//! variables ([`crate::fmi::variables`]), `series.csv` ([`crate::output`]) and the metrics row
//! [`World::outputs`]. A column's place in the row is its place here, so the three cannot
//! disagree and nothing checks them against each other at run time.
//!
//! Row layout: the [`SCALARS`] in order, then per monitor `monitor.<name>.displacement.x|y|z`
//! (2 or 3, the scene's dimension), then per zone `load.<zone>.normalDisplacement` and
//! `load.<zone>.normalVelocity`, then per zone the damage outputs [`ZONE_DAMAGE`]
//! (`load.<zone>.damageDepth`, `damagedVolume`, `breach`; [`crate::metrics::damage`]).
//!
//! The row is computed on demand: [`Row`] fills the cheap columns on first read after a step
//! and the fragment columns (a union–find over the bonds) only when one of them is read.

use crate::world::World;

/// Physical kind of an output or parameter: its declared type in modelDescription.xml, which
/// carries the quantity and the unit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Quantity {
    /// s.
    Time,
    /// Pa (load).
    Pressure,
    /// Pa (strength).
    Stress,
    /// m.
    Length,
    /// m/s.
    Velocity,
    /// kg.
    Mass,
    /// J.
    Energy,
    /// 1, a part of a whole in [0, 1].
    Fraction,
    /// 1, a ratio of two like quantities.
    Ratio,
    /// 1, a number of things.
    Count,
    /// Pa·s.
    Impulse,
    /// m³.
    Volume,
}

impl Quantity {
    /// All of them, in declaration order.
    pub const ALL: [Quantity; 12] = [
        Quantity::Time,
        Quantity::Pressure,
        Quantity::Stress,
        Quantity::Length,
        Quantity::Velocity,
        Quantity::Mass,
        Quantity::Energy,
        Quantity::Fraction,
        Quantity::Ratio,
        Quantity::Count,
        Quantity::Impulse,
        Quantity::Volume,
    ];

    /// Name of the declared type (and of the quantity).
    pub fn type_name(self) -> &'static str {
        match self {
            Quantity::Time => "Time",
            Quantity::Pressure => "Pressure",
            Quantity::Stress => "Stress",
            Quantity::Length => "Length",
            Quantity::Velocity => "Velocity",
            Quantity::Mass => "Mass",
            Quantity::Energy => "Energy",
            Quantity::Fraction => "Fraction",
            Quantity::Ratio => "Ratio",
            Quantity::Count => "Count",
            Quantity::Impulse => "Impulse",
            Quantity::Volume => "Volume",
        }
    }

    /// SI unit.
    pub fn unit(self) -> &'static str {
        match self {
            Quantity::Time => "s",
            Quantity::Pressure | Quantity::Stress => "Pa",
            Quantity::Length => "m",
            Quantity::Velocity => "m/s",
            Quantity::Mass => "kg",
            Quantity::Energy => "J",
            Quantity::Fraction | Quantity::Ratio | Quantity::Count => "1",
            Quantity::Impulse => "Pa.s",
            Quantity::Volume => "m3",
        }
    }

    /// The display unit an engineer reads this quantity in, with FMI's factor (value in the
    /// display unit = factor × value in the SI unit); None where the SI unit is the one read.
    pub fn display_unit(self) -> Option<(&'static str, f64)> {
        match self {
            Quantity::Pressure | Quantity::Stress => Some(("MPa", 1e-6)),
            Quantity::Length => Some(("mm", 1e3)),
            Quantity::Time => Some(("ms", 1e3)),
            _ => None,
        }
    }
}

/// How an output is declared: a continuous Float64, or a count (a discrete UInt64).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Float64, variability continuous.
    Real,
    /// UInt64, variability discrete (changes only at communication points).
    Count,
}

/// One scalar output.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spec {
    /// Name (FMU variable and `series.csv` column).
    pub name: &'static str,
    /// Quantity (and so unit).
    pub quantity: Quantity,
    /// Declared minimum.
    pub min: Option<f64>,
    /// Declared maximum.
    pub max: Option<f64>,
    /// Float64 or UInt64.
    pub kind: Kind,
    /// Whether it needs the fragment search (union–find).
    pub fragments: bool,
    /// Description for modelDescription.xml.
    pub description: &'static str,
}

const fn real(
    name: &'static str,
    quantity: Quantity,
    min: Option<f64>,
    max: Option<f64>,
    description: &'static str,
) -> Spec {
    Spec {
        name,
        quantity,
        min,
        max,
        kind: Kind::Real,
        fragments: false,
        description,
    }
}

const fn count(name: &'static str, description: &'static str) -> Spec {
    Spec {
        name,
        quantity: Quantity::Count,
        min: None,
        max: None,
        kind: Kind::Count,
        fragments: false,
        description,
    }
}

const fn frag(s: Spec) -> Spec {
    Spec {
        fragments: true,
        ..s
    }
}

const ZERO: Option<f64> = Some(0.0);

/// The scalar outputs, in row order (docs/design.md's public contract).
pub const SCALARS: [Spec; 19] = [
    real(
        "damage.convertedFraction",
        Quantity::Fraction,
        ZERO,
        Some(1.0),
        "Volume fraction of the adaptive structure now modelled by discrete elements",
    ),
    real(
        "damage.brokenBondFraction",
        Quantity::Fraction,
        ZERO,
        Some(1.0),
        "Fraction of the initial particle bonds that are broken",
    ),
    real(
        "damage.maxTrescaRatio",
        Quantity::Ratio,
        ZERO,
        None,
        "Largest Tresca stress over Tresca strength among the intact elements",
    ),
    frag(count(
        "fragments.count",
        "Detached pieces of at least fragments.minParticles particles",
    )),
    frag(real(
        "fragments.largestMass",
        Quantity::Mass,
        ZERO,
        None,
        "Mass of the largest counted fragment",
    )),
    frag(real(
        "fragments.ejectedMass",
        Quantity::Mass,
        ZERO,
        None,
        "Mass of all detached pieces, whatever their size",
    )),
    frag(real(
        "fragments.maxSpeed",
        Quantity::Velocity,
        ZERO,
        None,
        "Largest centre-of-mass speed of the counted fragments",
    )),
    frag(real(
        "fragments.kineticEnergy",
        Quantity::Energy,
        ZERO,
        None,
        "Kinetic energy of the counted fragments",
    )),
    real(
        "energy.kinetic",
        Quantity::Energy,
        ZERO,
        None,
        "Kinetic energy of the whole model",
    ),
    real(
        "energy.strain",
        Quantity::Energy,
        ZERO,
        None,
        "Stored elastic energy: elements, bonds and contact springs",
    ),
    real(
        "energy.externalWork",
        Quantity::Energy,
        None,
        None,
        "Work done by the loads since the start",
    ),
    real(
        "energy.dissipated",
        Quantity::Energy,
        None,
        None,
        "Energy dissipated by damping, bulk viscosity, friction, broken bonds and conversions",
    ),
    real(
        "energy.balanceError",
        Quantity::Ratio,
        None,
        None,
        "Relative energy balance error (kinetic + stored + dissipated - input) / input",
    ),
    count(
        "solver.substeps",
        "Subcycles taken in the last communication step",
    ),
    real(
        "solver.dt",
        Quantity::Time,
        ZERO,
        None,
        "Length of the last subcycle",
    ),
    count("solver.particles", "Active particles"),
    count("solver.elements", "Active finite elements"),
    // Appended after the first 17 so that their columns and value references stay.
    real(
        "damage.damagedMass",
        Quantity::Mass,
        ZERO,
        None,
        "Mass of the particles with at least one broken bond (full particle mass in an adaptive body)",
    ),
    frag(real(
        "fragments.meanMass",
        Quantity::Mass,
        ZERO,
        None,
        "Mass-weighted mean mass of all detached pieces, sum m^2 / sum m (0 without any)",
    )),
];

/// Column of `fragments.count`, the first of the five contiguous fragment columns.
const FRAGMENTS: usize = 3;

/// Column of `solver.elements`, the last of the first 17 (the columns before the appended ones).
const FIRST17_END: usize = 17;

/// Column of `damage.damagedMass`.
const DAMAGED_MASS: usize = FIRST17_END;

/// Column of `fragments.meanMass`, the sixth fragment column (appended).
const MEAN_MASS: usize = FIRST17_END + 1;

/// Axis suffixes of a monitor's displacement components.
pub const AXES: [&str; 3] = ["x", "y", "z"];

/// Name of component `axis` (0, 1, 2) of monitor `name`'s displacement (`name` as it should
/// appear: the raw scene name for `series.csv`, the quoted name element for the FMU).
pub fn monitor_output(name: &str, axis: usize) -> String {
    format!("monitor.{name}.displacement.{}", AXES[axis])
}

/// The two per-zone outputs: name suffix, quantity, description.
pub const ZONE_OUTPUTS: [(&str, Quantity, &str); 2] = [
    (
        "normalDisplacement",
        Quantity::Length,
        "Mean normal displacement",
    ),
    ("normalVelocity", Quantity::Velocity, "Mean normal velocity"),
];

/// Name of per-zone output `k` of zone `name` (as for [`monitor_output`]).
pub fn zone_output(name: &str, k: usize) -> String {
    format!("load.{name}.{}", ZONE_OUTPUTS[k].0)
}

/// A per-zone damage output: name suffix, quantity, minimum, maximum, description.
pub type DamageOutput = (
    &'static str,
    Quantity,
    Option<f64>,
    Option<f64>,
    &'static str,
);

/// The three per-zone damage outputs (issue 19.3, [`crate::metrics::damage`]): name suffix,
/// quantity, minimum, maximum, description.
pub const ZONE_DAMAGE: [DamageOutput; 3] = [
    (
        "damageDepth",
        Quantity::Length,
        ZERO,
        None,
        "Depth below the faces (along their inward normal, reference configuration) reached by damaged material (converted elements, particles with broken bonds) contiguous from the face",
    ),
    (
        "damagedVolume",
        Quantity::Volume,
        ZERO,
        None,
        "Volume of the converted elements (and broken-bond particles of unmeshed bodies) under the faces",
    ),
    (
        "breach",
        Quantity::Fraction,
        ZERO,
        Some(1.0),
        "1 when damage reaches the opposite free face through the thickness under some face, else 0",
    ),
];

/// Name of damage output `k` of zone `name` (as for [`monitor_output`]).
pub fn zone_damage_output(name: &str, k: usize) -> String {
    format!("load.{name}.{}", ZONE_DAMAGE[k].0)
}

/// Length of the row of a world with `monitors` monitors, `zones` zones in dimension `dim`.
pub fn row_len(dim: usize, monitors: usize, zones: usize) -> usize {
    SCALARS.len() + monitors * dim + (ZONE_OUTPUTS.len() + ZONE_DAMAGE.len()) * zones
}

/// The column names of `world`'s row (raw scene names), in order.
pub fn names(world: &World) -> Vec<String> {
    let mut n: Vec<String> = SCALARS.iter().map(|s| s.name.to_string()).collect();
    for m in &world.monitors {
        n.extend((0..world.dim).map(|k| monitor_output(&m.name, k)));
    }
    for z in &world.zones {
        n.extend((0..ZONE_OUTPUTS.len()).map(|k| zone_output(&z.name, k)));
    }
    for z in &world.zones {
        n.extend((0..ZONE_DAMAGE.len()).map(|k| zone_damage_output(&z.name, k)));
    }
    n
}

/// The output row of a world, computed on demand and kept until the world changes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Row {
    values: Vec<f64>,
    /// The cheap columns are in `values`.
    base: bool,
    /// The fragment columns are in `values`.
    fragments: bool,
}

impl Row {
    /// Forgets the values (the world changed). Keeps the buffer.
    pub fn invalidate(&mut self) {
        self.base = false;
        self.fragments = false;
    }

    /// A row from stored values (an FMU state), all columns valid.
    pub fn from_values(values: Vec<f64>) -> Self {
        Row {
            values,
            base: true,
            fragments: true,
        }
    }

    /// The values if every column is computed.
    pub fn complete(&self) -> Option<&[f64]> {
        (self.base && self.fragments).then_some(&self.values)
    }

    /// The row of `world`, computing the columns not yet computed; the fragment columns only
    /// when `fragments` is set (otherwise they hold whatever they held).
    pub fn get(&mut self, world: &World, fragments: bool) -> &[f64] {
        if !self.base {
            fill_base(world, &mut self.values);
            self.base = true;
        }
        if fragments && !self.fragments {
            fill_fragments(world, &mut self.values);
            self.fragments = true;
        }
        &self.values
    }

    /// Every column of `world`'s row.
    pub fn all(&mut self, world: &World) -> &[f64] {
        self.get(world, true)
    }
}

/// Writes every column but the fragment ones (left at 0 on a fresh buffer).
fn fill_base(world: &World, v: &mut Vec<f64>) {
    let len = row_len(world.dim, world.monitors.len(), world.zones.len());
    v.resize(len, 0.0);
    let e = &world.energy;
    let head = [
        world.converted_fraction(),
        world.broken_bond_fraction(),
        world.max_tresca_ratio(),
    ];
    v[..FRAGMENTS].copy_from_slice(&head);
    let tail = [
        e.kinetic,
        e.strain,
        e.external,
        e.dissipated(),
        e.balance_error(),
        world.last_substeps as f64,
        world.dt_prev,
        world.particles() as f64,
        world.elements() as f64,
    ];
    v[FRAGMENTS + 5..FIRST17_END].copy_from_slice(&tail);
    v[DAMAGED_MASS] = world.damaged_mass();
    let mut k = SCALARS.len();
    for m in &world.monitors {
        let u = world.monitor_displacement(m);
        for a in 0..world.dim {
            v[k] = u[a];
            k += 1;
        }
    }
    for z in &world.zones {
        let (un, vn) = world.zone_normal_motion(z);
        v[k] = un;
        v[k + 1] = vn;
        k += 2;
    }
    if world.zones.is_empty() {
        return;
    }
    for d in crate::metrics::damage::zone_damage(world) {
        v[k] = d.depth;
        v[k + 1] = d.volume;
        v[k + 2] = if d.breach { 1.0 } else { 0.0 };
        k += 3;
    }
}

/// Writes the six fragment columns (pieces over intact elements, bonds and ties).
fn fill_fragments(world: &World, v: &mut [f64]) {
    let fr = crate::metrics::world_fragments(world);
    v[FRAGMENTS..FRAGMENTS + 5].copy_from_slice(&[
        fr.count as f64,
        fr.largest_mass,
        fr.ejected_mass,
        fr.max_speed,
        fr.kinetic_energy,
    ]);
    v[MEAN_MASS] = fr.mean_mass;
}

/// The full row of `world`, values only.
pub fn values(world: &World) -> Vec<f64> {
    let mut r = Row::default();
    r.all(world);
    r.values
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fragment flag marks exactly the six `fragments.*` columns: five from
    /// [`FRAGMENTS`] and the appended [`MEAN_MASS`]; the kinds follow the contract (counts are
    /// UInt64); the appended columns are where `fill_base`/`fill_fragments` write them.
    #[test]
    fn table_layout() {
        assert_eq!(SCALARS[FIRST17_END - 1].name, "solver.elements");
        assert_eq!(SCALARS[DAMAGED_MASS].name, "damage.damagedMass");
        assert_eq!(SCALARS[MEAN_MASS].name, "fragments.meanMass");
        assert_eq!(SCALARS.len(), MEAN_MASS + 1);
        for (i, s) in SCALARS.iter().enumerate() {
            assert_eq!(s.fragments, s.name.starts_with("fragments."), "{}", s.name);
            assert_eq!(
                s.fragments,
                (FRAGMENTS..FRAGMENTS + 5).contains(&i) || i == MEAN_MASS,
                "{}",
                s.name
            );
            let is_count = matches!(
                s.name,
                "fragments.count" | "solver.substeps" | "solver.particles" | "solver.elements"
            );
            assert_eq!(s.kind == Kind::Count, is_count, "{}", s.name);
        }
    }
}
