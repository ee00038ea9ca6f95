//! `bench data`: streaming CSV read of a large file — wall time and peak memory.

use std::io::{BufWriter, Write};

use concord_data::io::{self, ReadOptions};
use serde_json::{Value, json};

use super::{Options, best_of, peak_rss_bytes};

/// Writes an `rows x 8` CSV (6 states, 2 actions) of deterministic pseudo-random values.
fn write_csv(path: &std::path::Path, rows: usize) -> std::io::Result<()> {
    let mut out = BufWriter::new(std::fs::File::create(path)?);
    writeln!(out, "s0,s1,s2,s3,s4,s5,a_0,a_1")?;
    let mut state = 0x9E37_79B9_7F4A_7C15_u64;
    for _ in 0..rows {
        for j in 0..8 {
            // xorshift64*: a cheap, deterministic stream of values in [-1, 1).
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            let v = (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
            let sep = if j == 7 { '\n' } else { ',' };
            write!(out, "{:.6}{sep}", 2.0 * v - 1.0)?;
        }
    }
    out.flush()
}

pub fn run(options: &Options) -> Result<Value, String> {
    let rows = if options.quick { 100_000 } else { 1_000_000 };
    let dir = std::env::temp_dir().join(format!("concord-bench-data-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let path = dir.join("large.csv");
    write_csv(&path, rows).map_err(|e| format!("{}: {e}", path.display()))?;
    let file_bytes = std::fs::metadata(&path).map_err(|e| e.to_string())?.len();
    let rss_before = peak_rss_bytes();
    let (time, data) = best_of(3, || io::read(&path, &ReadOptions::default()));
    let rss_after = peak_rss_bytes();
    let data = data.map_err(|e| e.to_string())?;
    std::fs::remove_dir_all(&dir).map_err(|e| e.to_string())?;
    let data_bytes =
        (data.len() * (data.state_dim() + data.action_dim()) * 8 + data.len() * (4 + 4 + 8)) as u64;
    let peak_growth = match (rss_before, rss_after) {
        (Some(b), Some(a)) => Some(a.saturating_sub(b)),
        _ => None,
    };
    Ok(json!({
        "rows": data.len(),
        "columns": data.state_dim() + data.action_dim(),
        "file_bytes": file_bytes,
        "read_seconds": time.as_secs_f64(),
        "rows_per_second": data.len() as f64 / time.as_secs_f64(),
        "dataset_bytes": data_bytes,
        "peak_rss_growth_bytes": peak_growth,
        "peak_rss_over_dataset": peak_growth.map(|g| g as f64 / data_bytes as f64),
    }))
}
