//! `bench options`: wall time of the Option Class step with the default (joint) resolution:
//! one single-run pass on 2,000 and 20,000 rows of Obstacle2D demonstrations (2-D states,
//! 2-D actions), and one iterative pass after a new trajectory joins 2,000 rows — the
//! time a teacher in the interactive loop waits.

use concord_data::Dataset;
use concord_data::progress::Silent;
use concord_envs::{DemonstratorConfig, Obstacle2D, Obstacle2DConfig, generate_dataset};
use concord_options::{IterativeCleaner, OptionClassConfig, option_classes};
use serde_json::{Value, json};

use super::{Options, best_of};

/// Demonstrations with at least `rows` rows, and one more trajectory from the same stream.
fn demos(rows: usize) -> Result<(Dataset, Dataset), String> {
    let env = Obstacle2D::new(Obstacle2DConfig::default()).map_err(|e| e.to_string())?;
    let demonstrator = env
        .demonstrator(DemonstratorConfig::default())
        .map_err(|e| e.to_string())?;
    let mut n = rows / 50 + 1;
    loop {
        let data = generate_dataset(&env, &demonstrator, n + 1, 1).map_err(|e| e.to_string())?;
        let mut parts = data.split_by_trajectory();
        let extra = parts.pop().ok_or("no trajectories generated")?;
        let mut base = parts.remove(0);
        for p in &parts {
            base.append(p).map_err(|e| e.to_string())?;
        }
        if base.len() >= rows {
            return Ok((base, extra));
        }
        n += n / 10 + 1;
    }
}

pub fn run(options: &Options) -> Result<Value, String> {
    let sizes: &[usize] = if options.quick {
        &[500, 2_000]
    } else {
        &[2_000, 20_000]
    };
    let config = OptionClassConfig::default();
    let mut single = Vec::new();
    for &rows in sizes {
        let (data, _) = demos(rows)?;
        let (time, cleaned) = best_of(1, || option_classes(&data, &config, &Silent));
        let cleaned = cleaned.map_err(|e| e.to_string())?;
        eprintln!(
            "  single run, {} rows: {:.2} s",
            data.len(),
            time.as_secs_f64()
        );
        single.push(json!({
            "rows": data.len(),
            "seconds": time.as_secs_f64(),
            "classes": cleaned.report.classes.len(),
            "changes": cleaned.report.changes.len(),
        }));
    }
    let base_rows = if options.quick { 500 } else { 2_000 };
    let (base, extra) = demos(base_rows)?;
    let mut cleaner = IterativeCleaner::new(config).map_err(|e| e.to_string())?;
    let first = cleaner
        .add_trajectory(&base, &Silent)
        .map_err(|e| e.to_string())?;
    let pass = cleaner
        .add_trajectory(&extra, &Silent)
        .map_err(|e| e.to_string())?;
    eprintln!(
        "  iterative pass after one trajectory ({} -> {} rows): {:.2} s (first full pass {:.2} s)",
        base.len(),
        pass.cleaned.data.len(),
        pass.elapsed.as_secs_f64(),
        first.elapsed.as_secs_f64()
    );
    Ok(json!({
        "resolution": "joint (default OptionClassConfig)",
        "single_run": single,
        "iterative": {
            "rows_before": base.len(),
            "rows_after": pass.cleaned.data.len(),
            "warm_start": pass.warm,
            "pass_seconds": pass.elapsed.as_secs_f64(),
            "first_full_pass_seconds": first.elapsed.as_secs_f64(),
            "goal_seconds": 1.0,
        },
    }))
}
