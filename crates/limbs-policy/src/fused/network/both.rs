//! `dgn-both`: messages both ways, as in SMP: a bottom-up pass of a message network, then a
//! top-down pass of the action network that also receives the children's bottom-up messages.

use super::*;

/// The DGN both ways: the message network leaves first, then the action network roots first.
pub(crate) struct BothWays;

impl NetworkKind for BothWays {
    fn widths(
        &self,
        cfg: &PolicyConfig,
        obs_dim: usize,
        _num_limbs: usize,
    ) -> (Vec<usize>, Option<Vec<usize>>) {
        let m = cfg.message_dim;
        (
            mlp_widths(cfg, obs_dim + 2 * m, OUT_DIM + m),
            Some(mlp_widths(cfg, obs_dim + m, m)),
        )
    }

    fn forward(&self, net: &FlatPolicy, ws: &mut Workspace) {
        let (p, l) = (&net.values, &net.layout);
        let (d, m) = (l.obs_dim, l.message_dim);
        let rows = ws.rows;
        let levels = ws.levels();
        let up = l.up.as_ref().expect("dgn-both has an up network");
        ws.up.prepare(up, rows);
        // Bottom-up: msg_a[p] is the sum of p's children's up messages.
        ws.msg_a.clear();
        ws.msg_a.resize(rows * m, 0.0);
        let below_roots = ws.roots()..rows;
        forward_obs(p, up, &mut ws.up, &ws.obs, d, &below_roots);
        for lev in (1..levels).rev() {
            let range = ws.level(lev);
            let blocks = Blocks {
                inputs: vec![&ws.msg_a],
                m,
                rows: Some(&ws.inner),
            };
            forward_level(p, up, &mut ws.up, d, &blocks, &range, m);
            let z = ws.up.z.last().expect("layers");
            sum_into_parents(&mut ws.msg_a, z, m, 0, m, &ws.parent, range);
        }
        // Top-down: msg_b[p] is p's parent's message.
        ws.top_down_forward(p, &l.main, d, m, true);
    }

    fn backward(&self, net: &FlatPolicy, ws: &mut Workspace, grads: &mut [f32]) {
        let l = &net.layout;
        let (d, m) = (l.obs_dim, l.message_dim);
        let rows = ws.rows;
        let all = 0..rows;
        let levels = ws.levels();
        let up = l.up.as_ref().expect("dgn-both has an up network");
        // The action network, leaves first: dmsg_a gets d(children's sum), dmsg_b
        // d(parent's message), which goes back to the parent's message columns.
        ws.top_down_backward(&l.main, d, m, true);
        let blocks = Blocks::dense(vec![&ws.msg_a, &ws.msg_b], m);
        weight_grads(&l.main, &ws.main, &ws.obs, d, &blocks, &all, 0, grads);
        // The message network, roots' children first: a row's up message gets the
        // gradient of its parent's children's sum (from both networks).
        let up_last = up.layers.len() - 1;
        for lev in 1..levels {
            let range = ws.level(lev);
            copy_from_parents(
                ColsMut {
                    buf: &mut ws.up.dz[up_last],
                    width: m,
                    col: 0,
                },
                Cols {
                    buf: &ws.dmsg_a,
                    width: m,
                    col: 0,
                },
                m,
                &ws.parent,
                range.clone(),
            );
            backward_level(
                up,
                &mut ws.up,
                d,
                MessageGrads {
                    out: &mut [&mut ws.dmsg_a],
                    m,
                    acc: Accumulate::Add,
                    rows: Some(&ws.inner),
                },
                &range,
                m,
            );
        }
        if levels > 1 {
            let below_roots = ws.roots()..rows;
            let blocks = Blocks {
                inputs: vec![&ws.msg_a],
                m,
                rows: Some(&ws.inner),
            };
            weight_grads(up, &ws.up, &ws.obs, d, &blocks, &below_roots, 0, grads);
        }
    }
}
