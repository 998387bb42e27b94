//! Nothing to build: the crate's build-dependencies only fix the features of the
//! proc-macro crates compiled for the build host.

fn main() {}
