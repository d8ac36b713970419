//! A native evaluator for exported multilayer perceptrons: `Flatten -> (Gemm -> Relu)* -> Gemm`,
//! the graph `lmstar export` writes for the `local` preset (docs/model-card.md).
//!
//! The agent-centred observation is mostly zeros (a few free cells' cost-to-go values, a few
//! agents), and so is every hidden layer after its ReLU. Each layer is therefore computed as a
//! sum of weight rows over its non-zero inputs only (`out = b + sum_i x_i * W[i, :]`), which at
//! the batch sizes LM* produces (1-10 observations) is several times faster than a dense matrix
//! product. The non-zero inputs are listed first (runs of eight zeros skipped at once, the rest
//! compacted without a branch per value); then each tile of [`TILE`] outputs is summed over them
//! in registers, its weight rows stored contiguously, and stored once. Each output still adds its
//! terms in the order of the inputs, so the result is the row-by-row sum's. Each row also records
//! the span of its non-zero weights, so a layer whose rows are mostly zeros at either end (the
//! block-diagonal hidden layers of a seeds' mean, `lmstar export A B C`, docs/model-card.md)
//! costs what its blocks cost, to a tile; a dense row's span is the whole row. The tile sums are
//! compiled for the target's baseline, AVX2 and AVX-512F, and run in the widest the CPU has
//! ([`Kernel`]; the same operations in the same order in each, so the same bits).
//! [`super::PolicyModel`] uses it where the graph has exactly this shape and its
//! outputs agree with tract's at load; any other graph runs through tract.

use tract_onnx::pb::{GraphProto, ModelProto, NodeProto, TensorProto};

/// Outputs summed together in registers: a tile of `TILE` consecutive outputs is accumulated
/// over all of an observation's non-zero inputs before it is stored.
const TILE: usize = 32;

/// One fully connected layer, its weights stored tile by tile: `tiles[t * n_in + i]` holds
/// `W[i, t * TILE..(t + 1) * TILE]` (zero past `n_out`), so one tile's rows are contiguous.
/// `span[i]` is the range of outputs where row `i` has non-zero weights (`(0, 0)` for an
/// all-zero row).
#[derive(Clone, Debug)]
struct Layer {
    tiles: Vec<[f32; TILE]>,
    /// The bias, zero past `n_out` to whole tiles.
    b: Vec<f32>,
    span: Vec<(usize, usize)>,
    n_in: usize,
    n_out: usize,
    relu: bool,
}

impl Layer {
    /// The layer of input-major weights `w[i * n_out + o]` and bias `b`.
    fn new(w: Vec<f32>, mut b: Vec<f32>, n_in: usize, n_out: usize) -> Layer {
        debug_assert_eq!(w.len(), n_in * n_out);
        let span = w
            .chunks_exact(n_out.max(1))
            .map(|row| match (row.iter().position(|&x| x != 0.0), row.iter().rposition(|&x| x != 0.0)) {
                (Some(lo), Some(hi)) => (lo, hi + 1),
                _ => (0, 0),
            })
            .collect();
        let n_tiles = n_out.div_ceil(TILE);
        let mut tiles = vec![[0f32; TILE]; n_tiles * n_in];
        for i in 0..n_in {
            for o in 0..n_out {
                tiles[(o / TILE) * n_in + i][o % TILE] = w[i * n_out + o];
            }
        }
        b.resize(n_tiles * TILE, 0.0);
        Layer { tiles, b, span, n_in, n_out, relu: false }
    }

    /// `W[i, o]`.
    #[cfg(test)]
    fn weight(&self, i: usize, o: usize) -> f32 {
        self.tiles[(o / TILE) * self.n_in + i][o % TILE]
    }

    /// `y = relu?(b + sum_i x_i W[i, :])` over the non-zero inputs `nz` (`(i, x_i)`, `i`
    /// increasing).
    fn apply(&self, kernel: Kernel, nz: &[(u32, f32)], y: &mut Vec<f32>) {
        y.clear();
        y.extend_from_slice(&self.b);
        self.sum(kernel, y, nz);
        self.finish(y);
    }

    /// `y += sum_i x_i W[i, :]` over the non-zero inputs `nz` (`(i, x_i)`, `i` increasing), `y`
    /// padded to whole tiles (holding `b` or an earlier `sum`), a tile of outputs at a time in
    /// registers. Each output adds its terms in the order of `i`, as a row-by-row sum does, so a
    /// sum split over two runs of inputs equals the whole one; a tile skips the rows whose
    /// non-zero span misses it.
    ///
    /// `kernel` picks the instruction set the sums are compiled for (the same operations in the
    /// same order, so the same bits in each); a kernel the CPU lacks runs the portable one.
    #[allow(unsafe_code)]
    fn sum(&self, kernel: Kernel, y: &mut [f32], nz: &[(u32, f32)]) {
        #[cfg(target_arch = "x86_64")]
        if kernel.available() {
            match kernel {
                // SAFETY: `kernel.available()` says the CPU has the kernel's instruction set.
                Kernel::Avx512 => return unsafe { self.sum_avx512(y, nz) },
                // SAFETY: as above.
                Kernel::Avx2 => return unsafe { self.sum_avx2(y, nz) },
                Kernel::Portable => {}
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = kernel;
        self.sum_portable(y, nz);
    }

    /// [`Layer::sum_portable`] compiled for AVX2 (eight lanes a register; no fused
    /// multiply-add, so the same bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn sum_avx2(&self, y: &mut [f32], nz: &[(u32, f32)]) {
        self.sum_portable(y, nz);
    }

    /// [`Layer::sum_portable`] compiled for AVX-512F (sixteen lanes a register; no fused
    /// multiply-add, so the same bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn sum_avx512(&self, y: &mut [f32], nz: &[(u32, f32)]) {
        self.sum_portable(y, nz);
    }

    /// [`Layer::sum`] in the instruction set of its caller (inlined into each kernel).
    #[inline(always)]
    fn sum_portable(&self, y: &mut [f32], nz: &[(u32, f32)]) {
        debug_assert_eq!(y.len(), self.b.len());
        for (t, tile) in y.chunks_exact_mut(TILE).enumerate() {
            let (t0, t1) = (t * TILE, (t + 1) * TILE);
            let rows = &self.tiles[t * self.n_in..(t + 1) * self.n_in];
            // Four lanes per group, the shape the compiler keeps in one vector register.
            let mut acc = [[0f32; 4]; TILE / 4];
            for (a, c) in acc.iter_mut().zip(tile.chunks_exact(4)) {
                a.copy_from_slice(c);
            }
            for &(i, v) in nz {
                let (lo, hi) = self.span[i as usize];
                if hi <= t0 || lo >= t1 {
                    continue;
                }
                for (a, w) in acc.iter_mut().zip(rows[i as usize].chunks_exact(4)) {
                    a[0] += v * w[0];
                    a[1] += v * w[1];
                    a[2] += v * w[2];
                    a[3] += v * w[3];
                }
            }
            for (a, c) in acc.iter().zip(tile.chunks_exact_mut(4)) {
                c.copy_from_slice(a);
            }
        }
    }

    /// The padded sum `y` of [`Layer::sum`] as the layer's output: cut to `n_out`, ReLU applied.
    fn finish(&self, y: &mut Vec<f32>) {
        y.truncate(self.n_out);
        if self.relu {
            for o in y.iter_mut() {
                *o = o.max(0.0);
            }
        }
    }
}

/// Reusable buffers of [`Mlp::partial`] and [`Mlp::run_from`], so that a caller running the model
/// many times allocates them once; no result depends on what they held before.
#[derive(Clone, Debug, Default)]
pub(crate) struct Scratch {
    x: Vec<f32>,
    y: Vec<f32>,
    nz: Vec<(u32, f32)>,
}

/// The instruction set the evaluator's sums run in: the best the CPU has, found once at load
/// ([`Kernel::detect`]). Every kernel does the same multiplies and adds in the same order (no
/// fused multiply-add), so all give the same bits; only the register width differs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// The target's baseline (SSE2 on x86-64, four lanes).
    Portable,
    /// AVX2, eight lanes (x86-64 only).
    Avx2,
    /// AVX-512F, sixteen lanes (x86-64 only).
    Avx512,
}

impl Kernel {
    /// The widest kernel this CPU runs.
    pub fn detect() -> Kernel {
        [Kernel::Avx512, Kernel::Avx2].into_iter().find(|k| k.available()).unwrap_or(Kernel::Portable)
    }

    /// Whether this CPU runs the kernel (else [`Layer::sum`] falls back to the portable one):
    /// the one place that maps a kernel to the CPU features it needs.
    pub fn available(self) -> bool {
        match self {
            Kernel::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The kernel's name, as reports print it.
    pub fn as_str(self) -> &'static str {
        match self {
            Kernel::Portable => "portable",
            Kernel::Avx2 => "avx2",
            Kernel::Avx512 => "avx512",
        }
    }
}

/// A chain of fully connected layers with ReLU between them.
#[derive(Clone, Debug)]
pub(crate) struct Mlp {
    layers: Vec<Layer>,
    kernel: Kernel,
}

fn attr_i(node: &NodeProto, name: &str, default: i64) -> i64 {
    node.attribute.iter().find(|a| a.name == name).map_or(default, |a| a.i)
}

fn attr_f(node: &NodeProto, name: &str, default: f32) -> f32 {
    node.attribute.iter().find(|a| a.name == name).map_or(default, |a| a.f)
}

/// The `f32` values of an initializer (`FLOAT` only, raw little-endian or `float_data`).
fn floats(t: &TensorProto) -> Option<Vec<f32>> {
    const FLOAT: i32 = 1;
    if t.data_type != FLOAT || t.data_location == Some(1) {
        return None;
    }
    if !t.raw_data.is_empty() {
        if t.raw_data.len() % 4 != 0 {
            return None;
        }
        return Some(t.raw_data.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect());
    }
    Some(t.float_data.clone())
}

fn initializer<'g>(graph: &'g GraphProto, name: &str) -> Option<&'g TensorProto> {
    graph.initializer.iter().find(|t| t.name == name)
}

/// A `Gemm` node as a layer: `y = alpha * x W' + beta * c` (`transB = 1`) or `x W` (`transB = 0`).
fn gemm_layer(graph: &GraphProto, node: &NodeProto) -> Option<Layer> {
    if node.input.len() != 3 || attr_i(node, "transA", 0) != 0 {
        return None;
    }
    let (alpha, beta, trans_b) = (attr_f(node, "alpha", 1.0), attr_f(node, "beta", 1.0), attr_i(node, "transB", 0));
    let wt = initializer(graph, &node.input[1])?;
    let bt = initializer(graph, &node.input[2])?;
    let [d0, d1] = wt.dims[..] else { return None };
    let (d0, d1) = (usize::try_from(d0).ok()?, usize::try_from(d1).ok()?);
    let (n_in, n_out) = if trans_b == 1 { (d1, d0) } else { (d0, d1) };
    let raw = floats(wt)?;
    let bias = floats(bt)?;
    if raw.len() != d0 * d1 || bias.len() != n_out || bt.dims.iter().product::<i64>() != n_out as i64 {
        return None;
    }
    let mut w = vec![0f32; n_in * n_out];
    for i in 0..n_in {
        for o in 0..n_out {
            let v = if trans_b == 1 { raw[o * n_in + i] } else { raw[i * n_out + o] };
            w[i * n_out + o] = alpha * v;
        }
    }
    Some(Layer::new(w, bias.iter().map(|&x| beta * x).collect(), n_in, n_out))
}

impl Mlp {
    /// The MLP of `model` if its graph is exactly `Flatten(axis 1) -> (Gemm -> Relu)* -> Gemm`
    /// from its one input to its first output, with `input_len` values per observation.
    pub(crate) fn from_proto(model: &ModelProto, input_len: usize) -> Option<Mlp> {
        let graph = model.graph.as_ref()?;
        let input = graph.input.iter().map(|v| v.name.as_str()).find(|&n| initializer(graph, n).is_none())?;
        let output = graph.output.first()?.name.as_str();
        let mut nodes = graph.node.iter();
        let flatten = nodes.next()?;
        if flatten.op_type != "Flatten" || attr_i(flatten, "axis", 1) != 1 || flatten.input.first()? != input {
            return None;
        }
        let mut current = flatten.output.first()?.as_str();
        let mut layers: Vec<Layer> = Vec::new();
        for node in nodes {
            if node.input.first().map(String::as_str) != Some(current) || node.output.len() != 1 {
                return None;
            }
            match node.op_type.as_str() {
                "Gemm" if layers.last().is_none_or(|l| l.relu) => layers.push(gemm_layer(graph, node)?),
                "Relu" if layers.last().is_some_and(|l| !l.relu) => layers.last_mut()?.relu = true,
                _ => return None,
            }
            current = node.output[0].as_str();
        }
        let first = layers.first()?;
        let chained = layers.windows(2).all(|p| p[0].n_out == p[1].n_in);
        let last = layers.last()?;
        (current == output && first.n_in == input_len && chained && !last.relu)
            .then_some(Mlp { layers, kernel: Kernel::detect() })
    }

    /// The instruction set the sums run in.
    pub(crate) fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// The same evaluator with its sums in `kernel` (the portable one where the CPU lacks it).
    pub(crate) fn with_kernel(mut self, kernel: Kernel) -> Mlp {
        self.kernel = kernel;
        self
    }

    /// Length of a [`Mlp::partial`] (the first layer's outputs, padded to whole tiles).
    pub(crate) fn partial_len(&self) -> usize {
        self.layers[0].b.len()
    }

    /// Outputs per observation.
    pub(crate) fn n_out(&self) -> usize {
        self.layers.last().map_or(0, |l| l.n_out)
    }

    /// The outputs of `b` observations (`obs.len() == b * n_in`), row-major `(b, n_out)`.
    pub(crate) fn run(&self, obs: &[f32], b: usize) -> Vec<f32> {
        let mut out = Vec::new();
        self.run_from(obs, b, 0, |_| &self.layers[0].b, &mut Scratch::default(), &mut out);
        out
    }

    /// Appends to `out` the first layer's sum over an observation's first `x.len()` inputs,
    /// before its ReLU: `b + sum_{i < x.len()} x_i W[i, :]`, padded to whole tiles
    /// ([`Mlp::partial_len`] values; a `start` of [`Mlp::run_from`]).
    pub(crate) fn partial(&self, x: &[f32], out: &mut Vec<f32>, scratch: &mut Scratch) {
        let first = &self.layers[0];
        let n = non_zeros(x, 0, &mut scratch.nz);
        let at = out.len();
        out.extend_from_slice(&first.b);
        first.sum(self.kernel, &mut out[at..], &scratch.nz[..n]);
    }

    /// [`Mlp::run`] with observation `k`'s first layer started from `start(k)`, the
    /// [`Mlp::partial`] of its first `prefix` inputs (`b` itself for `prefix == 0`), and summed
    /// over its inputs from `prefix` on: the same outputs as [`Mlp::run`], bit for bit. The
    /// outputs replace what `out` held.
    pub(crate) fn run_from<'s>(
        &'s self,
        obs: &[f32],
        b: usize,
        prefix: usize,
        start: impl Fn(usize) -> &'s [f32],
        scratch: &mut Scratch,
        out: &mut Vec<f32>,
    ) {
        let n_in = self.layers[0].n_in;
        debug_assert_eq!(obs.len(), b * n_in);
        out.clear();
        let Scratch { x, y, nz } = scratch;
        for (k, row) in obs.chunks_exact(n_in).enumerate() {
            let n = non_zeros(&row[prefix..], prefix, nz);
            x.clear();
            x.extend_from_slice(start(k));
            self.layers[0].sum(self.kernel, x, &nz[..n]);
            self.layers[0].finish(x);
            for layer in &self.layers[1..] {
                let n = non_zeros(x, 0, nz);
                layer.apply(self.kernel, &nz[..n], y);
                std::mem::swap(x, y);
            }
            out.extend_from_slice(x);
        }
    }
}

/// The non-zero values of `x` with their indices plus `offset`, in increasing order, into
/// `nz[..n]` (its length grown to `x.len()` where shorter); returns `n`. Runs of eight zeros are
/// skipped at once (most of an observation, and many hidden units after a ReLU, are zero), and
/// the rest is compacted without a branch per value.
fn non_zeros(x: &[f32], offset: usize, nz: &mut Vec<(u32, f32)>) -> usize {
    if nz.len() < x.len() {
        nz.resize(x.len(), (0, 0.0));
    }
    let mut n = 0;
    for (c, chunk) in x.chunks(8).enumerate() {
        // `v == 0.0` exactly where the bits but the sign are all zero.
        if chunk.iter().fold(0u32, |acc, &v| acc | (v.to_bits() << 1)) == 0 {
            continue;
        }
        for (j, &v) in chunk.iter().enumerate() {
            nz[n] = ((offset + c * 8 + j) as u32, v);
            n += usize::from(v != 0.0);
        }
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dense product `relu?(x W + b)` per layer, every weight visited.
    fn dense(layers: &[Layer], x: &[f32]) -> Vec<f32> {
        let mut x = x.to_vec();
        for l in layers {
            let mut y = l.b[..l.n_out].to_vec();
            for (i, &v) in x.iter().enumerate() {
                for (o, yo) in y.iter_mut().enumerate() {
                    *yo += v * l.weight(i, o);
                }
            }
            if l.relu {
                y.iter_mut().for_each(|o| *o = o.max(0.0));
            }
            x = y;
        }
        x
    }

    #[test]
    fn spans_bound_each_rows_non_zero_weights_and_change_no_output() {
        // Layer 1 dense 3 -> 4; layer 2 block-diagonal 4 -> 4 (two 2 x 2 blocks) with an all-zero
        // row; layer 3 4 -> 2.
        let w1: Vec<f32> = (1..13).map(|k| (k as f32 * 0.37).sin()).collect();
        let mut w2 = vec![0f32; 16];
        for (i, o, v) in [(0, 0, 0.5), (0, 1, -0.25), (1, 1, 1.5), (2, 2, -0.75), (2, 3, 0.125)] {
            w2[i * 4 + o] = v;
        }
        let w3: Vec<f32> = (0..8).map(|k| (k as f32 * 0.91).cos()).collect();
        let mut layers = vec![
            Layer::new(w1, vec![0.1, -0.2, 0.3, 0.0], 3, 4),
            Layer::new(w2, vec![0.0, 0.5, -0.5, 0.25], 4, 4),
            Layer::new(w3, vec![0.01, -0.02], 4, 2),
        ];
        layers[0].relu = true;
        layers[1].relu = true;
        assert_eq!(layers[0].span, vec![(0, 4); 3]);
        assert_eq!(layers[1].span, vec![(0, 2), (1, 2), (2, 4), (0, 0)]);
        let mlp = Mlp { layers, kernel: Kernel::Portable };
        let obs = [1.0, 0.0, -2.0, 0.5, 0.25, 0.0, 0.0, 0.0, 0.0];
        let got = mlp.run(&obs, 3);
        for (k, x) in obs.chunks_exact(3).enumerate() {
            assert_eq!(&got[k * 2..k * 2 + 2], &dense(&mlp.layers, x)[..], "observation {k}");
        }
    }

    #[test]
    fn tiles_partial_tiles_and_spans_across_tiles_give_the_dense_products() {
        // 50 -> 70 -> 40 -> 5: three tiles of 32 outputs (the last one partial), then two, then
        // one. Layer 2 has blocks that cross a tile boundary (inputs 0..25 to outputs 10..35,
        // inputs 25..70 to outputs 30..40 and 0..3) and all-zero rows; inputs have runs of zeros,
        // some longer than eight, and negative zeros.
        let mut rng = crate::rng::Rng::new(11);
        let value = |rng: &mut crate::rng::Rng| (rng.f64() * 2.0 - 1.0) as f32;
        let w1: Vec<f32> = (0..50 * 70).map(|_| value(&mut rng)).collect();
        let mut w2 = vec![0f32; 70 * 40];
        for i in (0..70).filter(|i| i % 7 != 3) {
            for o in 0..40 {
                let block = if i < 25 { (10..35).contains(&o) } else { !(3..30).contains(&o) };
                if block {
                    w2[i * 40 + o] = value(&mut rng);
                }
            }
        }
        let w3: Vec<f32> = (0..40 * 5).map(|_| value(&mut rng)).collect();
        let b1: Vec<f32> = (0..70).map(|_| value(&mut rng)).collect();
        let b2: Vec<f32> = (0..40).map(|k| if k % 5 == 0 { -0.0 } else { value(&mut rng) }).collect();
        let b3: Vec<f32> = (0..5).map(|_| value(&mut rng)).collect();
        let mut layers = vec![Layer::new(w1, b1, 50, 70), Layer::new(w2, b2, 70, 40), Layer::new(w3, b3, 40, 5)];
        layers[0].relu = true;
        layers[1].relu = true;
        assert!(layers[1].span.iter().any(|&(lo, hi)| lo < 32 && hi > 32), "a span should cross a tile");
        assert!(layers[1].span.contains(&(0, 0)), "an all-zero row");
        let mut mlp = Mlp { layers, kernel: Kernel::Portable };
        let b = 6;
        let obs: Vec<f32> = (0..b * 50)
            .map(|k| match (k % 50, rng.below(4)) {
                (10..22, _) => 0.0,
                (_, 0) => value(&mut rng),
                (_, 1) => -0.0,
                _ => 0.0,
            })
            .collect();
        let got = mlp.run(&obs, b);
        assert_eq!(got.len(), b * 5);
        for (k, x) in obs.chunks_exact(50).enumerate() {
            assert_eq!(&got[k * 5..k * 5 + 5], &dense(&mlp.layers, x)[..], "observation {k}");
        }
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        // Every kernel gives the same bits (a kernel the CPU lacks runs the portable one).
        for kernel in [Kernel::Avx2, Kernel::Avx512, Kernel::Portable] {
            mlp = mlp.with_kernel(kernel);
            assert_eq!(bits(&mlp.run(&obs, b)), bits(&got), "{}", kernel.as_str());
        }
        mlp = mlp.with_kernel(Kernel::detect());
        // The first layer started from the partial sum of a prefix gives the same bits.
        for prefix in [0, 1, 7, 8, 20, 33, 49, 50] {
            // One scratch for every call, as the learned policy keeps one: what it held before
            // changes nothing.
            let mut scratch = Scratch::default();
            let partials: Vec<Vec<f32>> = obs
                .chunks_exact(50)
                .map(|x| {
                    let mut p = Vec::new();
                    mlp.partial(&x[..prefix], &mut p, &mut scratch);
                    p
                })
                .collect();
            let mut split = vec![f32::NAN; 3];
            mlp.run_from(&obs, b, prefix, |k| &partials[k], &mut scratch, &mut split);
            assert_eq!(bits(&split), bits(&got), "prefix {prefix}");
        }
    }
}
