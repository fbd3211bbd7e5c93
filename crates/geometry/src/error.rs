//! The geometry's error type and its constructor.

/// Errors in a geometry description; each names the offending field and value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// A field has an invalid value.
    #[error("wall `{wall}`: field `{field}` = {value}: {reason}")]
    InvalidField {
        /// Wall name.
        wall: String,
        /// Field name.
        field: &'static str,
        /// The value as written.
        value: String,
        /// Why it is rejected.
        reason: &'static str,
    },
}

/// A [`GeometryError::InvalidField`] for `wall`'s `field` holding `value`.
pub(crate) fn invalid(
    wall: &str,
    field: &'static str,
    value: impl std::fmt::Debug,
    reason: &'static str,
) -> GeometryError {
    GeometryError::InvalidField {
        wall: wall.to_string(),
        field,
        value: format!("{value:?}"),
        reason,
    }
}
