//! Parameter counts and multiply-adds per limb-step of every network kind at the sizes the
//! shipped configs use: the paper's DGN (4 layers of 64, messages of 32) and the attention
//! kinds (one block of width 64, 2 heads).
//!
//! `cargo run -p limbs-policy --example sizes`

use limbs_policy::{FlatPolicy, PolicyConfig, PolicyKind};
use limbs_sim::OBS_DIM;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let limbs = 6;
    println!("observation length {OBS_DIM}; monolithic over {limbs} limbs; multiply-adds of one forward pass per limb row");
    println!(
        "{:<12} {:>10} {:>14} {:>22}",
        "kind", "parameters", "dense MACs", "attention MACs (n limbs)"
    );
    for kind in PolicyKind::ALL {
        let cfg = if kind.is_attention() {
            PolicyConfig {
                hidden: 64,
                layers: 1,
                heads: 2,
                ..PolicyConfig::default()
            }
        } else {
            PolicyConfig::default()
        };
        let p = FlatPolicy::new(kind, &cfg, OBS_DIM, limbs, 0)?;
        let l = &p.layout;
        let mlp = |n: &limbs_policy::fused::NetLayout| -> usize {
            n.layers.iter().map(|s| s.fan_in * s.fan_out).sum()
        };
        let mut dense = mlp(&l.main) + l.up.as_ref().map_or(0, mlp);
        let mut attn = String::from("-");
        if let Some(a) = &l.attention {
            dense += a.embed.fan_in * a.embed.fan_out;
            for b in &a.blocks {
                for s in [&b.query, &b.key, &b.value, &b.out, &b.ff1, &b.ff2] {
                    dense += s.fan_in * s.fan_out;
                }
            }
            // Scores and the weighted sum of values: 2 · n · width per block and row.
            attn = format!("{} · n", 2 * a.width * a.blocks.len());
        }
        if kind == PolicyKind::Monolithic {
            dense /= limbs;
        }
        println!(
            "{:<12} {:>10} {:>14} {:>22}",
            kind.name(),
            l.len,
            dense,
            attn
        );
    }
    Ok(())
}
