//! Cross-crate end-to-end tests of rodflow's DEM (test-only crate: no library items).
//!
//! `tests/*.rs` assert the cases X1–X5 of `validation::cross` — bonds, Hertz contacts, walls
//! and gravity together, each against a closed-form reference — with
//! `validation::assert_checks`; `cargo xtask validate` tabulates the same functions, so a
//! case cannot pass in the report and fail here. A new end-to-end case goes in
//! `crates/validation/src/cross/` (listed in `validation::cross::all`) and its test here.
//!
//! ```
//! // The cases asserted here are the `cross` suite of `cargo xtask validate`.
//! let names: Vec<_> = validation::suites().iter().map(|s| s.name).collect();
//! assert!(names.contains(&"cross (DEM end to end)"));
//! ```
