//! Architectures, parameter layout, initialisation, prediction and JSON files.

use std::ops::Range;
use std::path::Path;

use rand::RngExt;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::engine::{self, Workspace};
use crate::{Activation, Loss, NnError, Scalar, Table};

/// One dense layer: its width, its activation, and the dropout rate applied to its output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LayerSpec {
    /// Number of units (outputs) of the layer.
    pub units: usize,
    /// Non-linearity applied after the affine map.
    pub activation: Activation,
    /// Probability of zeroing each output during training (and in sampled predictions);
    /// kept outputs are scaled by `1 / (1 - dropout)` ("inverted" dropout).
    #[serde(default)]
    pub dropout: f64,
}

impl LayerSpec {
    /// A layer without dropout.
    pub fn new(units: usize, activation: Activation) -> Self {
        Self {
            units,
            activation,
            dropout: 0.0,
        }
    }
}

/// The shape of a network: an optional shared trunk of dense layers, then one or more
/// heads that all read the trunk's output (or the input, when the trunk is empty). The
/// network's output is the heads' outputs side by side, head 0 first.
///
/// A plain multi-layer perceptron is one head ([`Architecture::mlp`]); the heteroscedastic
/// split network is two heads on the shared input ([`Architecture::split`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Architecture {
    /// Width of the input.
    pub inputs: usize,
    /// Layers shared by every head, in order.
    #[serde(default)]
    pub trunk: Vec<LayerSpec>,
    /// The heads, each a non-empty list of layers; the last layer of each is an output layer.
    pub heads: Vec<Vec<LayerSpec>>,
}

impl Architecture {
    /// A single-head network: `hidden` layers with `activation`, then a linear output layer.
    pub fn mlp(inputs: usize, hidden: &[usize], activation: Activation, outputs: usize) -> Self {
        Self {
            inputs,
            trunk: Vec::new(),
            heads: vec![head(hidden, activation, outputs)],
        }
    }

    /// Two heads on the shared input, each with its own `hidden` layers: head 0 has
    /// `mean_outputs` linear outputs, head 1 `variance_outputs` (raw values a loss such as
    /// [`Loss::GaussianNll`] maps to variances).
    pub fn split(
        inputs: usize,
        hidden: &[usize],
        activation: Activation,
        mean_outputs: usize,
        variance_outputs: usize,
    ) -> Self {
        Self {
            inputs,
            trunk: Vec::new(),
            heads: vec![
                head(hidden, activation, mean_outputs),
                head(hidden, activation, variance_outputs),
            ],
        }
    }

    /// Sets dropout rate `p` on every hidden layer (every layer except the heads' last).
    pub fn with_hidden_dropout(mut self, p: f64) -> Self {
        for layer in &mut self.trunk {
            layer.dropout = p;
        }
        for head in &mut self.heads {
            let hidden = head.len().saturating_sub(1);
            for layer in &mut head[..hidden] {
                layer.dropout = p;
            }
        }
        self
    }

    /// Width of the output: the sum of the heads' output widths.
    pub fn outputs(&self) -> usize {
        self.heads
            .iter()
            .filter_map(|h| h.last())
            .map(|l| l.units)
            .sum()
    }

    /// Checks that the network can be built.
    pub fn validate(&self) -> Result<(), NnError> {
        let bad = |m: String| Err(NnError::Architecture(m));
        if self.inputs == 0 {
            return bad("the input has zero width".into());
        }
        if self.heads.is_empty() {
            return bad("a network needs at least one head".into());
        }
        if let Some(h) = self.heads.iter().position(Vec::is_empty) {
            return bad(format!("head {h} has no layers"));
        }
        let all = self.trunk.iter().chain(self.heads.iter().flatten());
        for (i, layer) in all.enumerate() {
            if layer.units == 0 {
                return bad(format!("layer {i} has zero units"));
            }
            if !(0.0..1.0).contains(&layer.dropout) {
                return bad(format!(
                    "layer {i}: dropout {} is not in [0, 1)",
                    layer.dropout
                ));
            }
        }
        Ok(())
    }
}

fn head(hidden: &[usize], activation: Activation, outputs: usize) -> Vec<LayerSpec> {
    hidden
        .iter()
        .map(|&units| LayerSpec::new(units, activation))
        .chain(std::iter::once(LayerSpec::new(
            outputs,
            Activation::Identity,
        )))
        .collect()
}

/// A set of parameters that training can freeze: the shared trunk, or one head.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParamGroup {
    /// The shared trunk layers.
    Trunk,
    /// Head `i` (its hidden and output layers).
    Head(usize),
}

/// How the initial weights and biases are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Init {
    /// PyTorch's default for linear layers: weights and biases uniform in
    /// `[-1/sqrt(fan_in), 1/sqrt(fan_in)]`.
    KaimingUniform,
    /// Weights and biases from the Gaussian prior `N(0, variance_scale / fan_in)`, as
    /// anchored ensembles draw their anchors.
    GaussianPrior {
        /// Prior variance times the layer's fan-in (1 gives `sigma_prior^2 = 1/fan_in`).
        variance_scale: f64,
    },
}

impl Init {
    /// The variance of one initial parameter of a layer with `fan_in` inputs.
    pub fn variance(self, fan_in: usize) -> f64 {
        let fan_in = fan_in as f64;
        match self {
            // Uniform on [-b, b] has variance b^2 / 3.
            Init::KaimingUniform => 1.0 / (3.0 * fan_in),
            Init::GaussianPrior { variance_scale } => variance_scale / fan_in,
        }
    }

    fn draw(self, fan_in: usize, rng: &mut ChaCha8Rng) -> f64 {
        match self {
            Init::KaimingUniform => {
                let bound = 1.0 / (fan_in as f64).sqrt();
                rng.random_range(-bound..=bound)
            }
            Init::GaussianPrior { .. } => {
                let z: f64 = StandardNormal.sample(rng);
                z * self.variance(fan_in).sqrt()
            }
        }
    }
}

/// Where a layer reads its input from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Source {
    Input,
    Layer(usize),
}

/// A layer's place in the flat parameter vector and the computation graph.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Layer {
    pub fan_in: usize,
    pub fan_out: usize,
    pub activation: Activation,
    pub dropout: f64,
    /// Start of this layer's parameters: `fan_out x fan_in` weights (row-major, PyTorch's
    /// layout), then `fan_out` biases.
    pub offset: usize,
    pub group: ParamGroup,
    pub source: Source,
    /// First network-output column, for a head's last layer.
    pub output_col: Option<usize>,
}

impl Layer {
    pub fn weights(&self) -> Range<usize> {
        self.offset..self.offset + self.fan_in * self.fan_out
    }

    pub fn biases(&self) -> Range<usize> {
        let start = self.offset + self.fan_in * self.fan_out;
        start..start + self.fan_out
    }

    pub fn params(&self) -> Range<usize> {
        self.offset..self.biases().end
    }
}

/// Flattens an architecture into layers in topological order: trunk, then head 0, head 1...
fn layout(arch: &Architecture) -> Result<Vec<Layer>, NnError> {
    arch.validate()?;
    let mut layers = Vec::new();
    let mut offset = 0;
    let mut push = |spec: &LayerSpec, fan_in, source, group, output_col, layers: &mut Vec<_>| {
        layers.push(Layer {
            fan_in,
            fan_out: spec.units,
            activation: spec.activation,
            dropout: spec.dropout,
            offset,
            group,
            source,
            output_col,
        });
        offset += (fan_in + 1) * spec.units;
    };
    let (mut source, mut width) = (Source::Input, arch.inputs);
    for spec in &arch.trunk {
        push(spec, width, source, ParamGroup::Trunk, None, &mut layers);
        (source, width) = (Source::Layer(layers.len() - 1), spec.units);
    }
    let (trunk_source, trunk_width) = (source, width);
    let mut output_col = 0;
    for (h, specs) in arch.heads.iter().enumerate() {
        (source, width) = (trunk_source, trunk_width);
        for (i, spec) in specs.iter().enumerate() {
            let out = (i + 1 == specs.len()).then_some(output_col);
            push(spec, width, source, ParamGroup::Head(h), out, &mut layers);
            (source, width) = (Source::Layer(layers.len() - 1), spec.units);
        }
        output_col += width;
    }
    Ok(layers)
}

/// A dense feed-forward network: an [`Architecture`] and its parameters in one flat
/// vector (per layer: weights row-major `fan_out x fan_in`, then biases).
///
/// Generic over the [`Scalar`]; plain `Network` is `Network<f32>`, the default precision.
///
/// Serialises to JSON as `{"architecture": ..., "params": [...]}`; loading validates the
/// architecture and the parameter count and reproduces predictions bit for bit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(
    bound = "T: Scalar",
    try_from = "NetworkFile<T>",
    into = "NetworkFile<T>"
)]
pub struct Network<T: Scalar = f32> {
    arch: Architecture,
    layers: Vec<Layer>,
    params: Vec<T>,
}

#[derive(Serialize, Deserialize)]
#[serde(bound = "T: Scalar")]
struct NetworkFile<T: Scalar> {
    architecture: Architecture,
    params: Vec<T>,
}

impl<T: Scalar> TryFrom<NetworkFile<T>> for Network<T> {
    type Error = NnError;
    fn try_from(file: NetworkFile<T>) -> Result<Self, NnError> {
        Network::from_params(file.architecture, file.params)
    }
}

impl<T: Scalar> From<Network<T>> for NetworkFile<T> {
    fn from(net: Network<T>) -> Self {
        NetworkFile {
            architecture: net.arch,
            params: net.params,
        }
    }
}

impl<T: Scalar> Network<T> {
    /// Builds a network and draws its parameters with `init` from `rng`.
    pub fn new(arch: Architecture, init: Init, rng: &mut ChaCha8Rng) -> Result<Self, NnError> {
        let layers = layout(&arch)?;
        let count = layers.last().map_or(0, |l| l.params().end);
        let mut params = Vec::with_capacity(count);
        for layer in &layers {
            for _ in layer.params() {
                params.push(T::from_f64(init.draw(layer.fan_in, rng)));
            }
        }
        Ok(Self {
            arch,
            layers,
            params,
        })
    }

    /// A network with given parameters (in this type's flat layout).
    pub fn from_params(arch: Architecture, params: Vec<T>) -> Result<Self, NnError> {
        let layers = layout(&arch)?;
        let count = layers.last().map_or(0, |l| l.params().end);
        if params.len() != count {
            return Err(NnError::Shape(format!(
                "the architecture has {count} parameters, {} were given",
                params.len()
            )));
        }
        if let Some(i) = params.iter().position(|p| !p.is_finite()) {
            return Err(NnError::NonFinite(format!("parameter {i} is not finite")));
        }
        Ok(Self {
            arch,
            layers,
            params,
        })
    }

    /// The architecture.
    pub fn architecture(&self) -> &Architecture {
        &self.arch
    }

    /// Input width.
    pub fn inputs(&self) -> usize {
        self.arch.inputs
    }

    /// Output width (all heads).
    pub fn outputs(&self) -> usize {
        self.arch.outputs()
    }

    /// All parameters, layer after layer.
    pub fn params(&self) -> &[T] {
        &self.params
    }

    /// All parameters, mutably (the layout is fixed by the architecture).
    pub fn params_mut(&mut self) -> &mut [T] {
        &mut self.params
    }

    /// Number of dense layers (trunk and all heads).
    pub fn layer_count(&self) -> usize {
        self.layers.len()
    }

    /// Each layer's parameter range in [`Network::params`] and its fan-in, in layer order.
    pub fn layer_params(&self) -> impl ExactSizeIterator<Item = (Range<usize>, usize)> + '_ {
        self.layers.iter().map(|l| (l.params(), l.fan_in))
    }

    pub(crate) fn layers(&self) -> &[Layer] {
        &self.layers
    }

    /// Outputs for every row of `x`, without dropout.
    pub fn predict(&self, x: &Table<T>) -> Result<Table<T>, NnError> {
        self.predict_impl(x, None)
    }

    /// Outputs for every row of `x` with dropout on, masks drawn from `rng` (one Monte
    /// Carlo sample of an MC-dropout network).
    pub fn predict_sampled(&self, x: &Table<T>, rng: &mut ChaCha8Rng) -> Result<Table<T>, NnError> {
        self.predict_impl(x, Some(rng))
    }

    fn predict_impl(
        &self,
        x: &Table<T>,
        mut rng: Option<&mut ChaCha8Rng>,
    ) -> Result<Table<T>, NnError> {
        self.check_inputs(x)?;
        const CHUNK: usize = 256;
        let mut ws = Workspace::new(self, CHUNK.min(x.rows()).max(1));
        let mut out = Table::zeros(x.rows(), self.outputs());
        let (n_in, n_out) = (self.inputs(), self.outputs());
        for (xs, ys) in x
            .as_slice()
            .chunks(CHUNK * n_in)
            .zip(out.as_mut_slice().chunks_mut(CHUNK * n_out))
        {
            let rows = xs.len() / n_in;
            engine::forward(self, &mut ws, xs, rows, rng.as_deref_mut());
            ys.copy_from_slice(&ws.output()[..rows * n_out]);
        }
        Ok(out)
    }

    /// The mean `loss` over the rows of `(x, y)` and its gradient with respect to every
    /// parameter (no dropout unless `dropout_rng` is given, nothing frozen). Training uses
    /// the same code path; this entry point exists for gradient checks and diagnostics.
    pub fn gradient(
        &self,
        x: &Table<T>,
        y: &Table<T>,
        loss: Loss,
        dropout_rng: Option<&mut ChaCha8Rng>,
    ) -> Result<(f64, Vec<T>), NnError> {
        self.check_inputs(x)?;
        loss.check(self.outputs(), y)?;
        if y.rows() != x.rows() {
            return Err(NnError::Shape(format!(
                "{} input rows but {} target rows",
                x.rows(),
                y.rows()
            )));
        }
        let mut ws = Workspace::new(self, x.rows().max(1));
        let mut grads = vec![T::ZERO; self.params.len()];
        let frozen = vec![false; self.layers.len()];
        let plan = engine::BackwardPlan::new(self, &frozen);
        let value = engine::loss_and_gradient(
            self,
            &mut ws,
            &plan,
            (x.as_slice(), y.as_slice(), x.rows()),
            loss,
            dropout_rng,
            &mut grads,
        );
        Ok((value, grads))
    }

    pub(crate) fn check_inputs(&self, x: &Table<T>) -> Result<(), NnError> {
        if x.cols() != self.inputs() {
            return Err(NnError::Shape(format!(
                "the network takes {} inputs, the data has {} columns",
                self.inputs(),
                x.cols()
            )));
        }
        if let Some((r, c)) = x.first_non_finite() {
            return Err(NnError::NonFinite(format!("input row {r}, column {c}")));
        }
        Ok(())
    }

    /// The network as JSON.
    pub fn to_json(&self) -> Result<String, NnError> {
        Ok(serde_json::to_string(self)?)
    }

    /// A network from [`Network::to_json`] output.
    pub fn from_json(text: &str) -> Result<Self, NnError> {
        Ok(serde_json::from_str(text)?)
    }

    /// Writes the network as JSON to `path`.
    pub fn save(&self, path: &Path) -> Result<(), NnError> {
        std::fs::write(path, self.to_json()?).map_err(|source| NnError::Io {
            path: path.display().to_string(),
            source,
        })
    }

    /// Reads a network written by [`Network::save`].
    pub fn load(path: &Path) -> Result<Self, NnError> {
        let text = std::fs::read_to_string(path).map_err(|source| NnError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_json(&text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seeded_rng;

    fn sample(init: Init, fan_in: usize) -> Vec<f64> {
        let mut rng = seeded_rng(3, 0);
        (0..20_000).map(|_| init.draw(fan_in, &mut rng)).collect()
    }

    #[test]
    fn kaiming_uniform_matches_pytorch_bounds_and_variance() {
        let values = sample(Init::KaimingUniform, 16);
        assert!(values.iter().all(|v| v.abs() <= 0.25));
        let var = values.iter().map(|v| v * v).sum::<f64>() / values.len() as f64;
        let expected = Init::KaimingUniform.variance(16);
        assert!((var / expected - 1.0).abs() < 0.03, "{var} vs {expected}");
    }

    #[test]
    fn gaussian_prior_has_the_prior_variance() {
        let init = Init::GaussianPrior {
            variance_scale: 2.0,
        };
        let values = sample(init, 8);
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        let var = values.iter().map(|v| v * v).sum::<f64>() / values.len() as f64;
        assert!(mean.abs() < 0.01);
        assert!((var / 0.25 - 1.0).abs() < 0.03, "{var}");
    }

    #[test]
    fn layout_puts_heads_after_the_trunk_and_outputs_side_by_side() {
        let mut arch = Architecture::split(3, &[4], Activation::Relu, 2, 5);
        arch.trunk = vec![LayerSpec::new(6, Activation::Tanh)];
        let layers = layout(&arch).unwrap();
        let summary: Vec<_> = layers
            .iter()
            .map(|l| (l.fan_in, l.fan_out, l.group, l.source, l.output_col))
            .collect();
        assert_eq!(
            summary,
            vec![
                (3, 6, ParamGroup::Trunk, Source::Input, None),
                (6, 4, ParamGroup::Head(0), Source::Layer(0), None),
                (4, 2, ParamGroup::Head(0), Source::Layer(1), Some(0)),
                (6, 4, ParamGroup::Head(1), Source::Layer(0), None),
                (4, 5, ParamGroup::Head(1), Source::Layer(3), Some(2)),
            ]
        );
        assert_eq!(layers[1].offset, 3 * 6 + 6);
        assert_eq!(arch.outputs(), 7);
    }
}
