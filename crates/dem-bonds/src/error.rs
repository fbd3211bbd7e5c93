//! TODO(D1)
