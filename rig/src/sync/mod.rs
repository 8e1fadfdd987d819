//! Trigger sync (in progress).
