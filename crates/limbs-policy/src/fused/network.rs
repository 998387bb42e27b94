//! The fused forward and backward pass of every policy kind over a batch of limb rows.
//!
//! Rows are put in level order once per batch (roots first, then depth 1, ...: the levels
//! of [`crate::LevelPlan`]), so that a level is a contiguous block of rows: the observation
//! columns of the first layer are one product over all rows, the rest of the network runs
//! one product per layer per level, and each weight gradient is one product over all rows
//! after the backward pass. No autodiff
//! graph is built; the activations are kept in a reusable [`Workspace`].

use std::ops::Range;

use super::linalg::{matmul, matmul_tn, Accumulate, MatMut, MatRef};
use super::params::{FlatPolicy, NetLayout};
use crate::{PolicyKind, OUT_DIM};

const NONE: u32 = u32::MAX;

/// Activations of one MLP over the rows of a batch, kept for the backward pass.
#[derive(Debug, Default, Clone)]
struct NetTape {
    /// Per layer, `rows × fan_out`: hidden layers after their ReLU, the last before nothing.
    z: Vec<Vec<f32>>,
    /// Per layer, the loss gradient with respect to the layer's pre-activation output.
    dz: Vec<Vec<f32>>,
    /// Per layer, the weights transposed (`fan_out × fan_in`), filled by the backward pass
    /// so that every product there is a plain one.
    wt: Vec<Vec<f32>>,
}

impl NetTape {
    fn prepare(&mut self, net: &NetLayout, rows: usize) {
        let n = net.layers.len();
        self.z.resize(n, Vec::new());
        self.dz.resize(n, Vec::new());
        for (k, l) in net.layers.iter().enumerate() {
            self.z[k].resize(rows * l.fan_out, 0.0);
            self.dz[k].resize(rows * l.fan_out, 0.0);
        }
    }

    /// Fills [`NetTape::wt`] from the parameters `p`.
    fn transpose_weights(&mut self, p: &[f32], net: &NetLayout) {
        self.wt.resize(net.layers.len(), Vec::new());
        for (l, wt) in net.layers.iter().zip(&mut self.wt) {
            wt.resize(l.fan_in * l.fan_out, 0.0);
            let w = &p[l.weight..l.weight + l.fan_in * l.fan_out];
            for (q, row) in w.chunks_exact(l.fan_out).enumerate() {
                for (o, &v) in row.iter().enumerate() {
                    wt[o * l.fan_in + q] = v;
                }
            }
        }
    }
}

fn rows_of<'a>(buf: &'a [f32], range: &Range<usize>, width: usize) -> &'a [f32] {
    &buf[range.start * width..range.end * width]
}

fn rows_of_mut<'a>(buf: &'a mut [f32], range: &Range<usize>, width: usize) -> &'a mut [f32] {
    &mut buf[range.start * width..range.end * width]
}

fn relu(v: &mut [f32]) {
    v.iter_mut().for_each(|x| *x = x.max(0.0));
}

/// Where the backward pass of a level writes the gradients of its message input blocks:
/// `out[b]` (`rows × m`), overwritten or added to (`acc`).
struct MessageGrads<'a, 'b> {
    out: &'a mut [&'b mut [f32]],
    m: usize,
    acc: Accumulate,
}

/// The message input blocks of a network's first layer, after the observation columns.
struct Blocks<'a> {
    /// Per block, `rows × message_dim`.
    inputs: Vec<&'a [f32]>,
    /// Message length.
    m: usize,
}

/// `z0[range] = b0 + obs[range] · W0[obs rows]`.
fn forward_obs(
    p: &[f32],
    net: &NetLayout,
    tape: &mut NetTape,
    obs: &[f32],
    obs_in: usize,
    range: &Range<usize>,
) {
    let l0 = net.layers[0];
    let fo = l0.fan_out;
    let z0 = rows_of_mut(&mut tape.z[0], range, fo);
    for row in z0.chunks_exact_mut(fo) {
        row.copy_from_slice(&p[l0.bias..l0.bias + fo]);
    }
    matmul(
        MatMut::new(z0, range.len(), fo),
        MatRef::new(rows_of(obs, range, obs_in), range.len(), obs_in),
        MatRef::new(&p[l0.weight..l0.weight + obs_in * fo], obs_in, fo),
        Accumulate::Add,
    );
}

/// The rest of the forward pass of one level (after [`forward_obs`]): message columns of
/// the first layer, then every layer.
fn forward_level(
    p: &[f32],
    net: &NetLayout,
    tape: &mut NetTape,
    obs_in: usize,
    blocks: &Blocks,
    range: &Range<usize>,
) {
    let n = range.len();
    let last = net.layers.len() - 1;
    let l0 = net.layers[0];
    let fo = l0.fan_out;
    {
        let z0 = rows_of_mut(&mut tape.z[0], range, fo);
        for (b, msg) in blocks.inputs.iter().enumerate() {
            let w = l0.weight + (obs_in + b * blocks.m) * fo;
            matmul(
                MatMut::new(z0, n, fo),
                MatRef::new(rows_of(msg, range, blocks.m), n, blocks.m),
                MatRef::new(&p[w..w + blocks.m * fo], blocks.m, fo),
                Accumulate::Add,
            );
        }
        if last > 0 {
            relu(z0);
        }
    }
    for k in 1..=last {
        let l = net.layers[k];
        let (before, after) = tape.z.split_at_mut(k);
        let input = rows_of(&before[k - 1], range, l.fan_in);
        let out = rows_of_mut(&mut after[0], range, l.fan_out);
        for row in out.chunks_exact_mut(l.fan_out) {
            row.copy_from_slice(&p[l.bias..l.bias + l.fan_out]);
        }
        matmul(
            MatMut::new(out, n, l.fan_out),
            MatRef::new(input, n, l.fan_in),
            MatRef::new(
                &p[l.weight..l.weight + l.fan_in * l.fan_out],
                l.fan_in,
                l.fan_out,
            ),
            Accumulate::Add,
        );
        if k < last {
            relu(out);
        }
    }
}

/// The backward pass of one level: from `dz[last][range]` (filled by the caller) down to
/// the first layer, then the gradients of the message blocks (`d_blocks[b][range]`, `acc`).
fn backward_level(
    net: &NetLayout,
    tape: &mut NetTape,
    obs_in: usize,
    d_blocks: MessageGrads,
    range: &Range<usize>,
) {
    let MessageGrads {
        out: d_blocks,
        m,
        acc,
    } = d_blocks;
    let n = range.len();
    for k in (1..net.layers.len()).rev() {
        let l = net.layers[k];
        let (before, after) = tape.dz.split_at_mut(k);
        let d_in = rows_of_mut(&mut before[k - 1], range, l.fan_in);
        matmul(
            MatMut::new(d_in, n, l.fan_in),
            MatRef::new(rows_of(&after[0], range, l.fan_out), n, l.fan_out),
            MatRef::new(&tape.wt[k], l.fan_out, l.fan_in),
            Accumulate::Overwrite,
        );
        // ReLU's gradient: pass where the activation is positive. A select, not a branch,
        // so that the loop vectorises.
        let z = rows_of(&tape.z[k - 1], range, l.fan_in);
        for (d, &a) in d_in.iter_mut().zip(z) {
            *d = if a > 0.0 { *d } else { 0.0 };
        }
    }
    let l0 = net.layers[0];
    let dz0 = rows_of(&tape.dz[0], range, l0.fan_out);
    for (b, d) in d_blocks.iter_mut().enumerate() {
        // Columns obs_in + b·m .. of W0ᵀ (fan_out × fan_in).
        let wt = &tape.wt[0][obs_in + b * m..];
        matmul(
            MatMut::new(rows_of_mut(d, range, m), n, m),
            MatRef::new(dz0, n, l0.fan_out),
            MatRef::strided(wt, l0.fan_out, m, l0.fan_in),
            acc,
        );
    }
}

/// Adds the weight and bias gradients of `range` (every level already back-propagated).
fn weight_grads(
    net: &NetLayout,
    tape: &NetTape,
    obs: &[f32],
    obs_in: usize,
    blocks: &Blocks,
    range: &Range<usize>,
    g: &mut [f32],
) {
    let n = range.len();
    for (k, l) in net.layers.iter().enumerate() {
        let fo = l.fan_out;
        let dz = MatRef::new(rows_of(&tape.dz[k], range, fo), n, fo);
        let add = |g: &mut [f32], w: usize, input: &[f32], width: usize| {
            matmul_tn(
                MatMut::new(&mut g[w..w + width * fo], width, fo),
                MatRef::new(rows_of(input, range, width), n, width),
                dz,
                Accumulate::Add,
            );
        };
        if k == 0 {
            add(g, l.weight, obs, obs_in);
            for (b, msg) in blocks.inputs.iter().enumerate() {
                add(g, l.weight + (obs_in + b * blocks.m) * fo, msg, blocks.m);
            }
        } else {
            add(g, l.weight, &tape.z[k - 1], l.fan_in);
        }
        let gb = &mut g[l.bias..l.bias + fo];
        for row in dz.data.chunks_exact(fo) {
            for (a, &d) in gb.iter_mut().zip(row) {
                *a += d;
            }
        }
    }
}

/// Reusable buffers of one batch's forward and backward pass: the level order of its rows
/// and the activations of each network.
#[derive(Debug, Default, Clone)]
pub struct Workspace {
    rows: usize,
    /// Row of each level-order position.
    perm: Vec<u32>,
    /// Level-order position of each row.
    pos: Vec<u32>,
    /// Level-order position of each position's parent ([`NONE`] for a root).
    parent: Vec<u32>,
    /// Start of each level in level order, plus the end.
    level_start: Vec<usize>,
    /// Depth of each row (roots 0).
    depth: Vec<u32>,
    /// Scratch: the next free position of each level while sorting.
    cursor: Vec<usize>,
    /// Observations in level order (monolithic: as given).
    obs: Vec<f32>,
    main: NetTape,
    up: NetTape,
    msg_a: Vec<f32>,
    msg_b: Vec<f32>,
    dmsg_a: Vec<f32>,
    dmsg_b: Vec<f32>,
    out: Vec<f32>,
}

impl Workspace {
    /// An empty workspace; buffers grow to the largest batch seen and are reused.
    pub fn new() -> Self {
        Self::default()
    }

    fn level(&self, d: usize) -> Range<usize> {
        self.level_start[d]..self.level_start[d + 1]
    }

    fn levels(&self) -> usize {
        self.level_start.len() - 1
    }

    /// The action network's top-down pass, roots first: each row's
    /// message input is its parent's output message, in `msg_a` (`dgn-topdown`), or in
    /// `msg_b` after the children's up messages in `msg_a` (`dgn-both`, `with_up`).
    fn top_down_forward(&mut self, p: &[f32], net: &NetLayout, d: usize, m: usize, with_up: bool) {
        let rows = self.rows;
        let Self {
            main,
            obs,
            msg_a,
            msg_b,
            parent,
            level_start,
            ..
        } = self;
        forward_obs(p, net, main, obs, d, &(0..rows));
        let (first, down): (Option<&[f32]>, &mut Vec<f32>) = if with_up {
            (Some(msg_a), msg_b)
        } else {
            (None, msg_a)
        };
        down.clear();
        down.resize(rows * m, 0.0);
        let out_w = net.output();
        for lev in 0..level_start.len() - 1 {
            let range = level_start[lev]..level_start[lev + 1];
            if lev > 0 {
                let z = main.z.last().expect("layers");
                messages_from_parents(down, z, out_w, m, parent, range.clone());
            }
            let mut inputs: Vec<&[f32]> = first.into_iter().collect();
            inputs.push(down);
            forward_level(p, net, main, d, &Blocks { inputs, m }, &range);
        }
    }

    /// The backward pass of [`Workspace::top_down_forward`], leaves first: fills `dmsg_a`
    /// (and, `with_up`, `dmsg_b`) with the gradients of the message inputs, and adds each
    /// row's parent-message gradient to its parent's message columns.
    fn top_down_backward(&mut self, net: &NetLayout, d: usize, m: usize, with_up: bool) {
        let rows = self.rows;
        let Self {
            main,
            dmsg_a,
            dmsg_b,
            parent,
            level_start,
            ..
        } = self;
        dmsg_a.resize(rows * m, 0.0);
        dmsg_b.resize(rows * m, 0.0);
        let out_w = net.output();
        let last = net.layers.len() - 1;
        for lev in (0..level_start.len() - 1).rev() {
            let range = level_start[lev]..level_start[lev + 1];
            let mut grads: Vec<&mut [f32]> = vec![&mut dmsg_a[..]];
            if with_up {
                grads.push(&mut dmsg_b[..]);
            }
            backward_level(
                net,
                main,
                d,
                MessageGrads {
                    out: &mut grads,
                    m,
                    acc: Accumulate::Overwrite,
                },
                &range,
            );
            if lev > 0 {
                let down = if with_up { &dmsg_b[..] } else { &dmsg_a[..] };
                add_into_parent_columns(&mut main.dz[last], out_w, OUT_DIM, down, m, parent, range);
            }
        }
    }

    /// Puts the rows in level order (roots first; ascending row order within a level, as
    /// [`crate::LevelPlan`] does) without allocating once the buffers have grown.
    fn plan(&mut self, parents: &[i32]) {
        let rows = parents.len();
        // Depth of every row: walk up to a row of known depth, then down again assigning.
        self.depth.clear();
        self.depth.resize(rows, u32::MAX);
        let mut levels = 0usize;
        for r in 0..rows {
            let mut k = r;
            let mut up = 0u32;
            while self.depth[k] == u32::MAX && parents[k] >= 0 {
                k = parents[k] as usize;
                up += 1;
                assert!(up as usize <= rows, "cycle in parent pointers at row {r}");
            }
            let top = if self.depth[k] == u32::MAX {
                0
            } else {
                self.depth[k]
            };
            self.depth[k] = top;
            let mut k = r;
            let mut d = top + up;
            while self.depth[k] == u32::MAX {
                self.depth[k] = d;
                k = parents[k] as usize;
                d -= 1;
            }
            levels = levels.max(self.depth[r] as usize + 1);
        }
        // Counting sort by depth.
        self.level_start.clear();
        self.level_start.resize(levels + 1, 0);
        for &d in &self.depth {
            self.level_start[d as usize + 1] += 1;
        }
        for d in 0..levels {
            self.level_start[d + 1] += self.level_start[d];
        }
        if rows == 0 {
            self.level_start.push(0);
        }
        self.perm.resize(rows, 0);
        self.pos.resize(rows, 0);
        let mut next: Vec<usize> = std::mem::take(&mut self.cursor);
        next.clear();
        next.extend_from_slice(&self.level_start[..levels.max(1)]);
        for r in 0..rows {
            let d = self.depth[r] as usize;
            self.perm[next[d]] = r as u32;
            self.pos[r] = next[d] as u32;
            next[d] += 1;
        }
        self.cursor = next;
        self.parent.clear();
        self.parent.extend(self.perm.iter().map(|&r| {
            let p = parents[r as usize];
            if p < 0 {
                NONE
            } else {
                self.pos[p as usize]
            }
        }));
    }
}

/// `dst[parent(p)] += src[p][cols]` for every row `p` of `range` (children to parents).
fn sum_into_parents(
    dst: &mut [f32],
    src: &[f32],
    src_width: usize,
    col: usize,
    m: usize,
    parent: &[u32],
    range: Range<usize>,
) {
    for p in range {
        let q = parent[p] as usize;
        let s = &src[p * src_width + col..p * src_width + col + m];
        for (a, &b) in dst[q * m..(q + 1) * m].iter_mut().zip(s) {
            *a += b;
        }
    }
}

/// A block of `m` columns starting at `col` of a row-major buffer `width` wide.
struct Cols<'a> {
    buf: &'a [f32],
    width: usize,
    col: usize,
}

/// The writable [`Cols`].
struct ColsMut<'a> {
    buf: &'a mut [f32],
    width: usize,
    col: usize,
}

/// `dst[p] = src[parent(p)]` (column blocks of `m`) for every row `p` of `range`
/// (parents to children).
fn copy_from_parents(dst: ColsMut, src: Cols, m: usize, parent: &[u32], range: Range<usize>) {
    for p in range {
        let q = parent[p] as usize;
        let d = p * dst.width + dst.col;
        let s = q * src.width + src.col;
        dst.buf[d..d + m].copy_from_slice(&src.buf[s..s + m]);
    }
}

impl FlatPolicy {
    /// Evaluates the policy on `obs` (`rows × obs_dim`, normalised) whose rows have the
    /// batch-wide parent rows `parents` (−1: a root); returns `rows × OUT_DIM` in row order.
    /// For `monolithic`, rows come in contiguous groups of `num_limbs` and `parents` is not
    /// used. The activations stay in `ws` for [`FlatPolicy::backward`].
    pub fn forward<'w>(&self, obs: &[f32], parents: &[i32], ws: &'w mut Workspace) -> &'w [f32] {
        let l = &self.layout;
        let p = &self.values;
        let (d, m) = (l.obs_dim, l.message_dim);
        let rows = parents.len();
        assert_eq!(obs.len(), rows * d, "observations: rows × obs_dim");
        ws.rows = rows;
        ws.out.resize(rows * OUT_DIM, 0.0);
        let out_w = l.main.output();
        match l.kind {
            PolicyKind::Monolithic => {
                let n = l.num_limbs;
                assert_eq!(rows % n, 0, "monolithic rows come in groups of num_limbs");
                let steps = rows / n;
                ws.obs.clear();
                ws.obs.extend_from_slice(obs);
                ws.main.prepare(&l.main, steps);
                let all = 0..steps;
                forward_obs(p, &l.main, &mut ws.main, &ws.obs, n * d, &all);
                let none = Blocks {
                    inputs: Vec::new(),
                    m,
                };
                forward_level(p, &l.main, &mut ws.main, n * d, &none, &all);
                let last = ws.main.z.last().expect("layers");
                ws.out.copy_from_slice(&last[..rows * OUT_DIM]);
                return &ws.out;
            }
            _ => ws.plan(parents),
        }
        ws.obs.resize(rows * d, 0.0);
        for (k, &r) in ws.perm.iter().enumerate() {
            let r = r as usize;
            ws.obs[k * d..(k + 1) * d].copy_from_slice(&obs[r * d..(r + 1) * d]);
        }
        ws.main.prepare(&l.main, rows);
        let all = 0..rows;
        let levels = ws.levels();
        match l.kind {
            PolicyKind::DgnNoMsg => {
                forward_obs(p, &l.main, &mut ws.main, &ws.obs, d, &all);
                let none = Blocks {
                    inputs: Vec::new(),
                    m,
                };
                forward_level(p, &l.main, &mut ws.main, d, &none, &all);
            }
            PolicyKind::Dgn => {
                forward_obs(p, &l.main, &mut ws.main, &ws.obs, d, &all);
                ws.msg_a.clear();
                ws.msg_a.resize(rows * m, 0.0);
                for lev in (0..levels).rev() {
                    let range = ws.level(lev);
                    let blocks = Blocks {
                        inputs: vec![&ws.msg_a],
                        m,
                    };
                    forward_level(p, &l.main, &mut ws.main, d, &blocks, &range);
                    if lev > 0 {
                        let z = ws.main.z.last().expect("layers");
                        sum_into_parents(&mut ws.msg_a, z, out_w, OUT_DIM, m, &ws.parent, range);
                    }
                }
            }
            PolicyKind::DgnTopDown => ws.top_down_forward(p, &l.main, d, m, false),
            PolicyKind::DgnBoth => {
                let up = l.up.as_ref().expect("dgn-both has an up network");
                ws.up.prepare(up, rows);
                // Bottom-up: msg_a[p] is the sum of p's children's up messages.
                ws.msg_a.clear();
                ws.msg_a.resize(rows * m, 0.0);
                let below_roots = ws.level_start[1.min(levels)]..rows;
                forward_obs(p, up, &mut ws.up, &ws.obs, d, &below_roots);
                for lev in (1..levels).rev() {
                    let range = ws.level(lev);
                    let blocks = Blocks {
                        inputs: vec![&ws.msg_a],
                        m,
                    };
                    forward_level(p, up, &mut ws.up, d, &blocks, &range);
                    let z = ws.up.z.last().expect("layers");
                    sum_into_parents(&mut ws.msg_a, z, m, 0, m, &ws.parent, range);
                }
                // Top-down: msg_b[p] is p's parent's message.
                ws.top_down_forward(p, &l.main, d, m, true);
            }
            PolicyKind::Monolithic => unreachable!("handled above"),
        }
        let z = ws.main.z.last().expect("layers");
        for (r, &k) in ws.pos.iter().enumerate() {
            let k = k as usize;
            ws.out[r * OUT_DIM..(r + 1) * OUT_DIM]
                .copy_from_slice(&z[k * out_w..k * out_w + OUT_DIM]);
        }
        &ws.out
    }

    /// Adds to `grads` (this layout's length) the gradient of a loss whose gradient with
    /// respect to the outputs of the last [`FlatPolicy::forward`] in `ws` is `d_out`
    /// (`rows × OUT_DIM`, row order). `log_std` gets nothing here: the loss gives its
    /// gradient directly.
    pub fn backward(&self, ws: &mut Workspace, d_out: &[f32], grads: &mut [f32]) {
        let l = &self.layout;
        let p = &self.values;
        let (d, m) = (l.obs_dim, l.message_dim);
        let rows = ws.rows;
        assert_eq!(
            d_out.len(),
            rows * OUT_DIM,
            "output gradient: rows × OUT_DIM"
        );
        assert_eq!(grads.len(), l.len, "gradient buffer: the layout's length");
        let out_w = l.main.output();
        let none = Blocks {
            inputs: Vec::new(),
            m,
        };
        ws.main.transpose_weights(p, &l.main);
        if let Some(up) = &l.up {
            ws.up.transpose_weights(p, up);
        }
        if l.kind == PolicyKind::Monolithic {
            let n = l.num_limbs;
            let all = 0..rows / n;
            ws.main.dz.last_mut().expect("layers")[..rows * OUT_DIM].copy_from_slice(d_out);
            backward_level(
                &l.main,
                &mut ws.main,
                n * d,
                MessageGrads {
                    out: &mut [],
                    m,
                    acc: Accumulate::Add,
                },
                &all,
            );
            weight_grads(&l.main, &ws.main, &ws.obs, n * d, &none, &all, grads);
            return;
        }
        {
            let dz = ws.main.dz.last_mut().expect("layers");
            dz.fill(0.0);
            for (r, &k) in ws.pos.iter().enumerate() {
                let k = k as usize;
                dz[k * out_w..k * out_w + OUT_DIM]
                    .copy_from_slice(&d_out[r * OUT_DIM..(r + 1) * OUT_DIM]);
            }
        }
        let all = 0..rows;
        let levels = ws.levels();
        let last = l.main.layers.len() - 1;
        match l.kind {
            PolicyKind::DgnNoMsg => {
                backward_level(
                    &l.main,
                    &mut ws.main,
                    d,
                    MessageGrads {
                        out: &mut [],
                        m,
                        acc: Accumulate::Add,
                    },
                    &all,
                );
                weight_grads(&l.main, &ws.main, &ws.obs, d, &none, &all, grads);
            }
            PolicyKind::Dgn => {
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
                        MessageGrads {
                            out: &mut [&mut ws.dmsg_a],
                            m,
                            acc: Accumulate::Overwrite,
                        },
                        &range,
                    );
                }
                let blocks = Blocks {
                    inputs: vec![&ws.msg_a],
                    m,
                };
                weight_grads(&l.main, &ws.main, &ws.obs, d, &blocks, &all, grads);
            }
            PolicyKind::DgnTopDown => {
                // Leaves first: a row's message gradient is the sum of its children's.
                ws.top_down_backward(&l.main, d, m, false);
                let blocks = Blocks {
                    inputs: vec![&ws.msg_a],
                    m,
                };
                weight_grads(&l.main, &ws.main, &ws.obs, d, &blocks, &all, grads);
            }
            PolicyKind::DgnBoth => {
                let up = l.up.as_ref().expect("dgn-both has an up network");
                // The action network, leaves first: dmsg_a gets d(children's sum), dmsg_b
                // d(parent's message), which goes back to the parent's message columns.
                ws.top_down_backward(&l.main, d, m, true);
                let blocks = Blocks {
                    inputs: vec![&ws.msg_a, &ws.msg_b],
                    m,
                };
                weight_grads(&l.main, &ws.main, &ws.obs, d, &blocks, &all, grads);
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
                        },
                        &range,
                    );
                }
                if levels > 1 {
                    let below_roots = ws.level_start[1]..rows;
                    let blocks = Blocks {
                        inputs: vec![&ws.msg_a],
                        m,
                    };
                    weight_grads(up, &ws.up, &ws.obs, d, &blocks, &below_roots, grads);
                }
            }
            PolicyKind::Monolithic => unreachable!("handled above"),
        }
    }
}

/// `dst[p] = z[parent(p)][OUT_DIM..OUT_DIM + m]` for every row `p` of `range`: each row's
/// message input is its parent's output message (`z` is the action network's output,
/// `out_w` wide).
fn messages_from_parents(
    dst: &mut [f32],
    z: &[f32],
    out_w: usize,
    m: usize,
    parent: &[u32],
    range: Range<usize>,
) {
    let dst = ColsMut {
        buf: dst,
        width: m,
        col: 0,
    };
    let src = Cols {
        buf: z,
        width: out_w,
        col: OUT_DIM,
    };
    copy_from_parents(dst, src, m, parent, range);
}

/// `dst[parent(p)][col..col+m] += src[p]` for every row `p` of `range`.
fn add_into_parent_columns(
    dst: &mut [f32],
    dst_width: usize,
    col: usize,
    src: &[f32],
    m: usize,
    parent: &[u32],
    range: Range<usize>,
) {
    for p in range {
        let q = parent[p] as usize;
        let s = &src[p * m..(p + 1) * m];
        for (a, &b) in dst[q * dst_width + col..q * dst_width + col + m]
            .iter_mut()
            .zip(s)
        {
            *a += b;
        }
    }
}
