//! Cross-crate end-to-end tests for rodflow live in `tests/tests/`.
