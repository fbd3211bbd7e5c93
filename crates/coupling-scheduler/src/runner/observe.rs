//! What a run shows whoever records it: the state at the output instants (frames), the
//! progress samples, the start-up table, and when the schedule says so.
//!
//! The runner decides *when* (the scenario's `output.frames`, `output.samples`); an
//! [`Observer`] decides *what to do* with it (the xtask front-end writes the MCAP run file and
//! the console rows). Nothing here changes the physics: the run takes the same steps with or
//! without an observer.

use dem_bonds::system::DemSystem;
use fluid_ib::FluidSolver;

use super::{CoupledSample, Sample};
use crate::checkpoint::Checkpoint;
use crate::schedule::TimeStepTable;

/// The state at an output instant.
#[derive(Clone, Copy)]
pub struct View<'a> {
    /// Simulated time (s).
    pub time: f64,
    /// Coupling intervals so far (0 in a DEM-only run).
    pub intervals: u64,
    /// The particle system.
    pub dem: &'a DemSystem,
    /// The fluid, in a coupled run.
    pub fluid: Option<&'a FluidSolver>,
}

/// Receives a run's output; every method has a default that does nothing. An `Err` from
/// [`Observer::frame`] ends the run after the current step with status `output-failed` and
/// the message as its diagnosis.
pub trait Observer {
    /// The coupling time-step table at the start of a coupled run (eqs 10–14).
    fn start(&mut self, _table: &TimeStepTable) {}
    /// A progress sample of a DEM-only run.
    fn sample(&mut self, _s: &Sample) {}
    /// A progress sample of a coupled run, after every coupling interval.
    fn coupled_sample(&mut self, _s: &CoupledSample) {}
    /// A frame: the state at an output instant (the start, every `end / output.frames` of
    /// simulated time, and the end).
    fn frame(&mut self, _view: &View<'_>) -> Result<(), String> {
        Ok(())
    }
    /// A checkpoint (`output.checkpoint_every`, and at the end of a run that completed or was
    /// interrupted); an `Err` ends the run as for [`Observer::frame`].
    fn checkpoint(&mut self, _checkpoint: &Checkpoint) -> Result<(), String> {
        Ok(())
    }
}

/// An [`Observer`] that passes DEM-only samples to a closure.
pub struct OnSample<F>(pub F);

impl<F: FnMut(&Sample)> Observer for OnSample<F> {
    fn sample(&mut self, s: &Sample) {
        (self.0)(s)
    }
}

/// An [`Observer`] that passes the start-up table and coupled samples to two closures.
pub struct OnCoupled<S, F>(pub Option<S>, pub F);

impl<S: FnOnce(&TimeStepTable), F: FnMut(&CoupledSample)> Observer for OnCoupled<S, F> {
    fn start(&mut self, table: &TimeStepTable) {
        if let Some(s) = self.0.take() {
            s(table)
        }
    }
    fn coupled_sample(&mut self, s: &CoupledSample) {
        (self.1)(s)
    }
}

/// When the frames fall: at 0, every `end / frames` of simulated time and at the end.
#[derive(Debug, Clone, Copy)]
pub struct FrameClock {
    /// Simulated time between frames (s); infinite with no frames.
    pub every: f64,
    /// Index of the next frame.
    pub next: u64,
}

impl FrameClock {
    /// `frames` frames over `[0, end]` (0: none).
    pub fn new(end: f64, frames: usize) -> Self {
        Self {
            every: if frames == 0 {
                f64::INFINITY
            } else {
                end / frames as f64
            },
            next: 0,
        }
    }

    /// True if no frames are recorded.
    pub fn off(&self) -> bool {
        self.every.is_infinite()
    }

    /// Simulated time of the next frame (s).
    pub fn next_time(&self) -> f64 {
        self.next as f64 * self.every
    }

    /// True (and the clock advanced past `time`) if a frame is due at `time`; a time within
    /// 1e-9 of an interval of the frame time counts as reaching it (rounding of the sum of
    /// steps).
    pub fn due(&mut self, time: f64) -> bool {
        if self.off() || time < self.next_time() - 1e-9 * self.every {
            return false;
        }
        while self.next_time() <= time + 1e-9 * self.every {
            self.next += 1;
        }
        true
    }
}
