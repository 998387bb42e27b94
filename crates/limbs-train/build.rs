//! Records the commit this crate was built from (`LIMBS_BUILD_REVISION`), so that a run's
//! `command.txt` names the code that trained it, not only the checkout it ran in.

fn main() {
    for path in [
        "../../.git/HEAD",
        "../../.git/refs/heads",
        "../../.git/packed-refs",
    ] {
        println!("cargo:rerun-if-changed={path}");
    }
    let revision = std::process::Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=LIMBS_BUILD_REVISION={revision}");
}
