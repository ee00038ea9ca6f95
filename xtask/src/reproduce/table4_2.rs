//! Thesis Table 4.2: Table 4.1's computation (`table4_1.rs`) for the forward action `a_y`,
//! which hardly conflicts: the Option Class step leaves it (nearly) as it was, with either
//! replacement (the checks take the larger change of the two).

use serde_json::json;

use super::oc_figures::round;
use super::table4_1::{Cva, every_set, parameters, rows, table};
use super::{Options, Reproduced};

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let rows = rows(options.quick)?;
    let largest = |of: fn(&Cva) -> f64, relative: bool| -> Vec<f64> {
        rows.iter()
            .map(|r| {
                let dirty = of(&r.dirty[1]);
                let scale = if relative { dirty } else { 1.0 };
                let change = |clean: &[Cva]| (of(&clean[1]) - dirty).abs() / scale;
                round(change(&r.clean).max(change(&r.clean_single)))
            })
            .collect()
    };
    let change = largest(|c| c.mean, true);
    let negligible = change.iter().filter(|&&c| c <= 0.1).count();
    let max_change = largest(|c| c.max, false);
    let same_max = max_change.iter().filter(|&&c| c <= 0.05).count();
    let checks = vec![
        every_set(
            "the difference between dirty and clean mean conflict in a_y is negligible: relative change",
            negligible,
            ("relative_change", &change),
            "<= 0.1",
        ),
        every_set(
            "the maximum conflict in a_y stays as it was (thesis: 0.71455 before and after)",
            same_max,
            ("absolute_change", &max_change),
            "<= 0.05",
        ),
    ];
    Ok(Reproduced {
        parameters: parameters(options.quick),
        data: json!({ "dimension": "a_y", "rows": table(&rows, 1) }),
        figure: None,
        checks,
        recorded: Vec::new(),
    })
}
