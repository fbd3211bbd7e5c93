//! TODO(D2)
