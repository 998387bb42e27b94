//! No code: see this crate's `Cargo.toml`. Depending on it makes a build enable the
//! features the whole workspace's build enables on shared dependencies, so that each
//! dependency is compiled once for every command of the project.
