//! The delivery rule shared by the `.dat` and CSV readers: every good record before a bad one
//! is returned first, the error comes with the next call, and the reader stays stopped after.
use std::path::Path;

use super::error::FormatError;

#[derive(Debug)]
pub(crate) enum ReadState {
    Reading,
    AtEnd,
    /// An error met after some good records of the same call were returned.
    Pending(FormatError),
    Failed,
}

impl ReadState {
    /// Called at the start of each `read_chunk`: `Ok(true)` to read on, `Ok(false)` at the end
    /// of the file, `Err` with the error held back from the previous call, or, when an earlier
    /// error stopped the reader of `path`, an error saying so and where the reader stands
    /// (`unit` `position`: "line 12", "byte 4096").
    pub fn begin(
        &mut self,
        path: &Path,
        unit: &'static str,
        position: u64,
    ) -> Result<bool, FormatError> {
        match std::mem::replace(self, ReadState::Failed) {
            ReadState::Reading => Ok(true),
            ReadState::AtEnd => {
                *self = ReadState::AtEnd;
                Ok(false)
            }
            ReadState::Pending(error) => Err(error),
            ReadState::Failed => Err(FormatError::unusable(
                path,
                format!("reading stopped at an earlier error ({unit} {position})"),
            )),
        }
    }

    /// Stops reading at `error`: returned now if this call delivered nothing, else by the next
    /// call.
    pub fn stop(&mut self, delivered: usize, error: FormatError) -> Result<usize, FormatError> {
        if delivered == 0 {
            *self = ReadState::Failed;
            return Err(error);
        }
        *self = ReadState::Pending(error);
        Ok(delivered)
    }
}
