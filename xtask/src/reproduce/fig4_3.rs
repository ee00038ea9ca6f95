//! Thesis Fig. 4.3: kernel densities of the actions inside each option class, evaluated over
//! the whole (discretised) action range, with the detected peaks in red; the highest peak,
//! the most frequent action, becomes the class's label.
//!
//! The classes are those of Fig. 4.6's run (Obstacle2D, lateral action `a_x`). Each density
//! is recomputed here with the selector's settings (cosine kernel, bandwidth a tenth of the
//! range, the grid padded by one bandwidth) and checked against the label the pass chose.

use concord_cluster::{Grid, Kde, KdeConfig, PeakOptions, find_peaks};
use concord_options::LabelSelector;
use concord_plot::{Axis, Colour, Figure, Layer, Panel};
use serde_json::json;

use super::figkit::median;
use super::oc_figures::{Operation, obstacle_ue, points, round};
use super::{Check, Configuration, ConfigurationPart, Options, Recorded, Reproduced};

/// The lateral action.
const K: usize = 0;

/// Peaks below this fraction of the strongest one's prominence are kernel ripples (the
/// selector's own rule).
const MIN_RELATIVE_PROMINENCE: f64 = 0.05;

/// One class's density and peaks, in action units.
struct Density {
    class: usize,
    grid: Vec<f64>,
    density: Vec<f64>,
    /// `(location, height)`, highest first.
    peaks: Vec<(f64, f64)>,
    /// One grid step in action units.
    step: f64,
    bandwidth: f64,
}

fn density(
    values: &[f64],
    (lo, hi): (f64, f64),
    selector: LabelSelector,
    class: usize,
) -> Result<Density, String> {
    let LabelSelector::KdePeak {
        kernel,
        bandwidth,
        grid,
    } = selector
    else {
        return Err("Fig. 4.3 needs the kernel-density selector".into());
    };
    let span = hi - lo;
    let unit: Vec<f64> = values.iter().map(|v| (v - lo) / span).collect();
    let kde = Kde::new(&unit, KdeConfig { kernel, bandwidth }).map_err(|e| e.to_string())?;
    let h = kde.bandwidth();
    let g = Grid::new(-h, 1.0 + h, grid).map_err(|e| e.to_string())?;
    let unit_density = kde.evaluate(&g);
    let mut found = find_peaks(&unit_density, PeakOptions::default()).map_err(|e| e.to_string())?;
    let strongest = found.iter().map(|p| p.prominence).fold(0.0, f64::max);
    found.retain(|p| p.prominence >= MIN_RELATIVE_PROMINENCE * strongest);
    Ok(Density {
        class,
        grid: g.points().map(|u| round(lo + span * u)).collect(),
        density: unit_density.iter().map(|d| round(d / span)).collect(),
        peaks: found
            .iter()
            .map(|p| {
                (
                    lo + span * g.point(p.index).clamp(0.0, 1.0),
                    p.height / span,
                )
            })
            .collect(),
        step: g.step() * span,
        bandwidth: h * span,
    })
}

/// One configuration's densities: its checks, recorded values, data and panels.
fn judged(op: &Operation, configuration: Configuration) -> Result<ConfigurationPart, String> {
    let run = &op.run;
    let name = run.data.action_names()[K].clone();
    let bounds = run.data.action_space().dims()[K].bounds();
    let mut panels = Vec::new();
    let mut rows = Vec::new();
    let (mut label_ok, mut majority_ok, mut both_ok, mut n) = (0, 0, 0, 0);
    for class in run
        .cleaned
        .report
        .classes
        .iter()
        .filter(|c| c.dimensions == [name.clone()])
    {
        let values: Vec<f64> = class
            .rows
            .iter()
            .map(|&r| run.data.actions().get(r, K))
            .collect();
        let d = density(&values, bounds, run.config.selector, class.id)?;
        let (top, _) = d
            .peaks
            .first()
            .copied()
            .ok_or("a class density without a peak")?;
        let (left, right): (Vec<f64>, Vec<f64>) = values.iter().partition(|&&v| v < 0.0);
        let majority = if right.len() >= left.len() {
            right
        } else {
            left
        };
        let majority_median = median(&majority);
        let label_matches = (top - class.label[0]).abs() <= d.step;
        let on_majority = top.signum() == majority_median.signum()
            && (top - majority_median).abs() <= d.bandwidth;
        let strong = |v: &&f64| v.abs() >= 0.5;
        let both_sides = values.iter().filter(strong).any(|&v| v < 0.0)
            && values.iter().filter(strong).any(|&v| v > 0.0);
        let peak_each_side = d.peaks.iter().any(|p| p.0 < 0.0) && d.peaks.iter().any(|p| p.0 > 0.0);
        n += 1;
        label_ok += usize::from(label_matches);
        majority_ok += usize::from(on_majority);
        both_ok += usize::from(!both_sides || peak_each_side);
        rows.push(json!({
            "class": d.class,
            "rows": values.len(),
            "label": round(class.label[0]),
            "highest_peak": round(top),
            "majority_median": round(majority_median),
            "peaks": d.peaks.iter().map(|&(x, h)| [round(x), round(h)]).collect::<Vec<_>>(),
            "grid_step": round(d.step),
            "bandwidth": round(d.bandwidth),
            "both_sides": both_sides,
        }));
        let (px, py): (Vec<f64>, Vec<f64>) = d.peaks.iter().copied().unzip();
        panels.push(Panel {
            title: format!(
                "{}: option class {} ({} rows)",
                configuration.name(),
                d.class,
                values.len()
            ),
            x: Axis::new(format!("action {name}")),
            y: Axis::new("density"),
            layers: vec![
                Layer::Curve {
                    label: "cosine-kernel density".into(),
                    x: d.grid,
                    y: d.density,
                    colour: Colour::Blue,
                },
                points("peaks", &px, &py, Colour::Red),
            ],
        });
    }
    let checks = vec![
        Check::new(
            "several option classes, each with its own density (the thesis shows several)",
            n,
            ">= 2",
            n >= 2,
        )
        .of(configuration),
        Check::new(
            "the highest peak is the most frequent action: on the majority side, within one bandwidth of its median",
            format!("{majority_ok} of {n}"),
            format!("{n} of {n}"),
            n > 0 && majority_ok == n,
        )
        .of(configuration),
        Check::new(
            "peak detection captures both demonstrated actions: a class with strong left and right actions has a peak on each side",
            format!("{both_ok} of {n}"),
            format!("{n} of {n}"),
            n > 0 && both_ok == n,
        )
        .of(configuration),
    ];
    let recorded = vec![Recorded::new(
        format!(
            "[{}] classes whose highest peak is the pass' label (within one grid step)",
            configuration.name()
        ),
        format!("{label_ok} of {n}"),
        "true by construction: the figure recomputes the density the pass chose its label from",
    )];
    Ok((checks, recorded, json!({ "classes": rows }), panels))
}

pub fn run(options: &Options) -> Result<Reproduced, String> {
    let mut checks = Vec::new();
    let mut recorded = Vec::new();
    let mut panels = Vec::new();
    let mut configurations = serde_json::Map::new();
    let mut selector = None;
    for configuration in Configuration::BOTH {
        let op = obstacle_ue(options, configuration)?;
        selector = Some(format!("{:?}", op.run.config.selector));
        let (c, r, data, p) = judged(&op, configuration)?;
        checks.extend(c);
        recorded.extend(r);
        panels.extend(p);
        configurations.insert(configuration.name().into(), data);
    }
    Ok(Reproduced {
        parameters: json!({
            "run": "fig4_6's (Obstacle2D benchmark set 1, split network, seed 1), thesis configuration and default",
            "selector": selector,
            "min_relative_prominence": MIN_RELATIVE_PROMINENCE,
        }),
        data: json!({ "configurations": configurations }),
        figure: Some(Figure {
            name: "fig4_3".into(),
            title: "Fig. 4.3: action densities inside the option classes, peaks in red (thesis configuration, then default)".into(),
            columns: panels.len().clamp(1, 3),
            panels,
        }),
        checks,
        recorded,
    })
}
