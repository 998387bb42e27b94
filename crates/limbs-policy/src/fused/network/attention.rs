//! `attn` and `attn-graph`: a pre-norm transformer over the limbs of each assembly.
//!
//! Every limb row becomes a token (`relu(obs · We + be)`, `width` wide); each block is
//! `x += Wo · attend(norm1(x))` then `x += W2 · relu(W1 · norm2(x))`, where a token attends
//! only to the tokens of its own assembly (the rows that share its root in the batch's
//! [`Forest`]), `heads` heads of `width / heads` columns, scaled dot products, no positional
//! encoding; `attn-graph` adds a learned bias per head to each score by the pair's relation in
//! the assembly tree ([`relation`]). After the last block a norm and the head (the layout's
//! `main` network, one linear layer) give each row its output. Rows stay in the batch's row
//! order; the assemblies are groups of rows, each attended as one dense block.

use super::*;
use crate::fused::params::{AttentionLayout, LayerSpan, NormSpan, RELATIONS};

/// The layer norm's ε.
const NORM_EPS: f32 = 1e-5;

/// A transformer over each assembly's limbs; `graph`: with the tree's relation biases.
pub(crate) struct Attention {
    pub(crate) graph: bool,
}

impl NetworkKind for Attention {
    fn widths(
        &self,
        cfg: &PolicyConfig,
        _obs_dim: usize,
        _num_limbs: usize,
    ) -> (Vec<usize>, Option<Vec<usize>>) {
        // The head; the transformer's own tensors are the layout's `attention`.
        (vec![cfg.hidden, OUT_DIM], None)
    }

    fn follows_graph(&self) -> bool {
        false
    }

    fn forward(&self, net: &FlatPolicy, ws: &mut Workspace) {
        let a = net.layout.attention.as_ref().expect("an attention layout");
        let p = &net.values;
        let rows = ws.rows;
        let w = a.width;
        let tape = &mut ws.attn;
        tape.groups(&ws.tree_root, &ws.tree_parent, &ws.tree_depth, self.graph);
        tape.prepare(a, rows);
        // Tokens.
        linear(p, &a.embed, &ws.obs, rows, &mut tape.x[0]);
        relu(&mut tape.x[0]);
        for (b, blk) in a.blocks.iter().enumerate() {
            let t = &mut tape.blocks[b];
            norm_forward(p, &blk.norm1, w, &tape.x[2 * b], &mut t.n1);
            linear(p, &blk.query, &t.n1.y, rows, &mut t.q);
            linear(p, &blk.key, &t.n1.y, rows, &mut t.k);
            linear(p, &blk.value, &t.n1.y, rows, &mut t.v);
            let rel = blk.relation_bias.map(|r| &p[r..r + a.heads * RELATIONS]);
            attend(&tape.members, &tape.group_start, &tape.relations, rel, a, t);
            let (before, after) = tape.x.split_at_mut(2 * b + 1);
            let mid = &mut after[0];
            mid.copy_from_slice(&before[2 * b]);
            linear_add(p, &blk.out, &t.o, rows, mid);
            norm_forward(p, &blk.norm2, w, mid, &mut t.n2);
            linear(p, &blk.ff1, &t.n2.y, rows, &mut t.h);
            relu(&mut t.h);
            let (before, after) = tape.x.split_at_mut(2 * b + 2);
            let next = &mut after[0];
            next.copy_from_slice(&before[2 * b + 1]);
            linear_add(p, &blk.ff2, &t.h, rows, next);
        }
        let last = tape.x.last().expect("tokens");
        norm_forward(p, &a.norm, w, last, &mut tape.nf);
        let head = net.layout.main.layers[0];
        ws.main.prepare(&net.layout.main, rows);
        linear(p, &head, &tape.nf.y, rows, &mut ws.main.z[0]);
        ws.out.copy_from_slice(&ws.main.z[0][..rows * OUT_DIM]);
    }

    fn backward(&self, net: &FlatPolicy, ws: &mut Workspace, grads: &mut [f32]) {
        let a = net.layout.attention.as_ref().expect("an attention layout");
        let p = &net.values;
        let rows = ws.rows;
        let w = a.width;
        let tape = &mut ws.attn;
        let head = net.layout.main.layers[0];
        // dx: the gradient of the residual stream, carried down the blocks.
        let mut dx = std::mem::take(&mut tape.dx);
        let mut dy = std::mem::take(&mut tape.dy);
        let mut wt = std::mem::take(&mut tape.wt);
        dy.clear();
        dy.resize(rows * w, 0.0);
        linear_backward(
            p,
            &head,
            &tape.nf.y,
            &ws.main.dz[0],
            rows,
            grads,
            Some((&mut dy, &mut wt)),
        );
        dx.clear();
        dx.resize(rows * w, 0.0);
        norm_backward(p, &a.norm, w, &tape.nf, &dy, grads, &mut dx);
        for (b, blk) in a.blocks.iter().enumerate().rev() {
            let t = &mut tape.blocks[b];
            // x_out = x_mid + ff2(relu(ff1(norm2(x_mid)))).
            dy.clear();
            dy.resize(rows * w, 0.0);
            linear_backward(
                p,
                &blk.ff2,
                &t.h,
                &dx,
                rows,
                grads,
                Some((&mut dy, &mut wt)),
            );
            for (g, &h) in dy.iter_mut().zip(&t.h) {
                *g = if h > 0.0 { *g } else { 0.0 };
            }
            let mut dn = std::mem::take(&mut tape.dn);
            dn.clear();
            dn.resize(rows * w, 0.0);
            linear_backward(
                p,
                &blk.ff1,
                &t.n2.y,
                &dy,
                rows,
                grads,
                Some((&mut dn, &mut wt)),
            );
            norm_backward(p, &blk.norm2, w, &t.n2, &dn, grads, &mut dx);
            // x_mid = x_in + out(attend(norm1(x_in))).
            dy.clear();
            dy.resize(rows * w, 0.0);
            linear_backward(
                p,
                &blk.out,
                &t.o,
                &dx,
                rows,
                grads,
                Some((&mut dy, &mut wt)),
            );
            let rel = blk.relation_bias.map(|r| &p[r..r + a.heads * RELATIONS]);
            let d_rel = blk.relation_bias.map(|r| r..r + a.heads * RELATIONS);
            attend_backward(
                &tape.members,
                &tape.group_start,
                &tape.relations,
                rel,
                a,
                t,
                &dy,
                d_rel.map(|r| &mut grads[r]),
            );
            dn.clear();
            dn.resize(rows * w, 0.0);
            linear_backward(
                p,
                &blk.query,
                &t.n1.y,
                &t.dq,
                rows,
                grads,
                Some((&mut dn, &mut wt)),
            );
            linear_backward(
                p,
                &blk.key,
                &t.n1.y,
                &t.dk,
                rows,
                grads,
                Some((&mut dn, &mut wt)),
            );
            linear_backward(
                p,
                &blk.value,
                &t.n1.y,
                &t.dv,
                rows,
                grads,
                Some((&mut dn, &mut wt)),
            );
            norm_backward(p, &blk.norm1, w, &t.n1, &dn, grads, &mut dx);
            tape.dn = dn;
        }
        // Tokens: relu(obs · We + be).
        for (g, &x) in dx.iter_mut().zip(&tape.x[0]) {
            *g = if x > 0.0 { *g } else { 0.0 };
        }
        linear_backward(p, &a.embed, &ws.obs, &dx, rows, grads, None);
        tape.dx = dx;
        tape.dy = dy;
        tape.wt = wt;
    }
}

/// The relation of key `j` to query `i` in an assembly tree, as `attn-graph`'s bias reads
/// it: 0 the same limb, 1 `j` is `i`'s parent, 2 `j` is `i`'s child, `1 + d` for tree
/// distance `d` in 2..=7, and `RELATIONS − 1` for anything farther.
pub(crate) fn relation(i: usize, j: usize, parent: &[i32], depth: &[u32]) -> usize {
    if i == j {
        return 0;
    }
    if parent[i] == j as i32 {
        return 1;
    }
    if parent[j] == i as i32 {
        return 2;
    }
    let (mut a, mut b) = (i, j);
    let mut dist = 0usize;
    while depth[a] > depth[b] {
        a = parent[a] as usize;
        dist += 1;
    }
    while depth[b] > depth[a] {
        b = parent[b] as usize;
        dist += 1;
    }
    while a != b {
        a = parent[a] as usize;
        b = parent[b] as usize;
        dist += 2;
    }
    (1 + dist).min(RELATIONS - 1)
}

/// A layer norm's saved forward: the normalised rows, their inverse deviations and the
/// output.
#[derive(Debug, Default, Clone)]
pub(super) struct NormTape {
    xhat: Vec<f32>,
    rstd: Vec<f32>,
    y: Vec<f32>,
}

/// One block's saved forward and its backward scratch.
#[derive(Debug, Default, Clone)]
pub(super) struct BlockTape {
    n1: NormTape,
    q: Vec<f32>,
    k: Vec<f32>,
    v: Vec<f32>,
    /// Attention probabilities: per group, per head, `n × n` (query-major).
    probs: Vec<f32>,
    /// The heads' outputs, concatenated, `rows × width`.
    o: Vec<f32>,
    n2: NormTape,
    h: Vec<f32>,
    dq: Vec<f32>,
    dk: Vec<f32>,
    dv: Vec<f32>,
}

/// The transformer's activations over one batch, and the batch's assemblies.
#[derive(Debug, Default, Clone)]
pub(super) struct AttentionTape {
    /// The residual stream: tokens, then after each block's attention and after its
    /// feed-forward (`1 + 2·blocks` buffers of `rows × width`).
    x: Vec<Vec<f32>>,
    blocks: Vec<BlockTape>,
    nf: NormTape,
    /// Rows grouped by assembly (ascending root, then ascending row).
    members: Vec<u32>,
    /// Start of each group in `members`, plus the end.
    group_start: Vec<usize>,
    /// `attn-graph`: per group, the `n × n` relations of its pairs (query-major).
    relations: Vec<u8>,
    /// Scratch.
    counts: Vec<usize>,
    dx: Vec<f32>,
    dy: Vec<f32>,
    dn: Vec<f32>,
    /// A layer's weights transposed, for its input gradient.
    wt: Vec<f32>,
}

impl AttentionTape {
    /// Groups the rows by their assembly's root (and, `graph`, their pairs' relations).
    fn groups(&mut self, root: &[u32], parent: &[i32], depth: &[u32], graph: bool) {
        let rows = root.len();
        self.counts.clear();
        self.counts.resize(rows + 1, 0);
        for &r in root {
            self.counts[r as usize + 1] += 1;
        }
        for i in 0..rows {
            self.counts[i + 1] += self.counts[i];
        }
        self.group_start.clear();
        for i in 0..rows {
            if self.counts[i + 1] > self.counts[i] {
                self.group_start.push(self.counts[i]);
            }
        }
        self.group_start.push(rows);
        self.members.clear();
        self.members.resize(rows, 0);
        for (row, &r) in root.iter().enumerate() {
            let slot = &mut self.counts[r as usize];
            self.members[*slot] = row as u32;
            *slot += 1;
        }
        self.relations.clear();
        if graph {
            for g in self.group_start.windows(2) {
                let m = &self.members[g[0]..g[1]];
                for &i in m {
                    for &j in m {
                        let r = relation(i as usize, j as usize, parent, depth);
                        self.relations.push(r as u8);
                    }
                }
            }
        }
    }

    fn prepare(&mut self, a: &AttentionLayout, rows: usize) {
        let w = a.width;
        self.x.resize(1 + 2 * a.blocks.len(), Vec::new());
        for x in &mut self.x {
            x.resize(rows * w, 0.0);
        }
        let pairs: usize = self
            .group_start
            .windows(2)
            .map(|g| (g[1] - g[0]).pow(2))
            .sum();
        self.blocks.resize(a.blocks.len(), BlockTape::default());
        for t in &mut self.blocks {
            for v in [&mut t.q, &mut t.k, &mut t.v, &mut t.o, &mut t.h] {
                v.resize(rows * w, 0.0);
            }
            t.probs.resize(pairs * a.heads, 0.0);
        }
    }
}

/// `y = x · W + b` over `rows` rows.
fn linear(p: &[f32], l: &LayerSpan, x: &[f32], rows: usize, y: &mut [f32]) {
    matmul_bias(
        MatMut::new(&mut y[..rows * l.fan_out], rows, l.fan_out),
        MatRef::new(&x[..rows * l.fan_in], rows, l.fan_in),
        weights(p, l),
        &p[l.bias..l.bias + l.fan_out],
    );
}

/// `y += x · W + b` over `rows` rows (a residual branch).
fn linear_add(p: &[f32], l: &LayerSpan, x: &[f32], rows: usize, y: &mut [f32]) {
    let y = &mut y[..rows * l.fan_out];
    matmul(
        MatMut::new(y, rows, l.fan_out),
        MatRef::new(&x[..rows * l.fan_in], rows, l.fan_in),
        weights(p, l),
        Accumulate::Add,
    );
    for row in y.chunks_exact_mut(l.fan_out) {
        axpy(row, 1.0, &p[l.bias..l.bias + l.fan_out]);
    }
}

/// A layer's weights, `fan_in × fan_out`.
fn weights<'p>(p: &'p [f32], l: &LayerSpan) -> MatRef<'p> {
    MatRef::new(
        &p[l.weight..l.weight + l.fan_in * l.fan_out],
        l.fan_in,
        l.fan_out,
    )
}

/// The backward of `y = x · W + b`: adds `xᵀ · dy` and `Σ dy` to the layer's gradients and,
/// when asked (`(dx, scratch)`), `dy · Wᵀ` to `dx`.
fn linear_backward(
    p: &[f32],
    l: &LayerSpan,
    x: &[f32],
    dy: &[f32],
    rows: usize,
    grads: &mut [f32],
    dx: Option<(&mut Vec<f32>, &mut Vec<f32>)>,
) {
    let (fi, fo) = (l.fan_in, l.fan_out);
    let dy = &dy[..rows * fo];
    matmul_tn(
        MatMut::new(&mut grads[l.weight..l.weight + fi * fo], fi, fo),
        MatRef::new(&x[..rows * fi], rows, fi),
        MatRef::new(dy, rows, fo),
        Accumulate::Add,
    );
    let gb = &mut grads[l.bias..l.bias + fo];
    for row in dy.chunks_exact(fo) {
        for (g, &v) in gb.iter_mut().zip(row) {
            *g += v;
        }
    }
    if let Some((dx, wt)) = dx {
        // `dy · Wᵀ` as a plain product with `W` transposed (`fo × fi`, into the reused `wt`).
        let w = &p[l.weight..l.weight + fi * fo];
        wt.resize(fi * fo, 0.0);
        for (q, row) in w.chunks_exact(fo).enumerate() {
            for (o, &v) in row.iter().enumerate() {
                wt[o * fi + q] = v;
            }
        }
        matmul(
            MatMut::new(&mut dx[..rows * fi], rows, fi),
            MatRef::new(dy, rows, fo),
            MatRef::new(wt, fo, fi),
            Accumulate::Add,
        );
    }
}

/// A layer norm over each `w`-wide row of `x`, saved in `t`.
fn norm_forward(p: &[f32], n: &NormSpan, w: usize, x: &[f32], t: &mut NormTape) {
    let rows = x.len() / w;
    t.xhat.resize(rows * w, 0.0);
    t.y.resize(rows * w, 0.0);
    t.rstd.resize(rows, 0.0);
    let (gain, bias) = (&p[n.gain..n.gain + w], &p[n.bias..n.bias + w]);
    let rows_out = t.xhat.chunks_exact_mut(w).zip(t.y.chunks_exact_mut(w));
    for ((row, (xhat, y)), rstd) in x.chunks_exact(w).zip(rows_out).zip(&mut t.rstd) {
        let mean = sum(row) / w as f32;
        for (xh, &v) in xhat.iter_mut().zip(row) {
            *xh = v - mean;
        }
        let var = dot(xhat, xhat) / w as f32;
        *rstd = 1.0 / (var + NORM_EPS).sqrt();
        for (((xh, y), &g), &b) in xhat.iter_mut().zip(y).zip(gain).zip(bias) {
            *xh *= *rstd;
            *y = *xh * g + b;
        }
    }
}

/// The backward of [`norm_forward`]: adds the gains' and biases' gradients and adds
/// `∂loss/∂x` to `dx` from `dy = ∂loss/∂y`.
fn norm_backward(
    p: &[f32],
    n: &NormSpan,
    w: usize,
    t: &NormTape,
    dy: &[f32],
    grads: &mut [f32],
    dx: &mut [f32],
) {
    let gain = &p[n.gain..n.gain + w];
    let mut d_gain = vec![0.0f32; w];
    let mut d_bias = vec![0.0f32; w];
    let mut d = vec![0.0f32; w];
    let rows = t.xhat.chunks_exact(w).zip(dy.chunks_exact(w));
    for (((xh, g), out), &rstd) in rows.zip(dx.chunks_exact_mut(w)).zip(&t.rstd) {
        for c in 0..w {
            d_gain[c] += g[c] * xh[c];
            d_bias[c] += g[c];
            d[c] = g[c] * gain[c];
        }
        let mean_d = sum(&d) / w as f32;
        let mean_dx = dot(&d, xh) / w as f32;
        for ((o, &dc), &x) in out.iter_mut().zip(&d).zip(xh) {
            *o += rstd * (dc - mean_d - x * mean_dx);
        }
    }
    for (g, v) in grads[n.gain..n.gain + w].iter_mut().zip(d_gain) {
        *g += v;
    }
    for (g, v) in grads[n.bias..n.bias + w].iter_mut().zip(d_bias) {
        *g += v;
    }
}

/// `Σ a·b` in eight interleaved partial sums (so that it vectorises; a fixed order, the
/// same bits on every run).
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let tail: f32 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    acc.iter().sum::<f32>() + tail
}

/// `Σ a` in eight interleaved partial sums, as [`dot`].
fn sum(a: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let c = a.chunks_exact(8);
    let tail: f32 = c.remainder().iter().sum();
    for x in c {
        for k in 0..8 {
            acc[k] += x[k];
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// `dst += c · src`.
fn axpy(dst: &mut [f32], c: f32, src: &[f32]) {
    for (d, &s) in dst.iter_mut().zip(src) {
        *d += c * s;
    }
}

/// Each head's attention within each group: `probs = softmax(q·kᵀ/√dh + bias)`, `o = probs·v`.
/// A group of one attends to itself alone (`o = v`).
fn attend(
    members: &[u32],
    group_start: &[usize],
    relations: &[u8],
    rel_bias: Option<&[f32]>,
    a: &AttentionLayout,
    t: &mut BlockTape,
) {
    let (w, heads) = (a.width, a.heads);
    let dh = w / heads;
    let scale = 1.0 / (dh as f32).sqrt();
    let (mut pairs, mut rel_at) = (0usize, 0usize);
    for g in group_start.windows(2) {
        let m = &members[g[0]..g[1]];
        let n = m.len();
        if n == 1 {
            let i = m[0] as usize;
            t.o[i * w..(i + 1) * w].copy_from_slice(&t.v[i * w..(i + 1) * w]);
            t.probs[pairs..pairs + heads].fill(1.0);
        } else {
            for h in 0..heads {
                let c0 = h * dh;
                let probs = &mut t.probs[(pairs + h * n * n)..(pairs + (h + 1) * n * n)];
                for (qi, &i) in m.iter().enumerate() {
                    let i = i as usize;
                    let q = &t.q[i * w + c0..i * w + c0 + dh];
                    let row = &mut probs[qi * n..(qi + 1) * n];
                    let mut max = f32::NEG_INFINITY;
                    for (kj, &j) in m.iter().enumerate() {
                        let j = j as usize;
                        let mut s = dot(q, &t.k[j * w + c0..j * w + c0 + dh]) * scale;
                        if let Some(b) = rel_bias {
                            s += b[h * RELATIONS + relations[rel_at + qi * n + kj] as usize];
                        }
                        row[kj] = s;
                        max = max.max(s);
                    }
                    let mut sum = 0.0f32;
                    for v in row.iter_mut() {
                        *v = (*v - max).exp();
                        sum += *v;
                    }
                    for v in row.iter_mut() {
                        *v /= sum;
                    }
                    let o = &mut t.o[i * w + c0..i * w + c0 + dh];
                    o.fill(0.0);
                    for (kj, &j) in m.iter().enumerate() {
                        let j = j as usize;
                        axpy(o, row[kj], &t.v[j * w + c0..j * w + c0 + dh]);
                    }
                }
            }
        }
        pairs += heads * n * n;
        if rel_bias.is_some() {
            rel_at += n * n;
        }
    }
}

/// The backward of [`attend`]: `dq`, `dk`, `dv` (overwritten) from `do_` = ∂loss/∂o, and the
/// relation biases' gradients added to `d_rel`.
#[allow(clippy::too_many_arguments)]
fn attend_backward(
    members: &[u32],
    group_start: &[usize],
    relations: &[u8],
    rel_bias: Option<&[f32]>,
    a: &AttentionLayout,
    t: &mut BlockTape,
    do_: &[f32],
    mut d_rel: Option<&mut [f32]>,
) {
    let (w, heads) = (a.width, a.heads);
    let dh = w / heads;
    let scale = 1.0 / (dh as f32).sqrt();
    let rows = do_.len() / w;
    for v in [&mut t.dq, &mut t.dk, &mut t.dv] {
        v.clear();
        v.resize(rows * w, 0.0);
    }
    let (mut pairs, mut rel_at) = (0usize, 0usize);
    let mut ds = Vec::new();
    for g in group_start.windows(2) {
        let m = &members[g[0]..g[1]];
        let n = m.len();
        if n == 1 {
            // o = v: the softmax of one score has no gradient.
            let i = m[0] as usize;
            t.dv[i * w..(i + 1) * w].copy_from_slice(&do_[i * w..(i + 1) * w]);
        } else {
            for h in 0..heads {
                let c0 = h * dh;
                let probs = &t.probs[(pairs + h * n * n)..(pairs + (h + 1) * n * n)];
                for (qi, &i) in m.iter().enumerate() {
                    let i = i as usize;
                    let row = &probs[qi * n..(qi + 1) * n];
                    let d_o = &do_[i * w + c0..i * w + c0 + dh];
                    // dp_j = do · v_j; dv_j += p_ij do.
                    ds.clear();
                    let mut mean = 0.0f32;
                    for (kj, &j) in m.iter().enumerate() {
                        let j = j as usize;
                        let dp = dot(d_o, &t.v[j * w + c0..j * w + c0 + dh]);
                        ds.push(dp);
                        mean += row[kj] * dp;
                        axpy(&mut t.dv[j * w + c0..j * w + c0 + dh], row[kj], d_o);
                    }
                    for (kj, &j) in m.iter().enumerate() {
                        let j = j as usize;
                        let d_s = row[kj] * (ds[kj] - mean);
                        if let (Some(_), Some(d)) = (rel_bias, d_rel.as_deref_mut()) {
                            d[h * RELATIONS + relations[rel_at + qi * n + kj] as usize] += d_s;
                        }
                        let c = d_s * scale;
                        axpy(
                            &mut t.dq[i * w + c0..i * w + c0 + dh],
                            c,
                            &t.k[j * w + c0..j * w + c0 + dh],
                        );
                        axpy(
                            &mut t.dk[j * w + c0..j * w + c0 + dh],
                            c,
                            &t.q[i * w + c0..i * w + c0 + dh],
                        );
                    }
                }
            }
        }
        pairs += heads * n * n;
        if rel_bias.is_some() {
            rel_at += n * n;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_attention_policy_acts_for_any_limb_count_and_assemblies_do_not_hear_each_other() {
        let cfg = PolicyConfig {
            hidden: 16,
            layers: 1,
            ..PolicyConfig::default()
        };
        for kind in [PolicyKind::Attention, PolicyKind::AttentionGraph] {
            let p = FlatPolicy::new(kind, &cfg, 5, 6, 3).unwrap();
            assert_eq!(p.layout.num_limbs, 0, "{kind:?} is modular");
            // Two arenas of different shapes in one batch: a pair and a lone limb, then a
            // chain of three.
            let forest = Forest::from_parents(&[-1, 0, -1, -1, 3, 4]).unwrap();
            let obs: Vec<f32> = (0..30).map(|k| (k as f32 * 0.37).sin()).collect();
            let mut ws = Workspace::new();
            let base = p.forward(&obs, &forest, &mut ws).to_vec();
            // Moving the lone limb's observation changes its own output only.
            let mut moved = obs.clone();
            moved[2 * 5] += 1.0;
            let after = p.forward(&moved, &forest, &mut ws).to_vec();
            for r in 0..6 {
                let same =
                    base[r * OUT_DIM..(r + 1) * OUT_DIM] == after[r * OUT_DIM..(r + 1) * OUT_DIM];
                assert_eq!(same, r != 2, "{kind:?}: row {r}");
            }
        }
    }

    #[test]
    fn relations_follow_the_tree() {
        // 0 ─ 1 ─ 2, 0 ─ 3, 3 ─ 4: parents and depths.
        let parent = [-1, 0, 1, 0, 3];
        let depth = [0, 1, 2, 1, 2];
        let r = |i, j| relation(i, j, &parent, &depth);
        assert_eq!(r(2, 2), 0);
        assert_eq!(r(2, 1), 1, "the key is the query's parent");
        assert_eq!(r(1, 2), 2, "the key is the query's child");
        assert_eq!(r(2, 0), 3, "distance 2");
        assert_eq!(r(1, 3), 3, "siblings: distance 2");
        assert_eq!(r(2, 4), 5, "distance 4");
        let chain: Vec<i32> = (0..12).map(|i| i - 1).collect();
        let depth: Vec<u32> = (0..12).collect();
        assert_eq!(
            relation(11, 0, &chain, &depth),
            RELATIONS - 1,
            "farther than 7"
        );
        assert_eq!(relation(7, 0, &chain, &depth), 8);
        assert_eq!(relation(6, 0, &chain, &depth), 7);
    }
}
