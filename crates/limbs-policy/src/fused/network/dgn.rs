//! `dgn`: the paper's Dynamic Graph Network, messages from the leaves to the root (each
//! limb receives the sum of its children's messages and sends one to its parent).

use super::*;

/// The paper's DGN: one pass of the shared network per level, leaves first.
pub(crate) struct BottomUp;

impl NetworkKind for BottomUp {
    fn forward(&self, net: &FlatPolicy, ws: &mut Workspace) {
        let (p, l) = (&net.values, &net.layout);
        let (d, m) = (l.obs_dim, l.message_dim);
        let rows = ws.rows;
        let out_w = l.main.output();
        let all = 0..rows;
        let levels = ws.levels();
        forward_obs(p, &l.main, &mut ws.main, &ws.obs, d, &all);
        ws.msg_a.clear();
        ws.msg_a.resize(rows * m, 0.0);
        for lev in (0..levels).rev() {
            let range = ws.level(lev);
            // A leaf's input message is zero; a root's output message goes nowhere.
            let blocks = Blocks {
                inputs: vec![&ws.msg_a],
                m,
                rows: Some(&ws.inner),
            };
            let cols = if lev == 0 { OUT_DIM } else { out_w };
            forward_level(p, &l.main, &mut ws.main, d, &blocks, &range, cols);
            if lev > 0 {
                let z = ws.main.z.last().expect("layers");
                sum_into_parents(&mut ws.msg_a, z, out_w, OUT_DIM, m, &ws.parent, range);
            }
        }
    }

    fn backward(&self, net: &FlatPolicy, ws: &mut Workspace, grads: &mut [f32]) {
        let l = &net.layout;
        let (d, m) = (l.obs_dim, l.message_dim);
        let rows = ws.rows;
        let out_w = l.main.output();
        let all = 0..rows;
        let levels = ws.levels();
        let last = l.main.layers.len() - 1;
        // Root first: a row's message gradient is its parent's input-message gradient.
        ws.dmsg_a.resize(rows * m, 0.0);
        for lev in 0..levels {
            let range = ws.level(lev);
            if lev > 0 {
                copy_from_parents(
                    ColsMut {
                        buf: &mut ws.main.dz[last],
                        width: out_w,
                        col: OUT_DIM,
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
            }
            backward_level(
                &l.main,
                &mut ws.main,
                d,
                // Only rows with children pass a message gradient on; a root's
                // message columns have none.
                MessageGrads {
                    out: &mut [&mut ws.dmsg_a],
                    m,
                    acc: Accumulate::Overwrite,
                    rows: Some(&ws.inner),
                },
                &range,
                if lev == 0 { OUT_DIM } else { out_w },
            );
        }
        let blocks = Blocks {
            inputs: vec![&ws.msg_a],
            m,
            rows: Some(&ws.inner),
        };
        weight_grads(
            &l.main,
            &ws.main,
            &ws.obs,
            d,
            &blocks,
            &all,
            ws.roots(),
            grads,
        );
    }
}
