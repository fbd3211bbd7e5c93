//! rodflow's scenario runner and developer tasks (`cargo xtask run|check|validate|bench`).
//!
//! The library half holds the tasks, so they can be tested; `main.rs` is the command line. The
//! scenario schema and the run itself are `coupling_scheduler::{scenario, runner}`: `run` and
//! `check` here only present them (tables, progress bar, `summary.json`).

pub mod anchors;
pub mod bench;
pub mod export;
pub mod output;
pub mod run;
pub mod validate;

/// The workspace root (the directory holding the top-level `Cargo.toml`).
pub fn workspace_root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives one level below the workspace root")
        .to_path_buf()
}
