//! Typed errors. Every variant names the field, the particle or the step it is about, so the
//! Python layer can turn it into a message a user can act on. The core never panics on bad input
//! and never prints.

use std::fmt;

/// Everything that can go wrong in the core.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// A model (configuration) value is invalid; `field` is its dotted path in the model.
    InvalidModel { field: String, message: String },
    /// The initial or restored particle state is inconsistent (wrong lengths, non-finite values,
    /// a particle outside the box or inside a wall).
    InvalidState { field: String, message: String },
    /// The integration blew up: a non-finite value or a displacement larger than the cell list
    /// allows, at `step`, for the particle with identifier `id`.
    BlowUp { step: u64, id: u32, message: String },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::InvalidModel { field, message } => write!(f, "{field}: {message}"),
            Error::InvalidState { field, message } => write!(f, "{field}: {message}"),
            Error::BlowUp { step, id, message } => {
                write!(f, "blow-up at step {step}, particle {id}: {message}")
            }
        }
    }
}

impl std::error::Error for Error {}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, Error>;

pub(crate) fn invalid_model(field: impl Into<String>, message: impl Into<String>) -> Error {
    Error::InvalidModel {
        field: field.into(),
        message: message.into(),
    }
}

pub(crate) fn invalid_state(field: impl Into<String>, message: impl Into<String>) -> Error {
    Error::InvalidState {
        field: field.into(),
        message: message.into(),
    }
}
