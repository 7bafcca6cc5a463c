//! A whole CLI run: build the scene's world, advance it output interval by output interval,
//! write `series.csv` and VTK frames, and report a summary. Used by `demfem run` and by tests.

use crate::error::{Error, Result};
use crate::output::{Frames, Series};
use crate::scene::{build, Scene};
use crate::stepper::Stepper;
use std::path::Path;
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
    pub timers: crate::stepper::Timers,
    /// Set when the run stopped early: the error.
    pub stopped: Option<String>,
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
        if let Some(e) = &self.stopped {
            write!(f, "\nSTOPPED          {e}")?;
        }
        Ok(())
    }
}

/// Runs `scene` writing into `out`; `progress(t, end)` is called after every output row.
pub fn run(scene: &Scene, out: &Path, mut progress: impl FnMut(f64, f64)) -> Result<Summary> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let (mut world, _built) = build::build(scene)?;
    let mut series = Series::create(out, &world)?;
    let mut frames = Frames::new(out);
    let end = scene.scene.end_time;
    let dt_out = scene.scene.output_interval;
    let vtk = scene.scene.vtk_interval.unwrap_or(end / 10.0);
    let start = Instant::now();
    let mut stepper = Stepper::new();
    series.row(&world)?;
    if vtk > 0.0 {
        frames.write(&world)?;
    }
    let mut next_vtk = vtk;
    let n_out = (end / dt_out - 1e-9).ceil() as u64;
    let mut worst: f64 = 0.0;
    let mut peak: f64 = 0.0;
    let mut stopped = None;
    let mut substeps = 0u64;
    for k in 1..=n_out {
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
    })
}
