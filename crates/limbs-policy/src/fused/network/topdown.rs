//! `dgn-topdown`: the DGN with messages from the root to the leaves (each limb receives its
//! parent's message).

use super::*;

/// The DGN top-down: one pass of the shared network per level, roots first.
pub(crate) struct TopDown;

impl NetworkKind for TopDown {
    fn forward(&self, net: &FlatPolicy, ws: &mut Workspace) {
        let (p, l) = (&net.values, &net.layout);
        let (d, m) = (l.obs_dim, l.message_dim);
        ws.top_down_forward(p, &l.main, d, m, false);
    }

    fn backward(&self, net: &FlatPolicy, ws: &mut Workspace, grads: &mut [f32]) {
        let l = &net.layout;
        let (d, m) = (l.obs_dim, l.message_dim);
        let all = 0..ws.rows;
        // Leaves first: a row's message gradient is the sum of its children's.
        ws.top_down_backward(&l.main, d, m, false);
        let blocks = Blocks::dense(vec![&ws.msg_a], m);
        weight_grads(&l.main, &ws.main, &ws.obs, d, &blocks, &all, 0, grads);
    }
}
