//! Thesis Table 4.2: Table 4.1's computation (`table4_1.rs`) for the forward action `a_y`,
//! which hardly conflicts: the Option Class step leaves it (nearly) as it was, with either
//! configuration (each judged on its own).

use serde_json::json;

use super::oc_figures::round;
use super::table4_1::{CLEANINGS, Cva, configurations, every_set, parameters, rows};
use super::{Options, Reproduced};

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let rows = rows(options)?;
    let mut checks = Vec::new();
    for (configuration, cleaning) in CLEANINGS {
        let change_of = |of: fn(&Cva) -> f64, relative: bool| -> Vec<f64> {
            rows.iter()
                .map(|r| {
                    let dirty = of(&r.dirty[1]);
                    let scale = if relative { dirty } else { 1.0 };
                    round((of(&cleaning(r)[1]) - dirty).abs() / scale)
                })
                .collect()
        };
        let change = change_of(|c| c.mean, true);
        let negligible = change.iter().filter(|&&c| c <= 0.1).count();
        let same_max = change_of(|c| c.max, false)
            .iter()
            .filter(|&&c| c <= 0.05)
            .count();
        let clean_max: Vec<f64> = rows.iter().map(|r| round(cleaning(r)[1].max)).collect();
        checks.push(
            every_set(
                "the difference between dirty and clean mean conflict in a_y is negligible: relative change",
                negligible,
                ("relative_change", &change),
                "<= 0.1",
            )
            .of(configuration)
            .thesis("means nearly equal before and after"),
        );
        checks.push(
            every_set(
                "the maximum conflict in a_y stays as it was: clean maximum per set",
                same_max,
                ("clean_max", &clean_max),
                "|clean max - dirty max| <= 0.05",
            )
            .of(configuration)
            .thesis("0.71455 before and after"),
        );
    }
    Ok(Reproduced {
        parameters: parameters(options),
        data: json!({ "dimension": "a_y", "configurations": configurations(&rows, 1) }),
        figure: None,
        checks,
        recorded: Vec::new(),
    })
}
