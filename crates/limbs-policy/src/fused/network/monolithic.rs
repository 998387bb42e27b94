//! `monolithic`: one network over the concatenated observations of all N limbs of an env
//! step, emitting all N output rows (the paper's monolithic baselines).

use super::*;

/// One network per env step over all its limbs' observations.
pub(crate) struct Monolithic;

impl NetworkKind for Monolithic {
    fn widths(
        &self,
        cfg: &PolicyConfig,
        obs_dim: usize,
        num_limbs: usize,
    ) -> (Vec<usize>, Option<Vec<usize>>) {
        (
            mlp_widths(cfg, obs_dim * num_limbs, OUT_DIM * num_limbs),
            None,
        )
    }

    fn follows_graph(&self) -> bool {
        false
    }

    fn fixed_limbs(&self) -> bool {
        true
    }

    fn forward(&self, net: &FlatPolicy, ws: &mut Workspace) {
        let (p, l) = (&net.values, &net.layout);
        let (d, m) = (l.obs_dim, l.message_dim);
        let rows = ws.rows;
        let out_w = l.main.output();
        let n = l.num_limbs;
        assert_eq!(rows % n, 0, "monolithic rows come in groups of num_limbs");
        let steps = rows / n;
        ws.main.prepare(&l.main, steps);
        let all = 0..steps;
        forward_obs(p, &l.main, &mut ws.main, &ws.obs, n * d, &all);
        forward_level(
            p,
            &l.main,
            &mut ws.main,
            n * d,
            &Blocks::none(m),
            &all,
            out_w,
        );
        let last = ws.main.z.last().expect("layers");
        ws.out.copy_from_slice(&last[..rows * OUT_DIM]);
    }

    fn backward(&self, net: &FlatPolicy, ws: &mut Workspace, grads: &mut [f32]) {
        let l = &net.layout;
        let (d, m) = (l.obs_dim, l.message_dim);
        let rows = ws.rows;
        let out_w = l.main.output();
        let none = Blocks::none(m);
        let n = l.num_limbs;
        let all = 0..rows / n;
        backward_level(
            &l.main,
            &mut ws.main,
            n * d,
            MessageGrads {
                out: &mut [],
                m,
                acc: Accumulate::Add,
                rows: None,
            },
            &all,
            out_w,
        );
        weight_grads(&l.main, &ws.main, &ws.obs, n * d, &none, &all, 0, grads);
    }
}
