//! Checkpoint files: the complete state of a run (DEM, fluid, coupler) at one instant between
//! coupling intervals, from which a restarted run continues **bitwise** like the uninterrupted
//! one (see `dem_bonds::system` `snapshot`, `fluid_ib::FluidSnapshot` and
//! [`CouplerSnapshot`] for what each part stores and rebuilds).
//!
//! # File format
//!
//! ```text
//! magic        8 bytes  b"RODFLOWK"
//! version      u32 LE   FORMAT_VERSION
//! length       u64 LE   payload bytes
//! checksum     u64 LE   FNV-1a 64 of the payload
//! payload      postcard encoding of `Checkpoint` (f64 as its 8 IEEE bytes: bit-exact, NaN too)
//! ```
//!
//! [`Checkpoint::write`] writes a temporary file beside the target, syncs it and renames it
//! over the target, so a crash leaves either the old checkpoint or the new one, never half of
//! one. [`Checkpoint::read`] tells a file that is not a checkpoint, one of an unknown format
//! version, and a truncated or corrupt one apart.
//!
//! # Compatibility
//!
//! A checkpoint belongs to one scenario text and one code version. [`scenario_hash`] is a
//! stable hash (FNV-1a 64) of the scenario file's text: **any edit of the scenario file, even
//! of a comment or whitespace, makes its checkpoints incompatible** (restart from the edited
//! scenario from scratch). [`Checkpoint::check_compatible`] refuses a checkpoint of another
//! scenario or another code version with a message naming both.
//!
//! # Restoring
//!
//! Build the run from the scenario exactly as for a fresh start (the same DEM system, the same
//! coupler from `flow.build`), then [`Checkpoint::restore_dem`] or
//! [`Checkpoint::restore_coupler`] replaces the evolving state. Take checkpoints only between
//! coupling intervals (after [`Coupler::step`] returned, e.g. in the `run_until` callback).

use std::io::Write;
use std::path::{Path, PathBuf};

use dem_bonds::{DemSnapshot, DemSystem};
use fluid_ib::FluidSnapshot;
use serde::{Deserialize, Serialize};

use crate::adapters::{DemSide, FluidIbSide};
use crate::coupler::{Coupler, CouplerSnapshot};

/// First bytes of every checkpoint file.
pub const MAGIC: [u8; 8] = *b"RODFLOWK";

/// The format version this code writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// Bytes before the payload: magic, version, length, checksum.
const HEADER_BYTES: usize = 8 + 4 + 8 + 8;

/// The code version recorded in checkpoints written by this build (the crate version).
pub const CODE_VERSION: &str = env!("CARGO_PKG_VERSION");

/// FNV-1a 64 of `bytes` (stable across runs, platforms and Rust versions).
fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// Stable hash of a scenario's text (FNV-1a 64 of its UTF-8 bytes). Any edit of the text —
/// a value, a comment, whitespace — changes it, and so makes the checkpoints written for the
/// old text incompatible ([`Checkpoint::check_compatible`]).
pub fn scenario_hash(text: &str) -> u64 {
    fnv1a64(text.as_bytes())
}

/// Errors of writing, reading, checking and restoring checkpoints.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file system refused (open, write, sync, rename).
    #[error("checkpoint {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file does not start with the checkpoint magic.
    #[error("{path} is not a rodflow checkpoint (it does not start with the checkpoint magic)")]
    NotACheckpoint {
        /// The file.
        path: PathBuf,
    },
    /// The file is a checkpoint of a format version this code does not read.
    #[error(
        "checkpoint {path}: unknown format version {found} (this code reads version {supported})"
    )]
    UnknownVersion {
        /// The file.
        path: PathBuf,
        /// Version in the file.
        found: u32,
        /// Version this code reads.
        supported: u32,
    },
    /// The file is truncated or its payload is damaged.
    #[error("checkpoint {path} is truncated or corrupt: {reason}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong (length, checksum, decoding).
        reason: String,
    },
    /// The state could not be encoded.
    #[error("checkpoint could not be encoded: {0}")]
    Encode(String),
    /// The checkpoint was written for another scenario text.
    #[error(
        "checkpoint of scenario `{checkpoint_name}` (hash {checkpoint_hash:016x}) does not belong \
         to this scenario (hash {scenario_hash:016x}): the scenario file differs from the one the \
         checkpoint was written for (any edit makes its checkpoints incompatible)"
    )]
    ScenarioMismatch {
        /// Scenario name recorded in the checkpoint.
        checkpoint_name: String,
        /// Scenario hash recorded in the checkpoint.
        checkpoint_hash: u64,
        /// Hash of the scenario being run.
        scenario_hash: u64,
    },
    /// The checkpoint was written by another code version.
    #[error(
        "checkpoint written by code version {checkpoint}, this is {running}: a restart is \
         bitwise only with the same code"
    )]
    CodeVersionMismatch {
        /// Version recorded in the checkpoint.
        checkpoint: String,
        /// Version running now.
        running: String,
    },
    /// A part of the checkpoint does not fit the run it is restored into.
    #[error("checkpoint does not fit the run: {part}: {message}")]
    Restore {
        /// `dem`, `fluid` or `coupler`.
        part: &'static str,
        /// The part's own error.
        message: String,
    },
}

/// What a checkpoint is of: format, code, scenario and the instant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointHeader {
    /// [`FORMAT_VERSION`] at writing.
    pub format_version: u32,
    /// Code version that wrote it ([`CODE_VERSION`] unless the caller gave another).
    pub code_version: String,
    /// Scenario name (for messages).
    pub scenario_name: String,
    /// [`scenario_hash`] of the scenario text.
    pub scenario_hash: u64,
    /// Simulated time (s).
    pub time: f64,
    /// DEM steps taken.
    pub dem_steps: u64,
    /// Coupling intervals done (0 for a DEM-only run).
    pub intervals: u64,
}

/// The complete state of a run at one instant between coupling intervals.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// What it is of.
    pub header: CheckpointHeader,
    /// The DEM system.
    pub dem: DemSnapshot,
    /// The fluid solver (coupled runs).
    pub fluid: Option<FluidSnapshot>,
    /// The coupler's own state (coupled runs).
    pub coupler: Option<CouplerSnapshot>,
}

impl Checkpoint {
    /// The checkpoint of a DEM-only run.
    pub fn of_dem(system: &DemSystem, scenario_name: &str, scenario_hash: u64) -> Self {
        Self {
            header: CheckpointHeader {
                format_version: FORMAT_VERSION,
                code_version: CODE_VERSION.to_string(),
                scenario_name: scenario_name.to_string(),
                scenario_hash,
                time: system.time(),
                dem_steps: system.step_count(),
                intervals: 0,
            },
            dem: system.snapshot(),
            fluid: None,
            coupler: None,
        }
    }

    /// The checkpoint of a coupled run (take it between coupling intervals).
    pub fn of_coupler(
        coupler: &Coupler<FluidIbSide, DemSide>,
        scenario_name: &str,
        scenario_hash: u64,
    ) -> Self {
        let sys = coupler.particles().system();
        let mut c = Self::of_dem(sys, scenario_name, scenario_hash);
        c.header.intervals = coupler.steps();
        c.fluid = Some(coupler.fluid().solver().snapshot());
        c.coupler = Some(coupler.snapshot_state());
        c
    }

    /// [`Checkpoint::of_coupler`] after refreshing the fluid's solver setups
    /// ([`fluid_ib::FluidSolver::snapshot_for_restart`]): the run going on from here and a run
    /// restored from the checkpoint continue bit for bit also with a reused multigrid
    /// hierarchy. The refresh changes the going-on run at solver tolerance only.
    pub fn of_coupler_for_restart(
        coupler: &mut Coupler<FluidIbSide, DemSide>,
        scenario_name: &str,
        scenario_hash: u64,
    ) -> Result<Self, CheckpointError> {
        let fluid = coupler
            .fluid_mut()
            .solver_mut()
            .snapshot_for_restart()
            .map_err(|e| CheckpointError::Restore {
                part: "fluid",
                message: e.to_string(),
            })?;
        let mut c = Self::of_coupler(coupler, scenario_name, scenario_hash);
        c.fluid = Some(fluid);
        Ok(c)
    }

    /// Restores the DEM state into `system`, built from the same scenario as the saved one.
    pub fn restore_dem(&self, system: &mut DemSystem) -> Result<(), CheckpointError> {
        system
            .restore(&self.dem)
            .map_err(|e| CheckpointError::Restore {
                part: "dem",
                message: e.to_string(),
            })
    }

    /// Restores DEM, fluid and coupler into `coupler`, built from the same scenario as the
    /// saved one (`flow.build`). On an error of the fluid or coupler part the coupler is
    /// unusable: build it again.
    pub fn restore_coupler(
        &self,
        coupler: &mut Coupler<FluidIbSide, DemSide>,
    ) -> Result<(), CheckpointError> {
        let missing = |part: &'static str| CheckpointError::Restore {
            part,
            message: "the checkpoint is of a DEM-only run (no fluid and coupler state)".into(),
        };
        let fluid = self.fluid.as_ref().ok_or_else(|| missing("fluid"))?;
        let state = self.coupler.as_ref().ok_or_else(|| missing("coupler"))?;
        self.restore_dem(coupler.particles_mut().system_mut())?;
        coupler
            .fluid_mut()
            .solver_mut()
            .restore(fluid)
            .map_err(|e| CheckpointError::Restore {
                part: "fluid",
                message: e.to_string(),
            })?;
        coupler
            .restore_state(state)
            .map_err(|e| CheckpointError::Restore {
                part: "coupler",
                message: e.to_string(),
            })
    }

    /// Refuses a checkpoint of another scenario text or another code version, naming both.
    pub fn check_compatible(
        &self,
        scenario_hash: u64,
        code_version: &str,
    ) -> Result<(), CheckpointError> {
        if self.header.scenario_hash != scenario_hash {
            return Err(CheckpointError::ScenarioMismatch {
                checkpoint_name: self.header.scenario_name.clone(),
                checkpoint_hash: self.header.scenario_hash,
                scenario_hash,
            });
        }
        if self.header.code_version != code_version {
            return Err(CheckpointError::CodeVersionMismatch {
                checkpoint: self.header.code_version.clone(),
                running: code_version.to_string(),
            });
        }
        Ok(())
    }

    /// The file's bytes: header (magic, version, length, checksum) and payload.
    pub fn to_bytes(&self) -> Result<Vec<u8>, CheckpointError> {
        let payload =
            postcard::to_stdvec(self).map_err(|e| CheckpointError::Encode(e.to_string()))?;
        let mut out = Vec::with_capacity(HEADER_BYTES + payload.len());
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&fnv1a64(&payload).to_le_bytes());
        out.extend_from_slice(&payload);
        Ok(out)
    }

    /// Decodes the bytes of a checkpoint file (`path` names it in errors).
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, CheckpointError> {
        let path = path.to_path_buf();
        let corrupt = |reason: String| CheckpointError::Corrupt {
            path: path.clone(),
            reason,
        };
        if bytes.len() < MAGIC.len() {
            if !bytes.is_empty() && MAGIC.starts_with(bytes) {
                return Err(corrupt(format!(
                    "{} bytes, shorter than the {HEADER_BYTES}-byte header",
                    bytes.len()
                )));
            }
            return Err(CheckpointError::NotACheckpoint { path });
        }
        if bytes[..MAGIC.len()] != MAGIC {
            return Err(CheckpointError::NotACheckpoint { path });
        }
        if bytes.len() < HEADER_BYTES {
            return Err(corrupt(format!(
                "{} bytes, shorter than the {HEADER_BYTES}-byte header",
                bytes.len()
            )));
        }
        let u32_at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().expect("4 bytes"));
        let u64_at = |o: usize| u64::from_le_bytes(bytes[o..o + 8].try_into().expect("8 bytes"));
        let version = u32_at(8);
        if version != FORMAT_VERSION {
            return Err(CheckpointError::UnknownVersion {
                path,
                found: version,
                supported: FORMAT_VERSION,
            });
        }
        let (length, checksum) = (u64_at(12), u64_at(20));
        let payload = &bytes[HEADER_BYTES..];
        if payload.len() as u64 != length {
            return Err(corrupt(format!(
                "the header announces a payload of {length} bytes, the file has {}{}",
                payload.len(),
                if (payload.len() as u64) < length {
                    " (truncated)"
                } else {
                    " (trailing bytes)"
                }
            )));
        }
        let sum = fnv1a64(payload);
        if sum != checksum {
            return Err(corrupt(format!(
                "payload checksum {sum:016x} differs from the recorded {checksum:016x}"
            )));
        }
        let c: Checkpoint =
            postcard::from_bytes(payload).map_err(|e| corrupt(format!("decoding: {e}")))?;
        if c.header.format_version != version {
            return Err(corrupt(format!(
                "payload format version {} differs from the header's {version}",
                c.header.format_version
            )));
        }
        Ok(c)
    }

    /// Writes the checkpoint to `path` atomically: a temporary file in the same directory,
    /// synced, then renamed over `path`.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<(), CheckpointError> {
        let path = path.as_ref();
        let bytes = self.to_bytes()?;
        let io = |source| CheckpointError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut name = path
            .file_name()
            .map(|n| n.to_os_string())
            .unwrap_or_else(|| "checkpoint".into());
        name.push(format!(".tmp{}", std::process::id()));
        let tmp = path.with_file_name(name);
        let result = (|| {
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(&bytes)?;
            f.sync_all()?;
            drop(f);
            std::fs::rename(&tmp, path)
        })();
        if let Err(e) = result {
            let _ = std::fs::remove_file(&tmp);
            return Err(io(e));
        }
        // Make the rename durable where the platform allows syncing a directory.
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty())
            && let Ok(d) = std::fs::File::open(dir)
        {
            let _ = d.sync_all();
        }
        Ok(())
    }

    /// Reads and checks a checkpoint file (magic, version, length, checksum, decoding).
    pub fn read(path: impl AsRef<Path>) -> Result<Self, CheckpointError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_bytes(&bytes, path)
    }
}
