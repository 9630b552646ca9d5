//! Placeholder: see ARCHITECTURE.md; filled in by its issue.

pub mod banded;
