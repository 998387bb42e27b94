//! The fused forward and backward pass of every policy kind over a batch of limb rows: the
//! shared machinery here, each kind in a file of its own behind [`NetworkKind`].
//!
//! Rows are put in level order once per batch (roots first, then depth 1, ...: the levels
//! of [`crate::LevelPlan`]), so that a level is a contiguous block of rows: the observation
//! columns of the first layer are one product over all rows, the rest of the network runs
//! one product per layer per level, and each weight gradient is one product over all rows
//! after the backward pass. No autodiff
//! graph is built; the activations are kept in a reusable [`Workspace`].
//!
//! Work whose result is known is left out, with the same bits (every output element is one
//! in-order sum, and the terms left out are exact zeros or are never read): a leaf's
//! bottom-up message input is zero, so the first layer's message columns run only over rows
//! with children; a root's output message (and, without messages, every row's) goes
//! nowhere, so the last layer's message columns run only over rows with parents.

use std::ops::Range;

use super::linalg::{
    matmul, matmul_bias, matmul_rows, matmul_tn, matmul_tn_rows, Accumulate, MatMut, MatRef,
};
use super::params::{FlatPolicy, NetLayout};
use crate::{PolicyConfig, PolicyKind, OUT_DIM};
use limbs_sim::Forest;

const NONE: u32 = u32::MAX;

mod attention;
mod both;
mod dgn;
mod monolithic;
mod nomsg;
mod topdown;

/// One network kind of the fast path, in one file of this folder: its layer widths, its
/// forward pass and its backward pass. [`unit`] gives each [`PolicyKind`] its own; a new
/// kind is a file here, a [`PolicyKind`] variant and its arm in [`unit`] (and, for the
/// tests' reference, its module in `limbs-reference`).
pub(crate) trait NetworkKind: Sync {
    /// The layer widths, input first, of the action network and of the message network
    /// (the one of `dgn-both`), for a network of size `cfg` on `obs_dim` observations
    /// (`num_limbs`: the limb count of a monolithic policy). Default: the DGN's one shared
    /// network, from a limb's observation and one message to its output row and one message.
    fn widths(
        &self,
        cfg: &PolicyConfig,
        obs_dim: usize,
        _num_limbs: usize,
    ) -> (Vec<usize>, Option<Vec<usize>>) {
        let m = cfg.message_dim;
        (mlp_widths(cfg, obs_dim + m, OUT_DIM + m), None)
    }

    /// Whether rows are evaluated along the assembly graph, in level order (every DGN
    /// kind); `false`: in the batch's row order (the attention kinds, which group rows by
    /// assembly themselves, and the monolithic one).
    fn follows_graph(&self) -> bool {
        true
    }

    /// Whether the network acts for a fixed limb count, rows in contiguous groups of
    /// `num_limbs`, one group per env step (the monolithic kind); `false`: any limb count.
    fn fixed_limbs(&self) -> bool {
        false
    }

    /// The forward pass over `ws.obs` (gathered: in level order when the kind follows the
    /// graph, the action network's tape prepared; else in row order), leaving every
    /// activation in `ws`; a kind that does not follow the graph writes `ws.out` too.
    fn forward(&self, net: &FlatPolicy, ws: &mut Workspace);

    /// The backward pass of the last forward in `ws`, the output gradient already in the
    /// action network's last layer: adds every weight gradient into `grads`.
    fn backward(&self, net: &FlatPolicy, ws: &mut Workspace, grads: &mut [f32]);
}

/// The network kind of `kind`.
pub(crate) fn unit(kind: PolicyKind) -> &'static dyn NetworkKind {
    match kind {
        PolicyKind::Dgn => &dgn::BottomUp,
        PolicyKind::DgnNoMsg => &nomsg::NoMessages,
        PolicyKind::DgnTopDown => &topdown::TopDown,
        PolicyKind::DgnBoth => &both::BothWays,
        PolicyKind::Monolithic => &monolithic::Monolithic,
        PolicyKind::Attention => &attention::Attention { graph: false },
        PolicyKind::AttentionGraph => &attention::Attention { graph: true },
    }
}

/// The layer widths of an MLP of size `cfg` from `input` to `output` columns.
fn mlp_widths(cfg: &PolicyConfig, input: usize, output: usize) -> Vec<usize> {
    let mut w = vec![input];
    w.extend(std::iter::repeat_n(cfg.hidden, cfg.layers - 1));
    w.push(output);
    w
}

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
            // Eight input rows at a time, so that each output row gets eight adjacent
            // elements per pass (a column-at-a-time transpose strides through all of `wt`).
            for (b, rows) in w.chunks(8 * l.fan_out).enumerate() {
                let q0 = 8 * b;
                let k = rows.len() / l.fan_out;
                for (o, out) in wt.chunks_exact_mut(l.fan_in).enumerate() {
                    for (dq, slot) in out[q0..q0 + k].iter_mut().enumerate() {
                        *slot = rows[dq * l.fan_out + o];
                    }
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
    /// Only these rows (level-order positions, inside the level) need their gradient: the
    /// others' message inputs feed nothing. `None`: every row of the level.
    rows: Option<&'a [u32]>,
}

/// The message input blocks of a network's first layer, after the observation columns.
struct Blocks<'a> {
    /// Per block, `rows × message_dim`.
    inputs: Vec<&'a [f32]>,
    /// Message length.
    m: usize,
    /// Only these rows (level-order positions, ascending) may have a non-zero message
    /// input; the others' are exactly zero and add nothing. `None`: any row.
    rows: Option<&'a [u32]>,
}

impl<'a> Blocks<'a> {
    /// No message inputs.
    fn none(m: usize) -> Self {
        Self {
            inputs: Vec::new(),
            m,
            rows: None,
        }
    }

    /// The message blocks `inputs`, any row possibly non-zero.
    fn dense(inputs: Vec<&'a [f32]>, m: usize) -> Self {
        Self {
            inputs,
            m,
            rows: None,
        }
    }

    /// The listed rows that lie in `range`.
    fn rows_in(&self, range: &Range<usize>) -> Option<&'a [u32]> {
        self.rows.map(|rows| in_range(rows, range))
    }
}

/// `dst[r] {=, +=} a[r] · b` for the rows `r` of `range`, or, with `listed`, only for the
/// rows of `range` it lists (ascending level-order positions; the others of `dst` are left
/// as they are). `dst` and `a` are whole row-major buffers, `b.cols` and `b.rows` wide.
fn level_product(
    dst: &mut [f32],
    a: &[f32],
    b: MatRef,
    acc: Accumulate,
    range: &Range<usize>,
    listed: Option<&[u32]>,
) {
    let (dw, aw) = (b.cols, b.rows);
    match listed.map(|rows| in_range(rows, range)) {
        None => matmul(
            MatMut::new(rows_of_mut(dst, range, dw), range.len(), dw),
            MatRef::new(rows_of(a, range, aw), range.len(), aw),
            b,
            acc,
        ),
        Some(rows) => matmul_rows(
            MatMut::new(dst, dst.len() / dw, dw),
            MatRef::new(a, a.len() / aw, aw),
            b,
            acc,
            rows,
        ),
    }
}

/// The part of the ascending list `rows` inside `range`.
fn in_range<'a>(rows: &'a [u32], range: &Range<usize>) -> &'a [u32] {
    let lo = rows.partition_point(|&r| (r as usize) < range.start);
    let hi = rows.partition_point(|&r| (r as usize) < range.end);
    &rows[lo..hi]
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
    matmul_bias(
        MatMut::new(z0, range.len(), fo),
        MatRef::new(rows_of(obs, range, obs_in), range.len(), obs_in),
        MatRef::new(&p[l0.weight..l0.weight + obs_in * fo], obs_in, fo),
        &p[l0.bias..l0.bias + fo],
    );
}

/// The rest of the forward pass of one level (after [`forward_obs`]): message columns of
/// the first layer (only for the rows `blocks` lists, when it lists some), then every layer;
/// the last layer only in its first `last_cols` columns (the others, outputs nothing reads,
/// are left as they were).
fn forward_level(
    p: &[f32],
    net: &NetLayout,
    tape: &mut NetTape,
    obs_in: usize,
    blocks: &Blocks,
    range: &Range<usize>,
    last_cols: usize,
) {
    let n = range.len();
    let last = net.layers.len() - 1;
    let l0 = net.layers[0];
    let fo = l0.fan_out;
    {
        let m = blocks.m;
        for (b, msg) in blocks.inputs.iter().enumerate() {
            let w = l0.weight + (obs_in + b * m) * fo;
            let w = MatRef::new(&p[w..w + m * fo], m, fo);
            level_product(&mut tape.z[0], msg, w, Accumulate::Add, range, blocks.rows);
        }
        if last > 0 {
            relu(rows_of_mut(&mut tape.z[0], range, fo));
        }
    }
    for k in 1..=last {
        let l = net.layers[k];
        let cols = if k == last { last_cols } else { l.fan_out };
        let (before, after) = tape.z.split_at_mut(k);
        let input = rows_of(&before[k - 1], range, l.fan_in);
        let out = rows_of_mut(&mut after[0], range, l.fan_out);
        matmul_bias(
            MatMut::strided(out, n, cols, l.fan_out),
            MatRef::new(input, n, l.fan_in),
            MatRef::strided(
                &p[l.weight..l.weight + l.fan_in * l.fan_out],
                l.fan_in,
                cols,
                l.fan_out,
            ),
            &p[l.bias..l.bias + cols],
        );
        if k < last {
            relu(out);
        }
    }
}

/// The backward pass of one level: from `dz[last][range]` (filled by the caller; zero
/// beyond its first `last_cols` columns) down to the first layer, then the gradients of the
/// message blocks (`d_blocks[b][range]`, `acc`).
fn backward_level(
    net: &NetLayout,
    tape: &mut NetTape,
    obs_in: usize,
    d_blocks: MessageGrads,
    range: &Range<usize>,
    last_cols: usize,
) {
    let MessageGrads {
        out: d_blocks,
        m,
        acc,
        rows: grad_rows,
    } = d_blocks;
    let n = range.len();
    let last = net.layers.len() - 1;
    for k in (1..net.layers.len()).rev() {
        let l = net.layers[k];
        // The zero columns of the last layer's gradient add nothing to the sums.
        let cols = if k == last { last_cols } else { l.fan_out };
        let (before, after) = tape.dz.split_at_mut(k);
        let d_in = rows_of_mut(&mut before[k - 1], range, l.fan_in);
        matmul(
            MatMut::new(d_in, n, l.fan_in),
            MatRef::strided(rows_of(&after[0], range, l.fan_out), n, cols, l.fan_out),
            MatRef::new(&tape.wt[k][..cols * l.fan_in], cols, l.fan_in),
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
    for (b, d) in d_blocks.iter_mut().enumerate() {
        // Columns obs_in + b·m .. of W0ᵀ (fan_out × fan_in).
        let wt = MatRef::strided(&tape.wt[0][obs_in + b * m..], l0.fan_out, m, l0.fan_in);
        level_product(d, &tape.dz[0], wt, acc, range, grad_rows);
    }
}

/// Adds the weight and bias gradients of `range` (every level already back-propagated).
/// The message blocks' weights sum only over the rows `blocks` lists (when it lists some:
/// the others' inputs are zero); the last layer's columns from `OUT_DIM` on only over the
/// rows from `silent` on (the rows before it, a level's roots, have a zero gradient there).
#[allow(clippy::too_many_arguments)]
fn weight_grads(
    net: &NetLayout,
    tape: &NetTape,
    obs: &[f32],
    obs_in: usize,
    blocks: &Blocks,
    range: &Range<usize>,
    silent: usize,
    g: &mut [f32],
) {
    let n = range.len();
    let last = net.layers.len() - 1;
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
            let m = blocks.m;
            for (b, msg) in blocks.inputs.iter().enumerate() {
                let w = l.weight + (obs_in + b * m) * fo;
                match blocks.rows_in(range) {
                    None => add(g, w, msg, m),
                    Some(rows) => {
                        let upto = 0..range.end;
                        matmul_tn_rows(
                            MatMut::new(&mut g[w..w + m * fo], m, fo),
                            MatRef::new(rows_of(msg, &upto, m), range.end, m),
                            MatRef::new(rows_of(&tape.dz[0], &upto, fo), range.end, fo),
                            Accumulate::Add,
                            rows,
                        )
                    }
                }
            }
        } else if k == last && silent > range.start && fo > OUT_DIM {
            // Output columns, every row; message columns, the rows from `silent` on.
            let w = l.weight;
            let fi = l.fan_in;
            let input = rows_of(&tape.z[k - 1], range, fi);
            matmul_tn(
                MatMut::strided(&mut g[w..w + fi * fo], fi, OUT_DIM, fo),
                MatRef::new(input, n, fi),
                MatRef::strided(dz.data, n, OUT_DIM, fo),
                Accumulate::Add,
            );
            let talk = silent.min(range.end)..range.end;
            matmul_tn(
                MatMut::strided(&mut g[w + OUT_DIM..w + fi * fo], fi, fo - OUT_DIM, fo),
                MatRef::new(rows_of(&tape.z[k - 1], &talk, fi), talk.len(), fi),
                MatRef::strided(
                    &rows_of(&tape.dz[k], &talk, fo)[OUT_DIM.min(talk.len() * fo)..],
                    talk.len(),
                    fo - OUT_DIM,
                    fo,
                ),
                Accumulate::Add,
            );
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
    /// Level-order positions of the rows with at least one child, ascending: the only rows
    /// whose bottom-up message input can be non-zero.
    inner: Vec<u32>,
    /// Scratch: whether each level-order position has a child.
    has_child: Vec<bool>,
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
    /// The batch's assembly graph in row order (for the kinds that do not follow it level
    /// by level): each row's assembly root, parent row (−1: none) and depth.
    tree_root: Vec<u32>,
    tree_parent: Vec<i32>,
    tree_depth: Vec<u32>,
    /// The attention kinds' activations.
    attn: attention::AttentionTape,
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

    /// The number of roots: level 0 is `0..roots()`, the rows below them `roots()..rows`.
    fn roots(&self) -> usize {
        self.level_start[1.min(self.levels())]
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
            forward_level(p, net, main, d, &Blocks::dense(inputs, m), &range, out_w);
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
                    rows: None,
                },
                &range,
                out_w,
            );
            if lev > 0 {
                let down = if with_up { &dmsg_b[..] } else { &dmsg_a[..] };
                add_into_parent_columns(&mut main.dz[last], out_w, OUT_DIM, down, m, parent, range);
            }
        }
    }

    /// Puts the rows of `forest` in level order (roots first; ascending row order within a
    /// level, as [`crate::LevelPlan`] does) without allocating once the buffers have grown.
    fn plan(&mut self, forest: &Forest) {
        let rows = forest.len();
        let parents = forest.parents();
        let depth = forest.depth();
        let levels = forest.levels();
        // Counting sort by depth.
        self.level_start.clear();
        self.level_start.resize(levels + 1, 0);
        for &d in depth {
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
        for (r, &d) in depth.iter().enumerate() {
            let d = d as usize;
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
        self.has_child.clear();
        self.has_child.resize(rows, false);
        for &q in &self.parent {
            if q != NONE {
                self.has_child[q as usize] = true;
            }
        }
        self.inner.clear();
        self.inner
            .extend((0..rows as u32).filter(|&k| self.has_child[k as usize]));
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
    /// assembly graph `forest` (one row per row of `obs`); returns `rows × OUT_DIM` in row
    /// order. For `monolithic`, rows come in contiguous groups of `num_limbs` and the graph is not
    /// used. The activations stay in `ws` for [`FlatPolicy::backward`].
    pub fn forward<'w>(&self, obs: &[f32], forest: &Forest, ws: &'w mut Workspace) -> &'w [f32] {
        let d = self.layout.obs_dim;
        assert_eq!(obs.len(), forest.len() * d, "observations: rows × obs_dim");
        self.forward_rows(|r| &obs[r * d..(r + 1) * d], forest, ws)
    }

    /// [`FlatPolicy::forward`] with the observations read row by row: `obs_row(r)` is row
    /// `r`'s `obs_dim` values (normalised), so that a caller holding them elsewhere (a
    /// rollout) need not gather them into one buffer first. The same bits. (Never inlined,
    /// so that a profile shows the forward pass as one function wherever it is called from.)
    #[inline(never)]
    pub fn forward_rows<'w, 'o>(
        &self,
        obs_row: impl Fn(usize) -> &'o [f32],
        forest: &Forest,
        ws: &'w mut Workspace,
    ) -> &'w [f32] {
        let l = &self.layout;
        let d = l.obs_dim;
        let rows = forest.len();
        ws.rows = rows;
        ws.out.resize(rows * OUT_DIM, 0.0);
        let kind = unit(l.kind);
        if !kind.follows_graph() {
            ws.obs.clear();
            for r in 0..rows {
                ws.obs.extend_from_slice(obs_row(r));
            }
            assert_eq!(ws.obs.len(), rows * d, "observations: rows × obs_dim");
            ws.tree_root.clear();
            ws.tree_root.extend_from_slice(forest.roots());
            ws.tree_parent.clear();
            ws.tree_parent.extend_from_slice(forest.parents());
            ws.tree_depth.clear();
            ws.tree_depth.extend_from_slice(forest.depth());
            kind.forward(self, ws);
            return &ws.out;
        }
        ws.plan(forest);
        ws.obs.resize(rows * d, 0.0);
        for (k, &r) in ws.perm.iter().enumerate() {
            ws.obs[k * d..(k + 1) * d].copy_from_slice(obs_row(r as usize));
        }
        ws.main.prepare(&l.main, rows);
        kind.forward(self, ws);
        let out_w = l.main.output();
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
        let rows = ws.rows;
        assert_eq!(
            d_out.len(),
            rows * OUT_DIM,
            "output gradient: rows × OUT_DIM"
        );
        assert_eq!(grads.len(), l.len, "gradient buffer: the layout's length");
        ws.main.transpose_weights(p, &l.main);
        if let Some(up) = &l.up {
            ws.up.transpose_weights(p, up);
        }
        let kind = unit(l.kind);
        if kind.follows_graph() {
            let out_w = l.main.output();
            let dz = ws.main.dz.last_mut().expect("layers");
            dz.fill(0.0);
            for (r, &k) in ws.pos.iter().enumerate() {
                let k = k as usize;
                dz[k * out_w..k * out_w + OUT_DIM]
                    .copy_from_slice(&d_out[r * OUT_DIM..(r + 1) * OUT_DIM]);
            }
        } else {
            ws.main.dz.last_mut().expect("layers")[..rows * OUT_DIM].copy_from_slice(d_out);
        }
        kind.backward(self, ws, grads);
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
