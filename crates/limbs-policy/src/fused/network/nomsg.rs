//! `dgn-nomsg`: the DGN with its messages forced to zero (the paper's Algorithm 3).

use super::*;

/// Every limb runs the shared network on its own observation and a zero message.
pub(crate) struct NoMessages;

impl NetworkKind for NoMessages {
    fn forward(&self, net: &FlatPolicy, ws: &mut Workspace) {
        let (p, l) = (&net.values, &net.layout);
        let (d, m) = (l.obs_dim, l.message_dim);
        let all = 0..ws.rows;
        forward_obs(p, &l.main, &mut ws.main, &ws.obs, d, &all);
        // Nothing reads the output message columns.
        forward_level(p, &l.main, &mut ws.main, d, &Blocks::none(m), &all, OUT_DIM);
    }

    fn backward(&self, net: &FlatPolicy, ws: &mut Workspace, grads: &mut [f32]) {
        let l = &net.layout;
        let (d, m) = (l.obs_dim, l.message_dim);
        let rows = ws.rows;
        let all = 0..rows;
        let none = Blocks::none(m);
        backward_level(
            &l.main,
            &mut ws.main,
            d,
            MessageGrads {
                out: &mut [],
                m,
                acc: Accumulate::Add,
                rows: None,
            },
            &all,
            OUT_DIM,
        );
        // The output message columns are unread: zero gradient on every row.
        weight_grads(&l.main, &ws.main, &ws.obs, d, &none, &all, rows, grads);
    }
}
