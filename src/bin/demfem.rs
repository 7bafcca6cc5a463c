//! The `demfem` command line: `run` a scene, `check` it, `package` it as an FMU.

use clap::{Parser, Subcommand};
use demfem::scene::Scene;
use std::path::PathBuf;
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
    Run {
        /// The scene file (TOML).
        scene: PathBuf,
        /// Output folder (default: out/<scene name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Threads of the force loops (default: all cores; 1 = serial loops).
        #[arg(long)]
        threads: Option<usize>,
    },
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
    /// Read and validate a scene, build it, and print what it holds.
    Check {
        /// The scene file (TOML).
        scene: PathBuf,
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
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run {
            scene,
            out,
            quiet,
            threads,
        } => {
            let mut sc = match Scene::load(&scene) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            if let Some(n) = threads {
                if n == 0 {
                    eprintln!("error: --threads must be at least 1");
                    return ExitCode::from(2);
                }
                if let Err(e) = rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build_global()
                {
                    eprintln!("error: thread pool: {e}");
                    return ExitCode::from(2);
                }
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
            let res = demfem::run::run(&sc, &out, |t, end| {
                bar.set_position((1000.0 * t / end) as u64);
                bar.set_message(format!("{t:.4e} s"));
            });
            bar.finish_and_clear();
            match res {
                Ok(summary) => {
                    println!(
                        "{}: {} -> {}",
                        sc.scene.name,
                        scene.display(),
                        out.join("series.csv").display()
                    );
                    println!("{summary}");
                    if summary.stopped.is_some() {
                        ExitCode::from(1)
                    } else {
                        ExitCode::SUCCESS
                    }
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(2)
                }
            }
        }
        Command::Bench {
            threads,
            size,
            steps,
            repeats,
        } => {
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
            ExitCode::SUCCESS
        }
        Command::Package {
            scene,
            output,
            cdylib,
        } => {
            let cdylib = match cdylib.map_or_else(demfem::package::find_cdylib, Ok) {
                Ok(p) => p,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            let output = match output {
                Some(o) => o,
                None => match Scene::load(&scene) {
                    Ok(sc) => PathBuf::from("fmu/build").join(format!("{}.fmu", sc.scene.name)),
                    Err(e) => {
                        eprintln!("error: {e}");
                        return ExitCode::from(2);
                    }
                },
            };
            match demfem::package::package(&scene, &output, &cdylib) {
                Ok(p) => {
                    println!(
                        "{} -> {} ({} variables, token {})",
                        scene.display(),
                        p.path.display(),
                        p.variables,
                        p.token
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(2)
                }
            }
        }
        Command::Check { scene } => {
            let sc = match Scene::load(&scene) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            match demfem::scene::build::build(&sc) {
                Ok((w, _)) => {
                    println!(
                        "{}: dimension {}, {} elements, {} particles, {} bonds, {} zones, stable step {:.4e} s",
                        sc.scene.name,
                        w.dim,
                        w.elements(),
                        w.particles(),
                        w.dem.as_ref().map_or(0, |d| d.bonds.len()),
                        w.zones.len(),
                        w.step_size()
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(2)
                }
            }
        }
    }
}
