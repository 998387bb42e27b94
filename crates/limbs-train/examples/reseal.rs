//! Writes checkpoints again with the whole-file checksum (`limbs_train::checkpoint::reseal`):
//! the same tensors and metadata, the header now covered. Each file must load as it is; it
//! is replaced atomically, and a file that already has the whole-file checksum is left alone.
//!
//! ```sh
//! cargo run --release -p limbs-train --example reseal -- models/*/*/*/*.safetensors
//! ```

use std::path::Path;

use limbs_train::checkpoint::{reseal, FILE_CHECKSUM};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let paths: Vec<String> = std::env::args().skip(1).collect();
    if paths.is_empty() {
        return Err("usage: reseal CHECKPOINT.safetensors ...".into());
    }
    let (mut resealed, mut kept) = (0, 0);
    for p in &paths {
        let path = Path::new(p);
        let bytes = limbs_sim::files::read_limited(
            path,
            limbs_sim::files::MAX_CHECKPOINT_BYTES,
            "checkpoints",
        )?;
        let (_, header) = safetensors::SafeTensors::read_metadata(&bytes)?;
        let meta: serde_json::Value = header
            .metadata()
            .as_ref()
            .and_then(|m| m.get("limbs"))
            .map(|m| serde_json::from_str(m))
            .transpose()?
            .ok_or_else(|| format!("{p}: not a limbs checkpoint"))?;
        if meta["checksum"]
            .as_str()
            .is_some_and(|c| c.starts_with(FILE_CHECKSUM))
        {
            kept += 1;
            continue;
        }
        let sealed = reseal(&bytes, path)?;
        limbs_sim::files::write_bytes_atomic(path, &sealed)?;
        resealed += 1;
    }
    println!("{resealed} checkpoint(s) resealed, {kept} already had the whole-file checksum");
    Ok(())
}
