//! The batched forward and backward passes over preallocated buffers.
//!
//! Every buffer is sized once for a maximum batch (`Workspace::new`) and reused: a
//! training step allocates nothing. Matrix products go through faer with `Par::Seq` on
//! views of these buffers (see the crate docs for the measured kernel choice); everything
//! else is plain loops in a fixed order, so a step is deterministic.

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use rand::Rng;
use rand::rngs::ChaCha8Rng;

use crate::network::{Layer, Source};
use crate::{Loss, Network, Scalar};

/// Per-layer activations and gradients for batches of up to `capacity` rows.
pub(crate) struct Workspace<T> {
    capacity: usize,
    /// Pre-activations `z`, `capacity x fan_out` per layer.
    z: Vec<Vec<T>>,
    /// Activations `a = f(z)` before dropout.
    a: Vec<Vec<T>>,
    /// Dropout masks (0 or `1/(1-p)`) and masked activations; empty for layers without
    /// dropout.
    mask: Vec<Vec<T>>,
    dropped: Vec<Vec<T>>,
    /// Whether the last forward pass applied dropout (masks are valid).
    sampled: bool,
    /// Gradients with respect to each layer's output, then (in place) its pre-activation.
    grad: Vec<Vec<T>>,
    output: Vec<T>,
    output_grad: Vec<T>,
}

impl<T: Scalar> Workspace<T> {
    pub fn new(net: &Network<T>, capacity: usize) -> Self {
        let per_layer = |with: fn(&Layer) -> bool| -> Vec<Vec<T>> {
            net.layers()
                .iter()
                .map(|l| {
                    let n = if with(l) { capacity * l.fan_out } else { 0 };
                    vec![T::ZERO; n]
                })
                .collect()
        };
        Self {
            capacity,
            z: per_layer(|_| true),
            a: per_layer(|_| true),
            mask: per_layer(|l| l.dropout > 0.0),
            dropped: per_layer(|l| l.dropout > 0.0),
            sampled: false,
            grad: per_layer(|_| true),
            output: vec![T::ZERO; capacity * net.outputs()],
            output_grad: vec![T::ZERO; capacity * net.outputs()],
        }
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The network output of the last forward pass (`rows x outputs`, row-major).
    pub fn output(&self) -> &[T] {
        &self.output
    }
}

fn view<T: Scalar>(data: &[T], rows: usize, cols: usize) -> MatRef<'_, T> {
    MatRef::from_row_major_slice(&data[..rows * cols], rows, cols)
}

fn view_mut<T: Scalar>(data: &mut [T], rows: usize, cols: usize) -> MatMut<'_, T> {
    MatMut::from_row_major_slice_mut(&mut data[..rows * cols], rows, cols)
}

/// `z = input W^T + b` for `rows` rows.
fn dense_forward<T: Scalar>(input: &[T], rows: usize, layer: &Layer, params: &[T], z: &mut [T]) {
    let bias = &params[layer.biases()];
    for row in z[..rows * layer.fan_out].chunks_exact_mut(layer.fan_out) {
        row.copy_from_slice(bias);
    }
    let w = view(&params[layer.weights()], layer.fan_out, layer.fan_in);
    matmul(
        view_mut(z, rows, layer.fan_out),
        Accum::Add,
        view(input, rows, layer.fan_in),
        w.transpose(),
        T::ONE,
        Par::Seq,
    );
}

/// Runs the network on `rows` rows of `x`, leaving every activation in `ws` and the
/// output in `ws.output`. With `rng`, layers with dropout draw fresh masks.
pub(crate) fn forward<T: Scalar>(
    net: &Network<T>,
    ws: &mut Workspace<T>,
    x: &[T],
    rows: usize,
    mut rng: Option<&mut ChaCha8Rng>,
) {
    debug_assert!(rows <= ws.capacity);
    ws.sampled = rng.is_some();
    let params = net.params();
    let n_out = net.outputs();
    for (l, layer) in net.layers().iter().enumerate() {
        let n = rows * layer.fan_out;
        let input: &[T] = match layer.source {
            Source::Input => x,
            Source::Layer(s) => layer_output(&ws.a, &ws.dropped, ws.sampled, s, &net.layers()[s]),
        };
        dense_forward(input, rows, layer, params, &mut ws.z[l]);
        layer
            .activation
            .apply_slice(&ws.z[l][..n], &mut ws.a[l][..n]);
        if let (Some(rng), true) = (rng.as_deref_mut(), layer.dropout > 0.0) {
            draw_mask(&mut ws.mask[l][..n], layer.dropout, rng);
            for ((d, &a), &m) in ws.dropped[l][..n]
                .iter_mut()
                .zip(&ws.a[l][..n])
                .zip(&ws.mask[l][..n])
            {
                *d = a * m;
            }
        }
        if let Some(col) = layer.output_col {
            let src = layer_output(&ws.a, &ws.dropped, ws.sampled, l, layer);
            for (r, row) in src[..n].chunks_exact(layer.fan_out).enumerate() {
                ws.output[r * n_out + col..r * n_out + col + layer.fan_out].copy_from_slice(row);
            }
        }
    }
}

/// Inverted dropout: each entry is 0 with probability `p`, else `1 / (1 - p)`.
fn draw_mask<T: Scalar>(mask: &mut [T], p: f64, rng: &mut ChaCha8Rng) {
    // Compare raw 32-bit draws with p * 2^32: one draw per unit, no float conversion.
    let threshold = (p * 4_294_967_296.0) as u64;
    let keep = T::from_f64(1.0 / (1.0 - p));
    for m in mask {
        *m = if u64::from(rng.next_u32()) < threshold {
            T::ZERO
        } else {
            keep
        };
    }
}

/// Which layers a backward pass must visit, given the frozen ones.
pub(crate) struct BackwardPlan {
    /// Parameter gradients are wanted for this layer.
    trainable: Vec<bool>,
    /// The gradient must flow through this layer into its input layer.
    propagate: Vec<bool>,
}

impl BackwardPlan {
    pub fn new<T: Scalar>(net: &Network<T>, frozen: &[bool]) -> Self {
        let layers = net.layers();
        let mut propagate = vec![false; layers.len()];
        for (l, layer) in layers.iter().enumerate() {
            if let Source::Layer(s) = layer.source {
                propagate[l] = !frozen[s] || propagate[s];
            }
        }
        Self {
            trainable: frozen.iter().map(|f| !f).collect(),
            propagate,
        }
    }
}

/// Back-propagates `ws.output_grad` (set by the loss) through the network, writing the
/// gradient of every trainable layer into `grads` (other ranges are left untouched).
pub(crate) fn backward<T: Scalar>(
    net: &Network<T>,
    ws: &mut Workspace<T>,
    plan: &BackwardPlan,
    x: &[T],
    rows: usize,
    grads: &mut [T],
) {
    let layers = net.layers();
    let params = net.params();
    let n_out = net.outputs();
    for (l, layer) in layers.iter().enumerate() {
        if plan.trainable[l] || plan.propagate[l] {
            ws.grad[l][..rows * layer.fan_out].fill(T::ZERO);
        }
    }
    for (l, layer) in layers.iter().enumerate() {
        if let Some(col) = layer.output_col {
            if !(plan.trainable[l] || plan.propagate[l]) {
                continue;
            }
            for (r, g) in ws.grad[l][..rows * layer.fan_out]
                .chunks_exact_mut(layer.fan_out)
                .enumerate()
            {
                g.copy_from_slice(
                    &ws.output_grad[r * n_out + col..r * n_out + col + layer.fan_out],
                );
            }
        }
    }
    for (l, layer) in layers.iter().enumerate().rev() {
        if !(plan.trainable[l] || plan.propagate[l]) {
            continue;
        }
        let n = rows * layer.fan_out;
        let (before, rest) = ws.grad.split_at_mut(l);
        let g = &mut rest[0][..n];
        if ws.sampled && layer.dropout > 0.0 {
            for (gi, &m) in g.iter_mut().zip(&ws.mask[l][..n]) {
                *gi *= m;
            }
        }
        layer
            .activation
            .backprop_slice(&ws.z[l][..n], &ws.a[l][..n], g);
        let input: &[T] = match layer.source {
            Source::Input => x,
            Source::Layer(s) => layer_output(&ws.a, &ws.dropped, ws.sampled, s, &layers[s]),
        };
        if plan.trainable[l] {
            let gz = view(&*g, rows, layer.fan_out);
            let (w_grad, b_grad) = grads[layer.params()].split_at_mut(layer.fan_in * layer.fan_out);
            matmul(
                view_mut(w_grad, layer.fan_out, layer.fan_in),
                Accum::Replace,
                gz.transpose(),
                view(input, rows, layer.fan_in),
                T::ONE,
                Par::Seq,
            );
            b_grad.fill(T::ZERO);
            for row in g.chunks_exact(layer.fan_out) {
                for (b, &v) in b_grad.iter_mut().zip(row) {
                    *b += v;
                }
            }
        }
        if let (Source::Layer(s), true) = (layer.source, plan.propagate[l]) {
            let w = view(&params[layer.weights()], layer.fan_out, layer.fan_in);
            matmul(
                view_mut(&mut before[s], rows, layer.fan_in),
                Accum::Add,
                view(&*g, rows, layer.fan_out),
                w,
                T::ONE,
                Par::Seq,
            );
        }
    }
}

/// The output of layer `l` as the next layer sees it: after dropout when the pass was
/// sampled, else the plain activation. Takes the fields, not the workspace, so callers can
/// write other fields meanwhile.
fn layer_output<'a, T>(
    a: &'a [Vec<T>],
    dropped: &'a [Vec<T>],
    sampled: bool,
    l: usize,
    layer: &Layer,
) -> &'a [T] {
    if sampled && layer.dropout > 0.0 {
        &dropped[l]
    } else {
        &a[l]
    }
}

/// One forward and backward pass on a batch `(x, y, rows)`: returns the mean loss and
/// writes the parameter gradient into `grads`.
pub(crate) fn loss_and_gradient<T: Scalar>(
    net: &Network<T>,
    ws: &mut Workspace<T>,
    plan: &BackwardPlan,
    (x, y, rows): (&[T], &[T], usize),
    loss: Loss,
    rng: Option<&mut ChaCha8Rng>,
    grads: &mut [T],
) -> f64 {
    forward(net, ws, x, rows, rng);
    let n_out = net.outputs();
    let value = loss.evaluate(
        &ws.output[..rows * n_out],
        n_out,
        y,
        Some(&mut ws.output_grad[..rows * n_out]),
    );
    backward(net, ws, plan, x, rows, grads);
    value
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Activation, Architecture, Init, seeded_rng};

    #[test]
    fn masks_drop_the_requested_fraction_and_scale_the_rest() {
        let mut mask = vec![0.0f64; 100_000];
        draw_mask(&mut mask, 0.3, &mut seeded_rng(1, 0));
        let dropped = mask.iter().filter(|m| **m == 0.0).count() as f64 / mask.len() as f64;
        assert!((dropped - 0.3).abs() < 0.01, "{dropped}");
        assert!(mask.iter().all(|m| *m == 0.0 || *m == 1.0 / 0.7));
    }

    /// A backward pass with some layers frozen gives the trainable layers exactly the
    /// gradient of the full pass, and stops where nothing upstream trains.
    #[test]
    fn frozen_layers_do_not_change_the_trainable_gradient() {
        let mut arch = Architecture::split(2, &[5], Activation::Tanh, 1, 1);
        arch.trunk = vec![crate::LayerSpec::new(4, Activation::Relu)];
        let net: Network<f64> =
            Network::new(arch, Init::KaimingUniform, &mut seeded_rng(2, 0)).unwrap();
        let rows = 6;
        let x: Vec<f64> = (0..rows * 2).map(|i| (i as f64 * 0.37).sin()).collect();
        let y: Vec<f64> = (0..rows).map(|i| (i as f64 * 0.11).cos()).collect();
        let loss = Loss::GaussianNll {
            variance_floor: 1e-3,
        };
        let gradient = |frozen: &[bool]| {
            let mut ws = Workspace::new(&net, rows);
            let plan = BackwardPlan::new(&net, frozen);
            let mut grads = vec![f64::NAN; net.params().len()];
            loss_and_gradient(&net, &mut ws, &plan, (&x, &y, rows), loss, None, &mut grads);
            (plan, grads)
        };
        let (_, full) = gradient(&[false; 5]);
        // Layers: trunk, head 0 (hidden, out), head 1 (hidden, out). Freeze trunk and head 0.
        let frozen = [true, true, true, false, false];
        let (plan, partial) = gradient(&frozen);
        // Only head 1's output layer passes a gradient on (into head 1's hidden layer).
        assert_eq!(plan.propagate, vec![false, false, false, false, true]);
        for (l, layer) in net.layers().iter().enumerate() {
            for i in layer.params() {
                if frozen[l] {
                    assert!(partial[i].is_nan(), "frozen layer {l} was written");
                } else {
                    assert_eq!(partial[i], full[i]);
                }
            }
        }
        // With only the trunk trainable, both frozen heads still carry its gradient.
        let (plan, partial) = gradient(&[false, true, true, true, true]);
        assert_eq!(plan.propagate, vec![false, true, true, true, true]);
        let trunk = net.layers()[0].params();
        assert_eq!(partial[trunk.clone()], full[trunk]);
    }
}
