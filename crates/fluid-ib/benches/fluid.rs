//! Placeholder replaced in stage 3.
fn main() {}
