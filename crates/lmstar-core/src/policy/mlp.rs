//! A native evaluator for exported multilayer perceptrons: `Flatten -> (Gemm -> Relu)* -> Gemm`,
//! the graph `lmstar export` writes for the `local` preset (docs/model-card.md).
//!
//! The agent-centred observation is mostly zeros (a few free cells' cost-to-go values, a few
//! agents), and so is every hidden layer after its ReLU. Each layer is therefore computed as a
//! sum of weight rows over its non-zero inputs only (`out = b + sum_i x_i * W[i, :]`, each row
//! contiguous), which at the batch sizes LM* produces (1-10 observations) is several times
//! faster than a dense matrix product. Each row also records the span of its non-zero weights,
//! so a layer whose rows are mostly zeros at either end (the block-diagonal hidden layers of a
//! seeds' mean, `lmstar export A B C`, docs/model-card.md) costs what its blocks cost; a dense
//! row's span is the whole row. [`super::learned::PolicyModel`] uses it where the graph
//! has exactly this shape and its outputs agree with tract's at load; any other graph runs
//! through tract.

use tract_onnx::pb::{GraphProto, ModelProto, NodeProto, TensorProto};

/// One fully connected layer, weights stored input-major (`w[i * n_out + o]`); `span[i]` is the
/// range of outputs where row `i` has non-zero weights (`(0, 0)` for an all-zero row).
#[derive(Clone, Debug)]
struct Layer {
    w: Vec<f32>,
    b: Vec<f32>,
    span: Vec<(usize, usize)>,
    n_in: usize,
    n_out: usize,
    relu: bool,
}

impl Layer {
    fn new(w: Vec<f32>, b: Vec<f32>, n_in: usize, n_out: usize) -> Layer {
        debug_assert_eq!(w.len(), n_in * n_out);
        let span = w
            .chunks_exact(n_out.max(1))
            .map(|row| match (row.iter().position(|&x| x != 0.0), row.iter().rposition(|&x| x != 0.0)) {
                (Some(lo), Some(hi)) => (lo, hi + 1),
                _ => (0, 0),
            })
            .collect();
        Layer { w, b, span, n_in, n_out, relu: false }
    }
}

/// A chain of fully connected layers with ReLU between them.
#[derive(Clone, Debug)]
pub(crate) struct Mlp {
    layers: Vec<Layer>,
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
        (current == output && first.n_in == input_len && chained && !last.relu).then_some(Mlp { layers })
    }

    /// Outputs per observation.
    pub(crate) fn n_out(&self) -> usize {
        self.layers.last().map_or(0, |l| l.n_out)
    }

    /// The outputs of `b` observations (`obs.len() == b * n_in`), row-major `(b, n_out)`.
    pub(crate) fn run(&self, obs: &[f32], b: usize) -> Vec<f32> {
        let n_in = self.layers[0].n_in;
        debug_assert_eq!(obs.len(), b * n_in);
        let mut out = Vec::with_capacity(b * self.n_out());
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for row in obs.chunks_exact(n_in) {
            x.clear();
            x.extend_from_slice(row);
            for layer in &self.layers {
                y.clear();
                y.extend_from_slice(&layer.b);
                for (i, &v) in x.iter().enumerate() {
                    if v != 0.0 {
                        // Outside the span the weights are zero: skipping them changes no sum.
                        let (lo, hi) = layer.span[i];
                        let w = &layer.w[i * layer.n_out + lo..i * layer.n_out + hi];
                        for (o, &wi) in y[lo..hi].iter_mut().zip(w) {
                            *o += v * wi;
                        }
                    }
                }
                if layer.relu {
                    for o in y.iter_mut() {
                        *o = o.max(0.0);
                    }
                }
                std::mem::swap(&mut x, &mut y);
            }
            out.extend_from_slice(&x);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dense product `relu?(x W + b)` per layer, every weight visited.
    fn dense(layers: &[Layer], x: &[f32]) -> Vec<f32> {
        let mut x = x.to_vec();
        for l in layers {
            let mut y = l.b.clone();
            for (i, &v) in x.iter().enumerate() {
                for (o, yo) in y.iter_mut().enumerate() {
                    *yo += v * l.w[i * l.n_out + o];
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
        let mlp = Mlp { layers };
        let obs = [1.0, 0.0, -2.0, 0.5, 0.25, 0.0, 0.0, 0.0, 0.0];
        let got = mlp.run(&obs, 3);
        for (k, x) in obs.chunks_exact(3).enumerate() {
            assert_eq!(&got[k * 2..k * 2 + 2], &dense(&mlp.layers, x)[..], "observation {k}");
        }
    }
}
