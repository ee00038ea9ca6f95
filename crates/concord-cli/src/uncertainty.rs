//! `concord uncertainty`: train an uncertainty-estimating network on a dataset (states ->
//! actions) and report, per row and action dimension, the predicted mean and variance.
//!
//! ```text
//! concord uncertainty FILE --method split|anchored|dropout|ensemble [--epochs E] [--seed S] [--top K] [--json]
//! ```
//!
//! `split` (the default detector of conflicts) measures aleatoric uncertainty: its variance
//! is high where demonstrations contradict each other. `anchored`, `dropout` and `ensemble`
//! measure epistemic uncertainty (high away from the data), which does not see conflicts.
//! `--epochs E` trains exactly `E` epochs (per stage for `split`); without it the library
//! default runs 500 epochs, at least 4,000 and at most 20,000 optimiser steps (per stage),
//! so that small files converge and large ones cost what 2,560 rows cost.
//! The text output lists, per action dimension, variance statistics and the `K` rows with
//! the highest variance (their original row, trajectory and step).
//!
//! # `concord uncertainty --json`
//!
//! One JSON object, stable across releases (keys may be added, never removed or renamed):
//!
//! | key | type | meaning |
//! |---|---|---|
//! | `file` | string | the path as given |
//! | `method` | string | `split`, `anchored`, `dropout` or `ensemble` |
//! | `estimator` | string | the estimator's readable name |
//! | `seed` | integer | the seed used |
//! | `epochs` | integer or null | `--epochs`, null for the default schedule |
//! | `rows` | integer | number of state-action pairs |
//! | `state_columns`, `action_columns` | array of strings | the column names of each role |
//! | `dimensions` | array | per action column: `name`, `mean_variance`, `median_variance`, `max_variance` |
//! | `predictions` | array | per row, in file order: `row` (original 0-based data row), `trajectory`, `step`, `mean` and `variance` (arrays, one value per action column, in the actions' units) |

use clap::Args;
use concord_data::Dataset;
use concord_uncertainty::{Method, Prediction};
use serde::Serialize;

use crate::args::DataArgs;
use crate::{CliError, print_report, progress};

/// Arguments of `concord uncertainty`.
#[derive(Args, Debug)]
pub struct UncertaintyArgs {
    #[command(flatten)]
    data: DataArgs,
    /// Estimator: split (aleatoric, finds conflicts), anchored, dropout or ensemble
    /// (epistemic).
    #[arg(long, value_parser = parse_method)]
    method: Method,
    /// Training epochs (per stage for split); default: 500, at least 4,000 and at most 20,000 steps; given, exactly that many epochs.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    epochs: Option<u32>,
    /// Seed of every random draw; the same seed gives the same output.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Rows with the highest variance listed per action dimension (text output).
    #[arg(long, default_value_t = 10)]
    top: usize,
    /// Print one JSON object instead of text (schema in the module docs).
    #[arg(long)]
    json: bool,
}

fn parse_method(s: &str) -> Result<Method, String> {
    s.parse()
}

#[derive(Serialize)]
struct Report<'a> {
    file: String,
    method: &'static str,
    estimator: &'static str,
    seed: u64,
    epochs: Option<u32>,
    rows: usize,
    state_columns: &'a [String],
    action_columns: &'a [String],
    dimensions: Vec<Dimension<'a>>,
    predictions: Vec<Row>,
}

#[derive(Serialize)]
struct Dimension<'a> {
    name: &'a str,
    mean_variance: f64,
    median_variance: f64,
    max_variance: f64,
}

#[derive(Serialize)]
struct Row {
    row: usize,
    trajectory: u32,
    step: u32,
    mean: Vec<f64>,
    variance: Vec<f64>,
}

/// Runs the command.
pub fn run(args: &UncertaintyArgs, when: progress::When) -> Result<(), CliError> {
    let data = args.data.read()?;
    let bar = progress::reporter(when);
    let (estimator, prediction) = concord::fit_predict(
        args.method,
        concord::training(args.epochs, args.seed),
        &data,
        bar.as_ref(),
    )
    .map_err(|e| model_error(&args.data, e))?;
    let report = Report {
        file: args.data.file.display().to_string(),
        method: args.method.as_str(),
        estimator,
        seed: args.seed,
        epochs: args.epochs,
        rows: data.len(),
        state_columns: data.state_names(),
        action_columns: data.action_names(),
        dimensions: dimensions(&data, &prediction),
        predictions: rows(&data, &prediction),
    };
    print_report(args.json, &report, |r| print_text(r, &data, args.top))
}

/// Bad data or settings are input errors (exit 2); a failed training is not.
fn model_error(data: &DataArgs, e: concord::Error) -> CliError {
    let message = format!("{}: {e}", data.file.display());
    if e.is_input() {
        CliError::Usage(message)
    } else {
        CliError::Output(message)
    }
}

fn dimensions<'a>(data: &'a Dataset, p: &Prediction) -> Vec<Dimension<'a>> {
    data.action_names()
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let mut v: Vec<f64> = p.variance.column(k).collect();
            v.sort_by(f64::total_cmp);
            let n = v.len();
            Dimension {
                name,
                mean_variance: v.iter().sum::<f64>() / n as f64,
                median_variance: if n % 2 == 1 {
                    v[n / 2]
                } else {
                    0.5 * (v[n / 2 - 1] + v[n / 2])
                },
                max_variance: v[n - 1],
            }
        })
        .collect()
}

fn rows(data: &Dataset, p: &Prediction) -> Vec<Row> {
    (0..data.len())
        .map(|i| Row {
            row: data.original_row()[i],
            trajectory: data.trajectory()[i],
            step: data.step()[i],
            mean: p.mean.row(i).to_vec(),
            variance: p.variance.row(i).to_vec(),
        })
        .collect()
}

/// " (12.3x the median)", or nothing when the median is 0 (a ratio would be inf or NaN).
fn times_the_median(max: f64, median: f64) -> String {
    if median > 0.0 {
        format!(" ({:.1}x the median)", max / median)
    } else {
        String::new()
    }
}

fn print_text(r: &Report<'_>, data: &Dataset, top: usize) {
    println!("{}", r.file);
    println!(
        "  {} on {} rows ({} -> {})",
        r.estimator,
        r.rows,
        r.state_columns.join(", "),
        r.action_columns.join(", ")
    );
    for (k, d) in r.dimensions.iter().enumerate() {
        println!();
        println!(
            "  {}: variance mean {:.6}, median {:.6}, max {:.6}{}",
            d.name,
            d.mean_variance,
            d.median_variance,
            d.max_variance,
            times_the_median(d.max_variance, d.median_variance)
        );
        let mut order: Vec<usize> = (0..r.predictions.len()).collect();
        order.sort_by(|&a, &b| {
            r.predictions[b].variance[k].total_cmp(&r.predictions[a].variance[k])
        });
        println!(
            "    {:>6} {:>10} {:>6} {:>12} {:>12} {:>12}",
            "row", "trajectory", "step", "action", "mean", "variance"
        );
        for &i in order.iter().take(top) {
            let p = &r.predictions[i];
            println!(
                "    {:>6} {:>10} {:>6} {:>12.6} {:>12.6} {:>12.6}",
                p.row,
                p.trajectory,
                p.step,
                data.actions().get(i, k),
                p.mean[k],
                p.variance[k]
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::times_the_median;

    #[test]
    fn a_zero_median_prints_no_ratio() {
        assert_eq!(times_the_median(2.0, 0.5), " (4.0x the median)");
        assert_eq!(times_the_median(0.0, 0.0), "");
        assert_eq!(times_the_median(1.0, 0.0), "");
    }
}
