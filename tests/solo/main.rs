//! Integration tests that need a process to themselves, so a second test
//! binary (`cargo test --test solo`): the metrics recorder is process-global,
//! and the admin listener's `/metrics` tests count calls exactly, which the
//! servers of the other tests (in `tests/it/`) would disturb.
//!
//! It shares the harness of `tests/it/` (`tests/it/util.rs`).

#[allow(dead_code)] // the harness serves both binaries; this one uses a part
#[path = "../it/util.rs"]
mod util;

mod observability;
