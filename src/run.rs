//! A whole CLI run: build the scene's world, advance it output interval by output interval,
//! write `series.csv` and VTK frames, and report a summary. Used by `demfem run` and by tests.

use crate::checkpoint;
use crate::error::{Error, Result};
use crate::output::{Frames, Series};
use crate::scene::{build, Scene};
use crate::step::Stepper;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What a run reports at its end.
#[derive(Clone, Debug)]
pub struct Summary {
    /// Wall time of the time loop (s), I/O included.
    pub wall: Duration,
    /// Subcycles taken.
    pub substeps: u64,
    /// Particles (active at the end).
    pub particles: usize,
    /// Elements (active at the end).
    pub elements: usize,
    /// Touching particle pairs (not bonded) at the last force evaluation.
    pub contacts: usize,
    /// Largest |energy.balanceError| over the output rows whose energy scale is at least 1 % of
    /// its running peak.
    pub worst_balance: f64,
    /// The final energy balance error.
    pub final_balance: f64,
    /// Simulated end time (s).
    pub end_time: f64,
    /// Stage timers.
    pub timers: crate::step::Timers,
    /// Set when the run stopped early: the error.
    pub stopped: Option<String>,
    /// Adaptive runs: the largest first-moment shift of a conversion batch, normalised by the
    /// batch's mass and mean element length, |Δ Σ m x| / (m_batch L_e), and the batch count.
    pub centroid_shift: Option<(f64, usize)>,
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "wall time        {:.3} s", self.wall.as_secs_f64())?;
        writeln!(f, "simulated        {:.6e} s", self.end_time)?;
        writeln!(f, "substeps         {}", self.substeps)?;
        writeln!(f, "particles        {}", self.particles)?;
        writeln!(f, "elements         {}", self.elements)?;
        writeln!(f, "contacts         {}", self.contacts)?;
        writeln!(
            f,
            "energy balance   final {:.3e}, worst {:.3e}",
            self.final_balance, self.worst_balance
        )?;
        let t = &self.timers;
        write!(
            f,
            "stage times      neighbours {:.3} s, fem {:.3} s, dem {:.3} s, coupling {:.3} s, conversion {:.3} s, other {:.3} s",
            t.neighbours.as_secs_f64(),
            t.fem.as_secs_f64(),
            t.dem.as_secs_f64(),
            t.coupling.as_secs_f64(),
            t.conversion.as_secs_f64(),
            t.other.as_secs_f64()
        )?;
        if t.conversion > std::time::Duration::ZERO {
            let c = &t.conversion_parts;
            write!(
                f,
                "\nconversion parts jump forces {:.3} s, convert {:.3} s, neighbours {:.3} s, stable step {:.3} s, faces {:.3} s",
                c.jump.as_secs_f64(),
                c.convert.as_secs_f64(),
                c.neighbours.as_secs_f64(),
                c.spectral.as_secs_f64(),
                c.faces.as_secs_f64()
            )?;
        }
        if let Some((s, n)) = self.centroid_shift {
            write!(
                f,
                "\ncentroid shift   max {s:.3} m_batch·L_e per batch ({n} batches)"
            )?;
        }
        if let Some(e) = &self.stopped {
            write!(f, "\nSTOPPED          {e}")?;
        }
        Ok(())
    }
}

/// Checkpoint and restart settings of a run.
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// Write `out/checkpoint-<time>.ckpt` every this many seconds of simulated time (at the
    /// first output row at or after each multiple).
    pub checkpoint_every: Option<f64>,
    /// Carry on from this checkpoint instead of starting at t = 0.
    pub resume: Option<PathBuf>,
}

/// Runs `scene` writing into `out`; `progress(t, end)` is called after every output row.
pub fn run(scene: &Scene, out: &Path, progress: impl FnMut(f64, f64)) -> Result<Summary> {
    run_with(scene, out, &Options::default(), progress)
}

/// [`run`] with checkpoints and/or a restart.
pub fn run_with(
    scene: &Scene,
    out: &Path,
    opts: &Options,
    mut progress: impl FnMut(f64, f64),
) -> Result<Summary> {
    if let Some(every) = opts.checkpoint_every {
        if !(every.is_finite() && every > 0.0) {
            return Err(Error::Input {
                name: "--checkpoint-every".into(),
                message: format!("expected a finite time > 0 s, got {every}"),
            });
        }
    }
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let identity = match (opts.checkpoint_every, &opts.resume) {
        (None, None) => String::new(),
        _ => checkpoint::scene_identity(scene)?,
    };
    let end = scene.scene.end_time;
    let dt_out = scene.scene.output_interval;
    let vtk = scene.scene.vtk_interval.unwrap_or(end / 10.0);
    let (mut world, mut series, mut frames, first_row, mut next_vtk, mut worst, mut peak) =
        match &opts.resume {
            None => {
                let (world, built) = build::build(scene)?;
                for w in &built.warnings {
                    eprintln!("warning: scene {}: {w}", scene.path.display());
                }
                let mut series = Series::create(out, &world)?;
                let compress = scene.scene.vtk_compression == crate::scene::VtkCompression::Zlib;
                let mut frames = Frames::create(out, compress)?;
                series.row(&world)?;
                if vtk > 0.0 {
                    frames.write(&world)?;
                }
                (world, series, frames, 1, vtk, 0.0f64, 0.0f64)
            }
            Some(file) => {
                let ck = checkpoint::read(file, &identity)?;
                let series = Series::resume(out, &ck.world)?;
                let frames = Frames::resume(out, ck.frames, ck.frame_count)
                    .compressed(scene.scene.vtk_compression == crate::scene::VtkCompression::Zlib);
                (
                    ck.world,
                    series,
                    frames,
                    ck.next_row,
                    ck.next_vtk,
                    ck.worst_balance,
                    ck.peak_scale,
                )
            }
        };
    let start = Instant::now();
    let mut stepper = Stepper::new();
    // The first multiple of the checkpoint interval after the start (or the restart) time.
    let mut next_ck = opts
        .checkpoint_every
        .map(|e| ((world.time / e) * (1.0 + 1e-9)).floor() + 1.0);
    let n_out = (end / dt_out - 1e-9).ceil() as u64;
    let mut stopped = None;
    let mut substeps = world.steps;
    for k in first_row..=n_out {
        let target = (k as f64 * dt_out).min(end);
        let h = target - world.time;
        if h <= 0.0 {
            continue;
        }
        if let Err(e) = stepper.advance(&mut world, h) {
            substeps = world.steps;
            stopped = Some(e.to_string());
            break;
        }
        substeps = world.steps;
        series.row(&world)?;
        // Rows where the energies are still tiny (the first subcycles of a load) say nothing.
        peak = peak.max(world.energy.scale());
        if world.energy.scale() >= 0.01 * peak {
            worst = worst.max(world.energy.balance_error().abs());
        }
        if vtk > 0.0 && world.time >= next_vtk * (1.0 - 1e-9) {
            frames.write(&world)?;
            next_vtk += vtk;
        }
        if let (Some(every), Some(n)) = (opts.checkpoint_every, next_ck.as_mut()) {
            if world.time >= *n * every * (1.0 - 1e-9) && k < n_out {
                let (entries, count) = frames.written();
                let ck = checkpoint::CheckpointRef {
                    world: &world,
                    next_row: k + 1,
                    next_vtk,
                    frames: entries,
                    frame_count: count,
                    worst_balance: worst,
                    peak_scale: peak,
                };
                checkpoint::write(out, &ck, &identity)?;
                while *n * every * (1.0 - 1e-9) <= world.time {
                    *n += 1.0;
                }
            }
        }
        progress(world.time, end);
    }
    Ok(Summary {
        wall: start.elapsed(),
        substeps,
        particles: world.particles(),
        elements: world.elements(),
        contacts: world.dem.as_ref().map_or(0, |d| d.touching()),
        worst_balance: worst,
        final_balance: world.energy.balance_error(),
        end_time: world.time,
        timers: stepper.timers,
        stopped,
        centroid_shift: world.coupling.as_ref().map(|c| {
            let worst = c
                .events
                .iter()
                .filter(|e| e.batch_mass > 0.0 && e.element_size > 0.0)
                .map(|e| e.first_moment_shift / (e.batch_mass * e.element_size))
                .fold(0.0, f64::max);
            (worst, c.events.len())
        }),
    })
}
