//! The FMU's variables: ONE table, built from a scene, from which both modelDescription.xml
//! (the packager) and the C API (value references, types, causalities, what each variable is
//! bound to) are derived, so the two cannot drift apart.
//!
//! Value references come in blocks, so that a variable every scene has keeps its value
//! reference from scene to scene:
//!
//! | block  | variables                                                                  |
//! |--------|----------------------------------------------------------------------------|
//! | 0      | `time` (independent)                                                       |
//! | 1–4    | `solver.dtSafety`, `solver.switchRatio`, `fragments.minParticles`, `solver.trigger` |
//! | 10…    | `material.<name>.{trescaStrength,tensileStrength,shearStrength}`, 3 per material, for the strengths the material sets |
//! | 1000…  | `load.<zone>.pressure`, one per zone                                       |
//! | 2000…  | the 19 scalar outputs of [`crate::outputs::SCALARS`], in order (4 counts are UInt64) |
//! | 2100…  | `monitor.<name>.displacement.x|y|z`, monitor m axis a at 2100 + 3 m + a     |
//! | 3000…  | `load.<zone>.normalDisplacement`, `load.<zone>.normalVelocity`, 2 per zone   |
//! | 5000…  | `load.<zone>.damageDepth`, `damagedVolume`, `breach`, 3 per zone             |
//!
//! Parameters have variability `fixed`: the scene (with them applied) is built when the
//! importer leaves initialization mode, and a built world cannot take another strength or
//! safety factor consistently (bonds and stable steps derive from them), so they are settable
//! in Instantiated and InitializationMode only, which is what `fixed` means in FMI 3.0.

use crate::outputs;
use crate::scene::Scene;

/// Value reference of `time`.
pub const VR_TIME: u32 = 0;
/// `solver.dtSafety`.
pub const VR_DT_SAFETY: u32 = 1;
/// `solver.switchRatio`.
pub const VR_SWITCH_RATIO: u32 = 2;
/// `fragments.minParticles`.
pub const VR_MIN_PARTICLES: u32 = 3;
/// `solver.trigger` (UInt64: 0 tresca, 1 rankine, 2 mohr_coulomb).
pub const VR_TRIGGER: u32 = 4;
/// First material strength parameter (material i, strength k: 10 + 3 i + k).
pub const VR_MATERIALS: u32 = 10;
/// First input (zone i: 1000 + i).
pub const VR_INPUTS: u32 = 1000;
/// First scalar output (column k of the output row: 2000 + k).
pub const VR_OUTPUTS: u32 = 2000;
/// First monitor output (monitor m, axis a: 2100 + 3 m + a, also in 2D).
pub const VR_MONITORS: u32 = 2100;
/// First zone output (zone i: `normalDisplacement` 3000 + 2i, `normalVelocity` 3001 + 2i).
pub const VR_ZONE_OUTPUTS: u32 = 3000;

/// `charge.mass` of a parameterised load FMU (`charge.x|y|z` follow at 2–4).
pub const VR_CHARGE_MASS: u32 = 1;
/// `charge.burst` of a parameterised load FMU.
pub const VR_CHARGE_BURST: u32 = 5;

/// First zone damage output (zone i, output k of [`outputs::ZONE_DAMAGE`]: 5000 + 3i + k).
pub const VR_ZONE_DAMAGE: u32 = 5000;

/// Declared minimum of `solver.dtSafety` and `solver.switchRatio`, fractions in (0, 1]: FMI 3.0
/// has no exclusive bound (`min` is inclusive), so a small positive one stands for "> 0" (a
/// scene's own smaller value lowers it to that value). 10⁻³ of the stable step would need a
/// thousand times the subcycles, far beyond any use.
pub const MIN_FRACTION: f64 = 1e-3;

/// Causality of a variable (the subset this FMU uses).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    /// The independent variable `time`.
    Independent,
    /// A parameter (variability fixed).
    Parameter,
    /// An input (continuous, held over a step unless refreshed by intermediate update).
    Input,
    /// An output (continuous, or discrete for the counts; computed when read, once per
    /// communication step).
    Output,
}

/// FMI type of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Type {
    /// `Float64`.
    Float64,
    /// `UInt64`.
    UInt64,
}

pub use crate::outputs::Quantity;

/// Exponents of the SI base units (kg, m, s) of a unit name used by [`Quantity::unit`].
pub fn base_unit(unit: &str) -> [i32; 3] {
    match unit {
        "s" => [0, 0, 1],
        "Pa" => [1, -1, -2],
        "m" => [0, 1, 0],
        "m/s" => [0, 1, -1],
        "kg" => [1, 0, 0],
        "J" => [1, 2, -2],
        "Pa.s" => [1, -1, -1],
        "m3" => [0, 3, 0],
        _ => [0, 0, 0],
    }
}

/// A material strength the FMU exposes as a parameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Strength {
    /// `tresca_strength`.
    Tresca,
    /// `tensile_strength`.
    Tensile,
    /// `shear_strength`.
    Shear,
}

impl Strength {
    const ALL: [Strength; 3] = [Strength::Tresca, Strength::Tensile, Strength::Shear];

    fn suffix(self) -> &'static str {
        match self {
            Strength::Tresca => "trescaStrength",
            Strength::Tensile => "tensileStrength",
            Strength::Shear => "shearStrength",
        }
    }

    fn what(self) -> &'static str {
        match self {
            Strength::Tresca => "Tresca strength (conversion trigger and damage.maxTrescaRatio)",
            Strength::Tensile => "tensile strength of the bonds of the particle packing (and of the rankine and mohr_coulomb conversion triggers)",
            Strength::Shear => "shear strength of the bonds of the particle packing",
        }
    }

    /// The scene's value of this strength for `m`.
    pub fn get(self, m: &crate::scene::Material) -> Option<f64> {
        match self {
            Strength::Tresca => m.tresca_strength,
            Strength::Tensile => m.tensile_strength,
            Strength::Shear => m.shear_strength,
        }
    }

    /// Sets this strength of `m`.
    pub fn set(self, m: &mut crate::scene::Material, v: f64) {
        match self {
            Strength::Tresca => m.tresca_strength = Some(v),
            Strength::Tensile => m.tensile_strength = Some(v),
            Strength::Shear => m.shear_strength = Some(v),
        }
    }
}

/// What a variable is bound to in the model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Binding {
    /// The simulation time.
    Time,
    /// `scene.solver.dt_safety`.
    DtSafety,
    /// `scene.solver.switch_ratio`.
    SwitchRatio,
    /// `scene.fragments.min_particles`.
    MinParticles,
    /// `scene.solver.trigger`, by [`crate::coupling::trigger::Criterion::code`].
    Trigger,
    /// A strength of material `material`.
    Strength {
        /// Index into `scene.materials`.
        material: usize,
        /// Which strength.
        kind: Strength,
    },
    /// The pressure on zone `zone`.
    Pressure {
        /// Index into `scene.zones` (and `World::zones`).
        zone: usize,
    },
    /// `charge.mass` of a parameterised load FMU.
    ChargeMass,
    /// `charge.x|y|z` of a parameterised load FMU.
    ChargePosition {
        /// 0, 1, 2.
        axis: usize,
    },
    /// `charge.burst` of a parameterised load FMU: 0 free air, 1 surface.
    ChargeBurst,
    /// Column `column` of the output row ([`crate::outputs`]).
    Output {
        /// Column.
        column: usize,
    },
}

/// One variable.
#[derive(Clone, Debug, PartialEq)]
pub struct Var {
    /// Value reference.
    pub vr: u32,
    /// Name (structured naming convention).
    pub name: String,
    /// Description for modelDescription.xml.
    pub description: String,
    /// Causality.
    pub causality: Causality,
    /// FMI type.
    pub ty: Type,
    /// Declared type (Float64 only).
    pub quantity: Option<Quantity>,
    /// Start value (parameters, inputs).
    pub start: Option<f64>,
    /// Declared minimum.
    pub min: Option<f64>,
    /// Declared maximum.
    pub max: Option<f64>,
    /// What it is bound to.
    pub binding: Binding,
}

/// The variable table of one scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// The variables, in increasing value reference.
    pub vars: Vec<Var>,
    /// Length of the output row of [`World::outputs`](crate::World::outputs).
    pub row_len: usize,
}

/// A name element in the structured naming convention: the name itself when it is an
/// identifier, else quoted (`'…'`, with `'` and `\` escaped). The convention's q-names allow
/// printable ASCII only, so every other character (`é`, `ü`, a control character) becomes `_`;
/// the descriptions keep the original name.
pub fn element(name: &str) -> String {
    let clean: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_graphic() || c == ' ' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let ident = clean
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && clean.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if ident {
        clean
    } else {
        format!("'{}'", clean.replace('\\', "\\\\").replace('\'', "\\'"))
    }
}

impl Var {
    /// The independent variable `time` (value reference 0), first in every table.
    fn time() -> Var {
        Var {
            vr: VR_TIME,
            name: "time".into(),
            description: "Simulation time".into(),
            causality: Causality::Independent,
            ty: Type::Float64,
            quantity: Some(Quantity::Time),
            start: None,
            min: None,
            max: None,
            binding: Binding::Time,
        }
    }
}

impl Table {
    /// The table of a (validated) scene.
    pub fn new(scene: &Scene) -> Table {
        let mut vars = vec![Var::time()];
        let param =
            |vr, name: String, description: String, ty, quantity, start, min, max, binding| Var {
                vr,
                name,
                description,
                causality: Causality::Parameter,
                ty,
                quantity,
                start: Some(start),
                min,
                max,
                binding,
            };
        vars.push(param(
            VR_DT_SAFETY,
            "solver.dtSafety".into(),
            "Fraction of the stable step the solver takes, in (0, 1]".into(),
            Type::Float64,
            Some(Quantity::Ratio),
            scene.solver.dt_safety,
            Some(MIN_FRACTION.min(scene.solver.dt_safety)),
            Some(1.0),
            Binding::DtSafety,
        ));
        vars.push(param(
            VR_SWITCH_RATIO,
            "solver.switchRatio".into(),
            "Conversion trigger of adaptive bodies: fraction of the strength of solver.trigger's criterion, in (0, 1]"
                .into(),
            Type::Float64,
            Some(Quantity::Ratio),
            scene.solver.switch_ratio,
            Some(MIN_FRACTION.min(scene.solver.switch_ratio)),
            Some(1.0),
            Binding::SwitchRatio,
        ));
        vars.push(param(
            VR_MIN_PARTICLES,
            "fragments.minParticles".into(),
            "Smallest detached piece counted as a fragment, in particles".into(),
            Type::UInt64,
            None,
            scene.fragments.min_particles as f64,
            None,
            None,
            Binding::MinParticles,
        ));
        vars.push(param(
            VR_TRIGGER,
            "solver.trigger".into(),
            "Conversion criterion of adaptive bodies: 0 = tresca (Tresca stress against trescaStrength), 1 = rankine (largest principal stress against tensileStrength), 2 = mohr_coulomb (needs the scene's friction_angle)".into(),
            Type::UInt64,
            None,
            scene.solver.trigger.code() as f64,
            Some(0.0),
            Some((crate::coupling::trigger::Criterion::ALL.len() - 1) as f64),
            Binding::Trigger,
        ));
        for (i, m) in scene.materials.iter().enumerate() {
            for (k, s) in Strength::ALL.iter().enumerate() {
                if let Some(v) = s.get(m) {
                    vars.push(param(
                        VR_MATERIALS + 3 * i as u32 + k as u32,
                        format!("material.{}.{}", element(&m.name), s.suffix()),
                        format!("{} of material {}", capitalise(s.what()), m.name),
                        Type::Float64,
                        Some(Quantity::Stress),
                        v,
                        Some(0.0),
                        None,
                        Binding::Strength {
                            material: i,
                            kind: *s,
                        },
                    ));
                }
            }
        }
        let ambient = scene.scene.ambient();
        for (i, z) in scene.zones.iter().enumerate() {
            vars.push(Var {
                vr: VR_INPUTS + i as u32,
                name: format!("load.{}.pressure", element(&z.name)),
                description: format!(
                    "Gauge pressure on the faces of load zone {} (body {}), >= -{ambient} Pa (suction down to vacuum)",
                    z.name, z.body
                ),
                causality: Causality::Input,
                ty: Type::Float64,
                quantity: Some(Quantity::Pressure),
                start: Some(0.0),
                min: Some(-ambient),
                max: None,
                binding: Binding::Pressure { zone: i },
            });
        }
        for (k, s) in outputs::SCALARS.iter().enumerate() {
            let count = s.kind == outputs::Kind::Count;
            vars.push(Var {
                vr: VR_OUTPUTS + k as u32,
                name: s.name.to_string(),
                description: s.description.to_string(),
                causality: Causality::Output,
                ty: if count { Type::UInt64 } else { Type::Float64 },
                quantity: (!count).then_some(s.quantity),
                start: None,
                min: s.min,
                max: s.max,
                binding: Binding::Output { column: k },
            });
        }
        let dim = scene.scene.dimension;
        for (m, mon) in scene.monitors.iter().enumerate() {
            for a in 0..dim {
                vars.push(Var {
                    vr: VR_MONITORS + 3 * m as u32 + a as u32,
                    name: outputs::monitor_output(&element(&mon.name), a),
                    description: format!(
                        "Displacement along {} of monitor point {} at {:?}",
                        outputs::AXES[a],
                        mon.name,
                        mon.point
                    ),
                    causality: Causality::Output,
                    ty: Type::Float64,
                    quantity: Some(Quantity::Length),
                    start: None,
                    min: None,
                    max: None,
                    binding: Binding::Output {
                        column: outputs::SCALARS.len() + m * dim + a,
                    },
                });
            }
        }
        let zone0 = outputs::SCALARS.len() + scene.monitors.len() * dim;
        for (i, z) in scene.zones.iter().enumerate() {
            for (k, (_, q, d)) in outputs::ZONE_OUTPUTS.iter().enumerate() {
                vars.push(Var {
                    vr: VR_ZONE_OUTPUTS + 2 * i as u32 + k as u32,
                    name: outputs::zone_output(&element(&z.name), k),
                    description: format!(
                        "{d} of the faces of load zone {}, area-weighted, positive along the outward normal (two-way coupling)",
                        z.name
                    ),
                    causality: Causality::Output,
                    ty: Type::Float64,
                    quantity: Some(*q),
                    start: None,
                    min: None,
                    max: None,
                    binding: Binding::Output {
                        column: zone0 + 2 * i + k,
                    },
                });
            }
        }
        let damage0 = zone0 + outputs::ZONE_OUTPUTS.len() * scene.zones.len();
        for (i, z) in scene.zones.iter().enumerate() {
            for (k, (_, q, min, max, d)) in outputs::ZONE_DAMAGE.iter().enumerate() {
                vars.push(Var {
                    vr: VR_ZONE_DAMAGE + 3 * i as u32 + k as u32,
                    name: outputs::zone_damage_output(&element(&z.name), k),
                    description: format!("{d} of load zone {}", z.name),
                    causality: Causality::Output,
                    ty: Type::Float64,
                    quantity: Some(*q),
                    start: None,
                    min: *min,
                    max: *max,
                    binding: Binding::Output {
                        column: damage0 + 3 * i + k,
                    },
                });
            }
        }
        vars.sort_by_key(|v| v.vr);
        let row_len = outputs::row_len(dim, scene.monitors.len(), scene.zones.len());
        Table { vars, row_len }
    }

    /// The table of a load FMU (`demfem package-load`): `time`, and per zone the outputs
    /// `load.<zone>.pressure` (value reference 1000 + i, as the structure FMU's input of the
    /// same name) and `load.<zone>.impulse` (∫p dt, 2000 + i), functions of time only.
    ///
    /// A field made from a charge adds the parameters `charge.mass` (1), `charge.x|y|z`
    /// (2–4) and `charge.burst` (5, UInt64: 0 free air, 1 surface), start values the
    /// packaged charge: the zones' histories are made again from them on leaving
    /// initialization mode.
    pub fn for_load(field: &crate::load::field::LoadField) -> Table {
        let mut vars = vec![Var::time()];
        if let Some(c) = &field.charge {
            let param = |vr, name: &str, description: String, ty, quantity, start, binding| Var {
                vr,
                name: name.into(),
                description,
                causality: Causality::Parameter,
                ty,
                quantity,
                start: Some(start),
                min: None,
                max: None,
                binding,
            };
            vars.push(param(
                VR_CHARGE_MASS,
                "charge.mass",
                "TNT-equivalent mass of the charge, > 0 (kg)".into(),
                Type::Float64,
                Some(Quantity::Mass),
                c.mass,
                Binding::ChargeMass,
            ));
            for a in 0..3 {
                vars.push(param(
                    VR_CHARGE_MASS + 1 + a as u32,
                    ["charge.x", "charge.y", "charge.z"][a],
                    format!(
                        "{} coordinate of the charge centre, outside the structure (m)",
                        outputs::AXES[a]
                    ),
                    Type::Float64,
                    Some(Quantity::Length),
                    c.position[a],
                    Binding::ChargePosition { axis: a },
                ));
            }
            let mut burst = param(
                VR_CHARGE_BURST,
                "charge.burst",
                "Burst type: 0 spherical free-air burst, 1 hemispherical surface burst".into(),
                Type::UInt64,
                None,
                match c.burst {
                    crate::load::blast::Burst::FreeAir => 0.0,
                    crate::load::blast::Burst::Surface => 1.0,
                },
                Binding::ChargeBurst,
            );
            burst.min = Some(0.0);
            burst.max = Some(1.0);
            vars.push(burst);
        }
        let n = field.zones.len();
        for (i, z) in field.zones.iter().enumerate() {
            for (k, (vr, what, q, d)) in [
                (
                    VR_INPUTS,
                    "pressure",
                    Quantity::Pressure,
                    "Blast pressure on load zone",
                ),
                (
                    VR_OUTPUTS,
                    "impulse",
                    Quantity::Impulse,
                    "Impulse (time integral of the pressure since t = 0) on load zone",
                ),
            ]
            .into_iter()
            .enumerate()
            {
                let name = format!("load.{}.{what}", element(&z.name));
                vars.push(Var {
                    vr: vr + i as u32,
                    description: format!("{d} {} ({} terms)", z.name, z.terms.len()),
                    causality: Causality::Output,
                    ty: Type::Float64,
                    quantity: Some(q),
                    start: None,
                    min: Some(0.0),
                    max: None,
                    binding: Binding::Output { column: k * n + i },
                    name,
                });
            }
        }
        vars.sort_by_key(|v| v.vr);
        Table {
            vars,
            row_len: 2 * n,
        }
    }

    /// Checks that the value-reference blocks did not overflow into each other (more than 330
    /// materials or 1000 zones).
    pub fn check(&self) -> Result<(), String> {
        let mut names: Vec<&str> = self.vars.iter().map(|v| v.name.as_str()).collect();
        names.sort_unstable();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            return Err(format!(
                "two variables would be called {}: rename a material, zone or monitor (names that differ only in non-ASCII characters map to the same FMU name)",
                w[0]
            ));
        }
        match self.vars.windows(2).find(|w| w[0].vr == w[1].vr) {
            Some(w) => Err(format!(
                "{} and {} would share value reference {}: the scene has too many materials or load zones for the FMU's value-reference blocks",
                w[0].name, w[1].name, w[0].vr
            )),
            None => Ok(()),
        }
    }

    /// The variable with value reference `vr`.
    pub fn get(&self, vr: u32) -> Option<&Var> {
        self.vars
            .binary_search_by_key(&vr, |v| v.vr)
            .ok()
            .map(|i| &self.vars[i])
    }

    /// Position of `vr` in [`Table::vars`].
    pub fn index(&self, vr: u32) -> Option<usize> {
        self.vars.binary_search_by_key(&vr, |v| v.vr).ok()
    }

    /// The variable called `name`.
    pub fn by_name(&self, name: &str) -> Option<&Var> {
        self.vars.iter().find(|v| v.name == name)
    }

    /// The quantities the variables use, in declaration order.
    pub fn quantities(&self) -> Vec<Quantity> {
        let mut q: Vec<Quantity> = self.vars.iter().filter_map(|v| v.quantity).collect();
        q.sort();
        q.dedup();
        q
    }
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().chain(c).collect(),
        None => String::new(),
    }
}
