//! rodflow's validation: the [`Check`] record (reference, measured, tolerance) and every
//! validation case of the workspace, by area, for the tests and `cargo xtask validate`.
//!
//! * [`contact`] — REFERENCES.md §A (A1–A5) with contact-hertz's laws and a minimal DEM, and
//!   the E1 replays of LIGGGHTS 3.8.0 trajectories.
//! * [`bonds`] — REFERENCES.md B1–B6 (bond mechanics of dem-bonds).
//! * [`cross`] — X1–X5, end to end through the DEM: bonds, Hertz contacts, walls and gravity
//!   together.
//! * [`fluid`] — REFERENCES.md §C (C1–C7, IB smoothness, a touching sphere pair) with fluid-ib.
//!
//! Each case is a function returning [`Check`]s and each area has an `all()`; [`suites`] lists
//! the areas in report order. The tests assert the cases with [`assert_checks`] (this crate's
//! `tests/` the A, B and C cases; the cross-crate tests of `rodflow-tests` X1–X5) and
//! `cargo xtask validate` tabulates the same `all()` functions into `docs/validation.md` and
//! `target/validation/report.json`. One source of truth: a case cannot pass in the report and
//! fail in the tests or the other way round.
//!
//! The solver crates do not depend on this crate (it depends on them); their own tests use
//! [`Check`] and [`assert_checks`] through a dev-dependency.
//!
//! ```
//! use validation::{Check, Tolerance, assert_checks};
//! let c = Check::new("A1 Hertz impact", "contact time (s)", 1.0e-4, 1.004e-4, Tolerance::Relative(0.01));
//! assert!(c.pass());
//! assert!((c.error() - 0.004).abs() < 1e-12);
//! assert_checks(&[c]);
//! // The suites `cargo xtask validate` runs, in report order.
//! let names: Vec<_> = validation::suites().iter().map(|s| s.name).collect();
//! assert_eq!(names.len(), 5);
//! assert!(names[4].starts_with("coupled"));
//! assert!(names[0].starts_with("contact"));
//! ```

mod check;

pub mod bonds;
pub mod contact;
pub mod coupled;
pub mod cross;
pub mod fluid;

pub use check::{Check, Row, Tolerance, assert_checks};

/// One area's validation suite: a name and the function producing its checks.
#[derive(Debug, Clone, Copy)]
pub struct Suite {
    /// Area name (with the crate it validates), e.g. `"fluid (fluid-ib)"`.
    pub name: &'static str,
    /// Runs all of the area's cases.
    pub run: fn() -> Vec<Check>,
}

/// Every validation suite of the workspace, in dependency order (the order of the report).
pub fn suites() -> Vec<Suite> {
    vec![
        Suite {
            name: "contact (contact-hertz)",
            run: contact::all,
        },
        Suite {
            name: "bonds (dem-bonds)",
            run: bonds::all,
        },
        Suite {
            name: "cross (DEM end to end)",
            run: cross::all,
        },
        Suite {
            name: "fluid (fluid-ib)",
            run: fluid::all,
        },
        Suite {
            name: "coupled (coupling-scheduler)",
            run: coupled::all,
        },
    ]
}
