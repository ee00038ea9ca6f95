//! Small dense neural networks, built for the sizes Concord trains: 1-4 hidden layers of
//! 16-256 units on 10^2..10^6 rows, where a framework's per-step overhead would dominate.
//!
//! A [`Network`] is an [`Architecture`] (an optional shared trunk of dense layers, then one
//! or more heads; [`Architecture::mlp`] and the two-branch [`Architecture::split`]) and
//! one flat parameter vector in PyTorch's layout. [`Init`] draws it Kaiming-uniform
//! (PyTorch's default) or from a per-layer Gaussian prior. A [`Trainer`] runs mini-batch
//! training per a [`TrainConfig`]: a [`Loss`] (MSE, 1-D Gaussian NLL, full-covariance
//! Gaussian NLL through a Cholesky factor, softmax cross-entropy), an [`Optimiser`] (Adam
//! `1e-3, 0.9, 0.999, 1e-8` by default, or SGD), frozen [`ParamGroup`]s, optional
//! [`EarlyStopping`] on a validation split, an optional [`Penalty`] (per-layer L2,
//! anchored L2), and inverted dropout from [`LayerSpec::dropout`].
//! [`Network::predict`] never drops units; [`Network::predict_sampled`] does (MC dropout).
//! Data goes in and out as row-major [`Table`]s. Every random draw comes from a
//! [`seeded_rng`] the caller passes; the same seed gives bitwise the same weights. Networks
//! are `f32` by default; `f64` exists for gradient checks. Details: `docs/nn.md`.
//!
//! # Kernels
//!
//! A step on a batch of `B` rows is, per dense layer, three matrix products on contiguous
//! row-major buffers (`Z = X W^T + b`, `dW = G^T X`, `dX = G W`) plus element-wise work.
//! Every buffer (pre-activations, activations, dropout masks, gradients, the gathered
//! batch) is sized once when the [`Trainer`] is built, so a step allocates nothing. How:
//!
//! - **Products through faer, `Par::Seq`.** The buffers are viewed with
//!   `MatRef::from_row_major_slice` (no copies, no padded `faer::Mat`). faer picks its
//!   micro-kernel at run time (AVX-512 on the development machine), whereas hand-written
//!   loops in a portable build get baseline SSE2 only. Measured on the shapes that dominate
//!   (batch 64, a 64 -> 64 layer, the three products): faer 16-20 us per layer step,
//!   well-vectorisable hand loops (eight-accumulator dot products, axpy rows) 260-315 us,
//!   13-19x slower, with the same results to `3e-6`. Threads inside faer would not pay at
//!   these sizes; callers parallelise over networks (ensemble members) instead, so the
//!   engine itself is single-threaded and its sums have one fixed order.
//! - **Element-wise work in plain loops with the `match` hoisted.** Activations and their
//!   derivatives run as one loop per activation kind; a `match` per element kept the
//!   compiler from vectorising and made the forward pass as slow as the products.
//!   Hoisting it (and writing Adam's update over zipped slices, without bounds checks)
//!   raised training throughput from about 0.39 to 1.0 million samples x epochs per
//!   second in the same `--quick` run setting.
//! - **Losses row by row in `f64` accumulators**, with the Cholesky solve in fixed-size
//!   stack buffers ([`MAX_CHOLESKY_DIM`]).
//! - **Freezing skips work**: a frozen layer computes no parameter gradient, and the
//!   gradient stops at the first layer that neither trains nor feeds a trainable one.
//!
//! # Measured
//!
//! `cargo xtask bench nn` (release build), 12 Dec 2026, on the project's 2-core machine with
//! nothing else running (load average 0.4):
//!
//! | figure | wall |
//! |---|---|
//! | 2x64 leaky-relu MLP, 2-D inputs, batch 64, N = 2,000 (50 epochs) | 2.9 M samples x epochs / s |
//! | the same, N = 20,000 (10 epochs) | 3.1 M / s |
//! | full two-stage split-network fit, 2,000 points, 500 + 500 epochs, 2x64 per branch | 0.89 s (goal 3 s) |
//! | 64 -> 64 layer step (3 products, batch 64): faer vs hand-written | 8.5 us vs 76 us (8.9x) |
//! | ensemble of 4 (N = 2,000, 50 epochs) on 1 vs 2 rayon threads | 0.132 s vs 0.069 s (1.91x) |
//!
//! The benchmark also checks that 1 and 2 threads give bitwise identical predictions (they
//! do); the JSON (`target/concord-bench/nn.json`) records the load average at start.
//!
//! ```
//! use concord_data::progress::Silent;
//! use concord_nn::{seeded_rng, Activation, Architecture, Init, Network, Table, TrainConfig, Trainer};
//!
//! // Learn y = 2x - 1 on 64 points.
//! let x = Table::<f32>::new(64, 1, (0..64).map(|i| i as f32 / 63.0).collect())?;
//! let y = Table::<f32>::new(64, 1, x.as_slice().iter().map(|v| 2.0 * v - 1.0).collect())?;
//! let arch = Architecture::mlp(1, &[16], Activation::LeakyRelu, 1);
//! // `Network` without a type parameter is `Network<f32>`, the default precision.
//! let mut net: Network = Network::new(arch, Init::KaimingUniform, &mut seeded_rng(7, 0))?;
//! let config = TrainConfig { batch_size: 16, ..TrainConfig::default() };
//! let mut trainer = Trainer::new(&net, config, seeded_rng(7, 1))?;
//! let report = trainer.fit(&mut net, &x, &y, 300, &Silent)?;
//! assert!(report.train_loss < 1e-2);
//!
//! // Saved and loaded networks predict bit for bit the same.
//! let copy: Network = Network::from_json(&net.to_json()?)?;
//! assert_eq!(copy.predict(&x)?, net.predict(&x)?);
//! # Ok::<(), concord_nn::NnError>(())
//! ```

mod activation;
mod engine;
mod error;
mod loss;
mod network;
mod optim;
mod penalty;
mod scalar;
mod table;
mod train;

use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

pub use activation::{Activation, LEAKY_SLOPE, sigmoid, softplus};
pub use error::NnError;
pub use loss::{Loss, MAX_CHOLESKY_DIM, cholesky_factor, gaussian_variance, packed_len, softmax};
pub use network::{Architecture, Init, LayerSpec, Network, ParamGroup};
pub use optim::{Optimiser, OptimiserState};
pub use penalty::Penalty;
pub use scalar::Scalar;
pub use table::Table;
pub use train::{EarlyStopping, FitReport, TrainConfig, Trainer};

/// The RNG every stochastic step in Concord uses: ChaCha8 seeded from `seed`, on stream
/// `stream` (one stream per ensemble member, per purpose), so that streams never overlap
/// and results are portable across platforms.
pub fn seeded_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}
