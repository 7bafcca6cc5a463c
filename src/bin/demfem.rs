//! The `demfem` command line: `run` a scene, `check` it, `package` it as an FMU.

use clap::{Parser, Subcommand};
use demfem::scene::Scene;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "demfem",
    version,
    about = "Adaptive DEM/FEM blast fragmentation solver"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene: writes DIR/series.csv and VTK frames, prints a summary.
    Run(RunArgs),
    /// Measure throughput of whole subcycles on synthetic scenes.
    Bench {
        /// Threads (1 = serial force loops).
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Linear resolution (tets: size³·6; particles ≈ 0.75·size³·…).
        #[arg(long, default_value_t = 24)]
        size: usize,
        /// Subcycles per measurement.
        #[arg(long, default_value_t = 20)]
        steps: usize,
        /// Measurements (the median is reported).
        #[arg(long, default_value_t = 3)]
        repeats: usize,
    },
    /// Build the load FMU of a scene: outputs load.<zone>.pressure from a charge
    /// (Kingery-Bulmash) or from a gauge CSV (x, y, z, t, p).
    PackageLoad {
        /// The scene file (TOML) whose zones are loaded.
        scene: PathBuf,
        /// TNT-equivalent charge mass (kg).
        #[arg(long, required_unless_present = "gauges")]
        charge: Option<f64>,
        /// Charge centre X,Y[,Z] (m).
        #[arg(
            long,
            value_delimiter = ',',
            allow_hyphen_values = true,
            required_unless_present = "gauges"
        )]
        position: Option<Vec<f64>>,
        /// Hemispherical surface burst (default: free air).
        #[arg(long)]
        surface: bool,
        /// Pressure histories at gauge points (CSV with columns x, y, z, t, p) instead of a charge.
        #[arg(long, conflicts_with_all = ["charge", "position", "surface"])]
        gauges: Option<PathBuf>,
        /// How a zone gets one history: area (area-weighted sum over its faces) or nearest (face nearest the charge).
        #[arg(long, default_value = "area")]
        zone_rule: String,
        /// How gauges map onto a zone's area centroid: idw (inverse distance squared) or nearest.
        #[arg(long, default_value = "idw")]
        gauge_rule: String,
        /// Clamp out-of-range scaled distances to the fits' limits (with a warning) instead of failing.
        #[arg(long)]
        clamp: bool,
        /// A zone whose peak over the end time stays below this (Pa) is warned about.
        #[arg(long, default_value_t = demfem::load::field::PEAK_FLOOR)]
        min_peak: f64,
        /// Refuse (exit 2) a load that arrives after the end time or peaks below --min-peak.
        #[arg(long)]
        strict: bool,
        /// Also write the field (TOML) here.
        #[arg(long)]
        field: Option<PathBuf>,
        /// The FMU to write.
        #[arg(short, long)]
        output: PathBuf,
        /// The cdylib to ship (default: $DEMFEM_CDYLIB, else libdemfem.so next to this program).
        #[arg(long)]
        cdylib: Option<PathBuf>,
    },
    /// Read and validate a scene, build it, and print what it holds.
    Check {
        /// The scene file (TOML).
        scene: PathBuf,
        /// Print one JSON object instead (name, dimension, elements, particles, bonds, zones,
        /// monitors, stable_step: the stable step before the safety factor, dt: the step the
        /// solver takes, mass, memory_estimate in bytes, bodies with name, method and material).
        #[arg(long)]
        json: bool,
        /// Refuse a scene whose memory estimate exceeds BYTES (default: MemAvailable).
        #[arg(long, value_name = "BYTES")]
        max_memory: Option<u64>,
    },
    /// Build the FMI 3.0 Co-Simulation FMU of a scene.
    Package {
        /// The scene file (TOML).
        scene: PathBuf,
        /// The FMU to write (default: fmu/build/<scene name>.fmu).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// The cdylib to ship (default: $DEMFEM_CDYLIB, else libdemfem.so next to this program).
        #[arg(long)]
        cdylib: Option<PathBuf>,
        /// Ship binaries for these FMI platforms (comma-separated folders such as
        /// x86_64-linux,x86_64-windows, or all), each from target/<triple>/release/ or
        /// $DEMFEM_CDYLIB_<FOLDER>; default: the host's only.
        #[arg(long)]
        platforms: Option<String>,
    },
}

// The arguments of `demfem run` (its help text is the `Run` variant's).
#[derive(clap::Args)]
struct RunArgs {
    /// The scene file (TOML).
    scene: PathBuf,
    /// Output folder (default: out/<scene name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Resolution factor: generator cell counts × N, particle radii ÷ N.
    #[arg(long, default_value_t = 1)]
    refine: usize,
    /// Write DIR/checkpoint-<time>.ckpt every T seconds of simulated time.
    #[arg(long, value_name = "T")]
    checkpoint_every: Option<f64>,
    /// Carry on from a checkpoint written by --checkpoint-every.
    #[arg(long, value_name = "FILE")]
    resume: Option<PathBuf>,
    /// Threads of the force loops (default: all cores; 1 = serial loops).
    #[arg(long)]
    threads: Option<usize>,
    /// Refuse a scene whose memory estimate exceeds BYTES (default: MemAvailable).
    #[arg(long, value_name = "BYTES")]
    max_memory: Option<u64>,
}

/// What a subcommand ends with: its exit code, or the error that `main` prints (exit code 2).
type Outcome = Result<ExitCode, String>;

fn main() -> ExitCode {
    let outcome = match Cli::parse().command {
        Command::Run(args) => run(args),
        Command::Bench {
            threads,
            size,
            steps,
            repeats,
        } => bench(threads, size, steps, repeats),
        Command::Package {
            scene,
            output,
            cdylib,
            platforms,
        } => package(&scene, output, cdylib, platforms),
        Command::PackageLoad {
            scene,
            charge,
            position,
            surface,
            gauges,
            zone_rule,
            gauge_rule,
            clamp,
            min_peak,
            strict,
            field,
            output,
            cdylib,
        } => package_load(
            &scene,
            charge,
            position,
            surface,
            gauges,
            &zone_rule,
            &gauge_rule,
            clamp,
            (min_peak, strict),
            field,
            &output,
            cdylib,
        )
        .map(|()| ExitCode::SUCCESS),
        Command::Check {
            scene,
            json,
            max_memory,
        } => set_max_memory(max_memory).and_then(|()| check(&scene, json)),
    };
    outcome.unwrap_or_else(|e| {
        eprintln!("error: {e}");
        ExitCode::from(2)
    })
}

/// `demfem run`: exit code 1 when the run stopped early (the summary says why).
fn run(args: RunArgs) -> Outcome {
    let RunArgs {
        scene,
        out,
        quiet,
        refine,
        checkpoint_every,
        resume,
        threads,
        max_memory,
    } = args;
    set_max_memory(max_memory)?;
    let scene = scene.as_path();
    let mut sc = Scene::load(scene)
        .and_then(|s| s.refined(refine))
        .map_err(|e| e.to_string())?;
    if let Some(n) = threads {
        if n == 0 {
            return Err("--threads must be at least 1".into());
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| format!("thread pool: {e}"))?;
        sc.solver.parallel = sc.solver.parallel && n > 1;
    }
    let out = out.unwrap_or_else(|| PathBuf::from("out").join(&sc.scene.name));
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(1000);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {percent:>3}% t = {msg} [{elapsed_precise} < {eta_precise}]",
            )
            .expect("valid template"),
        );
        b
    };
    let resuming = resume.clone();
    let opts = demfem::run::Options {
        checkpoint_every,
        resume,
    };
    // A checkpoint passes its checksum and scene identity, but one forged on purpose
    // could still hold indices the solver trips on: that is a refused input, not a
    // crash.
    let res = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        demfem::run::run_with(&sc, &out, &opts, |t, end| {
            bar.set_position((1000.0 * t / end) as u64);
            bar.set_message(format!("{t:.4e} s"));
        })
    }))
    .unwrap_or_else(|p| {
        let why = p
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| p.downcast_ref::<&str>().copied())
            .unwrap_or("internal error");
        Err(demfem::Error::Input {
            name: resuming.map_or_else(|| "run".into(), |f| format!("--resume {}", f.display())),
            message: format!("the run failed on an inconsistent state: {why}"),
        })
    });
    bar.finish_and_clear();
    let summary = res.map_err(|e| e.to_string())?;
    println!(
        "{}: {} -> {}",
        sc.scene.name,
        scene.display(),
        out.join("series.csv").display()
    );
    println!("{summary}");
    if let Some(why) = &summary.stopped {
        eprintln!("stopped early (exit code 1): {why}");
    }
    Ok(if summary.stopped.is_some() {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

/// `--max-memory BYTES`: the limit the scene's memory estimate is checked against.
fn set_max_memory(bytes: Option<u64>) -> Result<(), String> {
    match bytes {
        Some(0) => Err("--max-memory: expected a number of bytes > 0, got 0".into()),
        Some(b) => {
            demfem::scene::memory::set_max_memory(b);
            Ok(())
        }
        None => Ok(()),
    }
}

/// `demfem bench`.
fn bench(threads: usize, size: usize, steps: usize, repeats: usize) -> Outcome {
    println!(
        "{:<30} {:>10} {:>8} {:>14}",
        "case", "entities", "steps", "per second"
    );
    for c in demfem::bench::run(size, threads, steps, repeats) {
        println!(
            "{:<30} {:>10} {:>8} {:>14.4e}",
            c.name, c.entities, c.steps, c.rate
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// `demfem package`.
fn package(
    scene: &Path,
    output: Option<PathBuf>,
    cdylib: Option<PathBuf>,
    platforms: Option<String>,
) -> Outcome {
    let binaries = match platforms {
        Some(list) => demfem::package::parse_platforms(&list).and_then(|ps| {
            ps.into_iter()
                .map(|p| Ok((p, demfem::package::find_cdylib_for(p)?)))
                .collect()
        }),
        None => demfem::package::host().and_then(|h| {
            Ok(vec![(
                h,
                cdylib.map_or_else(demfem::package::find_cdylib, Ok)?,
            )])
        }),
    }
    .map_err(|e| e.to_string())?;
    let output = match output {
        Some(o) => o,
        None => {
            let sc = Scene::load(scene).map_err(|e| e.to_string())?;
            PathBuf::from("fmu/build").join(format!("{}.fmu", sc.scene.name))
        }
    };
    let p = demfem::package::package_for(scene, &output, &binaries).map_err(|e| e.to_string())?;
    println!(
        "{} -> {} ({} variables, token {})",
        scene.display(),
        p.path.display(),
        p.variables,
        p.token
    );
    Ok(ExitCode::SUCCESS)
}

/// What `demfem check --json` prints: one JSON object.
#[derive(serde::Serialize)]
struct CheckReport {
    name: String,
    dimension: usize,
    elements: usize,
    particles: usize,
    bonds: usize,
    zones: Vec<String>,
    monitors: Vec<String>,
    /// Stable step before the safety factor (s).
    stable_step: f64,
    /// The step the solver takes (s): the safety factor times the stable step, or solver.dt.
    dt: f64,
    /// Nodal masses and integrated particles (kg; per thickness in 2D).
    mass: f64,
    /// Estimated memory of the world (bytes; adaptive packings counted whole).
    memory_estimate: f64,
    bodies: Vec<CheckBody>,
}

/// A body of [`CheckReport`].
#[derive(serde::Serialize)]
struct CheckBody {
    name: String,
    method: demfem::scene::Method,
    material: String,
}

/// `demfem check`: reads, validates and builds a scene, prints one line (or one JSON object)
/// about what it holds.
fn check(scene: &Path, json: bool) -> Outcome {
    let sc = Scene::load(scene).map_err(|e| e.to_string())?;
    let memory = demfem::scene::memory::estimate(&sc).map_err(|e| e.to_string())?;
    let (w, built) = demfem::scene::build::build(&sc).map_err(|e| e.to_string())?;
    for warning in &built.warnings {
        eprintln!("warning: scene {}: {warning}", sc.path.display());
    }
    // Mass of the model: nodal masses (dormant packings' carriers included)
    // and integrated particles (kg; per thickness in 2D).
    let mass = w.fem.as_ref().map_or(0.0, |f| f.mass.iter().sum::<f64>())
        + w.dem.as_ref().map_or(0.0, |d| {
            (0..d.len())
                .filter(|&p| d.active[p] && !d.slave[p])
                .map(|p| d.mass[p])
                .sum::<f64>()
        });
    let bonds = w.dem.as_ref().map_or(0, |d| d.bonds.len());
    if json {
        let report = CheckReport {
            name: sc.scene.name.clone(),
            dimension: w.dim,
            elements: w.elements(),
            particles: w.particles(),
            bonds,
            zones: w.zones.iter().map(|z| z.name.clone()).collect(),
            monitors: w.monitors.iter().map(|m| m.name.clone()).collect(),
            stable_step: w.stable_dt_raw(),
            dt: w.step_size(),
            mass,
            memory_estimate: memory.bytes,
            bodies: sc
                .bodies
                .iter()
                .map(|b| CheckBody {
                    name: b.name.clone(),
                    method: b.method,
                    material: b.material.clone(),
                })
                .collect(),
        };
        let text = serde_json::to_string(&report).map_err(|e| e.to_string())?;
        println!("{text}");
        return Ok(ExitCode::SUCCESS);
    }
    let stable = w.stable_dt_raw();
    let step = w.step_size();
    let chosen = match sc.solver.dt {
        Some(_) if step > stable => format!("solver.dt, {:.3}× the stable step", step / stable),
        Some(_) => "solver.dt".to_string(),
        None => format!("solver.dt_safety = {}", sc.solver.dt_safety),
    };
    println!(
        "{}: dimension {}, {} elements, {} particles, {} bonds, {} zones, stable step {:.4e} s, step {:.4e} s ({chosen}), mass {:.6e} kg, memory estimate {:.3e} bytes",
        sc.scene.name,
        w.dim,
        w.elements(),
        w.particles(),
        bonds,
        w.zones.len(),
        stable,
        step,
        mass,
        memory.bytes
    );
    Ok(ExitCode::SUCCESS)
}

/// `demfem package-load`.
#[allow(clippy::too_many_arguments)]
fn package_load(
    scene: &Path,
    charge: Option<f64>,
    position: Option<Vec<f64>>,
    surface: bool,
    gauges: Option<PathBuf>,
    zone_rule: &str,
    gauge_rule: &str,
    clamp: bool,
    (min_peak, strict): (f64, bool),
    field_out: Option<PathBuf>,
    output: &Path,
    cdylib: Option<PathBuf>,
) -> Result<(), String> {
    use demfem::load::blast::{Burst, Charge, RangePolicy};
    use demfem::load::field::{self, FieldSource, GaugeRule, ZoneRule};
    let sc = Scene::load(scene).map_err(|e| e.to_string())?;
    let source = match gauges {
        Some(g) => {
            let text = std::fs::read_to_string(&g).map_err(|e| format!("{}: {e}", g.display()))?;
            let what = g.display().to_string();
            let rule = match gauge_rule {
                "idw" => GaugeRule::InverseDistance,
                "nearest" => GaugeRule::Nearest,
                r => return Err(format!("--gauge-rule: expected idw or nearest, got {r:?}")),
            };
            FieldSource::Gauges(field::parse_gauges(&text, &what)?, rule, what)
        }
        None => {
            let mass = charge.ok_or("--charge MASS_KG is required without --gauges")?;
            let p = position.ok_or("--position X,Y[,Z] is required without --gauges")?;
            if !(2..=3).contains(&p.len()) || p.iter().any(|x| !x.is_finite()) {
                return Err(format!(
                    "--position: expected X,Y or X,Y,Z, finite, got {p:?}"
                ));
            }
            let rule = match zone_rule {
                "area" => ZoneRule::Area,
                "nearest" => ZoneRule::Nearest,
                r => return Err(format!("--zone-rule: expected area or nearest, got {r:?}")),
            };
            FieldSource::Charge(
                Charge {
                    mass,
                    position: nalgebra::Vector3::new(p[0], p[1], p.get(2).copied().unwrap_or(0.0)),
                    burst: if surface {
                        Burst::Surface
                    } else {
                        Burst::FreeAir
                    },
                },
                rule,
                if clamp {
                    RangePolicy::Clamp
                } else {
                    RangePolicy::Error
                },
            )
        }
    };
    let (f, warnings) = field::for_scene(&sc, &source).map_err(|e| e.to_string())?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    demfem::load::field::report_weak_load(&f, min_peak, strict)?;
    if let Some(p) = field_out {
        std::fs::write(&p, f.to_toml()?).map_err(|e| format!("{}: {e}", p.display()))?;
    }
    let cdylib = cdylib
        .map_or_else(demfem::package::find_cdylib, Ok)
        .map_err(|e| e.to_string())?;
    let p = demfem::package::package_load(&f, output, &cdylib).map_err(|e| e.to_string())?;
    println!(
        "{} -> {} (load FMU, {} zones: {}; token {})",
        scene.display(),
        p.path.display(),
        f.zones.len(),
        f.zones
            .iter()
            .map(|z| format!(
                "{} peak {:.4e} Pa, impulse {:.4e} Pa s",
                z.name,
                z.sampled_peak(f.end_time, 20000),
                z.impulse(f.end_time)
            ))
            .collect::<Vec<_>>()
            .join("; "),
        p.token
    );
    Ok(())
}
