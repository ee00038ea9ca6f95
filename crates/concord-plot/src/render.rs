//! [`Figure`] to SVG with plotters' SVG backend.
//!
//! Every layer is first turned into plain geometry ([`Marks`]) with its non-finite entries
//! dropped; the axes are fitted to that geometry; then the geometry is clipped to the axes
//! (plotters does not clip) and drawn.

use std::fmt::Display;

use plotters::coord::Shift;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::clip;
use crate::error::PlotError;
use crate::figure::{Colour, Figure, Layer, Palette, Panel, Scale};

/// Size of one panel of the grid, in SVG pixels.
const CELL_W: u32 = 460;
const CELL_H: u32 = 360;
/// Extra width per colour bar beside a panel.
const BAR_W: u32 = 100;
/// Height of the figure title band.
const TITLE_H: u32 = 40;
/// Margin around each panel's axes; the colour bar uses the same so it lines up.
const MARGIN: u32 = 8;
const TITLE_SIZE: u32 = 24;
const CAPTION_SIZE: u32 = 18;
const LEGEND_SIZE: u32 = 14;
/// Height of one legend entry.
const LEGEND_ROW: i32 = 18;
const X_LABEL_AREA: u32 = 44;
const Y_LABEL_AREA: u32 = 60;
/// Fraction of the data span added on each side of a fitted axis.
const PAD: f64 = 0.05;
/// Steps of the colour bar's gradient.
const BAR_STEPS: usize = 64;
const FONT: &str = "sans-serif";

/// Renders `figure` as one self-contained SVG document.
///
/// Entries with a non-finite coordinate or value (NaN, ±inf) are not drawn; each panel that
/// lost some says how many in its title, so nothing disappears silently. A curve or band is
/// broken at such a gap. Points outside a fixed axis range are clipped away.
///
/// # Errors
/// [`PlotError`] for an empty figure, zero columns, series of one layer with different
/// lengths, a fixed range that is not finite and increasing, or a bar width that is not
/// finite and positive.
pub fn render_svg(figure: &Figure) -> Result<String, PlotError> {
    if figure.panels.is_empty() {
        return Err(PlotError::NoPanels {
            figure: figure.name.clone(),
        });
    }
    if figure.columns == 0 {
        return Err(PlotError::NoColumns {
            figure: figure.name.clone(),
        });
    }
    let plans = figure
        .panels
        .iter()
        .enumerate()
        .map(|(i, panel)| plan_panel(&figure.name, i, panel))
        .collect::<Result<Vec<_>, _>>()?;
    let columns = figure.columns.min(plans.len());
    let rows = plans.len().div_ceil(columns);
    // Cells are wide enough for the panel with the most colour bars, the longest caption
    // and, shared over the columns, the figure title (plotters does not wrap text).
    let cell_w = plans
        .iter()
        .map(|p| {
            let bars = BAR_W.saturating_mul(to_u32(p.bars().count()));
            let caption = text_width(&p.caption(), CAPTION_SIZE) + 2 * MARGIN + 16;
            bars.saturating_add(p.legend_width())
                .saturating_add(CELL_W.max(caption))
        })
        .chain([(text_width(&figure.title, TITLE_SIZE) + 40).div_ceil(to_u32(columns))])
        .max()
        .unwrap_or(CELL_W);
    let title_h = if figure.title.is_empty() { 0 } else { TITLE_H };
    let size = (
        cell_w.saturating_mul(to_u32(columns)),
        title_h.saturating_add(CELL_H.saturating_mul(to_u32(rows))),
    );
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        let failed = drawing_failed(&figure.name);
        root.fill(&WHITE).map_err(&failed)?;
        let body = if figure.title.is_empty() {
            root.clone()
        } else {
            root.titled(&figure.title, (FONT, TITLE_SIZE))
                .map_err(&failed)?
        };
        for (cell, plan) in body.split_evenly((rows, columns)).iter().zip(&plans) {
            draw_panel(cell, plan).map_err(&failed)?;
        }
        root.present().map_err(&failed)?;
    }
    Ok(svg)
}

fn drawing_failed<E: Display>(figure: &str) -> impl Fn(E) -> PlotError + '_ {
    move |e| PlotError::Draw {
        figure: figure.to_owned(),
        message: e.to_string(),
    }
}

/// About how wide `text` is drawn at plotters font size `size`: plotters draws at
/// `size / 1.24` px, and sans-serif glyphs average about 0.6 em.
fn text_width(text: &str, size: u32) -> u32 {
    let chars = text.chars().count() as f64;
    // Non-negative and far below u32::MAX for any title a figure has; `as` saturates.
    (chars * f64::from(size) / 1.24 * 0.6).ceil() as u32
}

/// Pixel sizes saturate (a figure is a handful of panels; this only keeps absurd inputs
/// from overflowing).
fn to_u32(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// A layer reduced to what is drawn.
enum Marks {
    /// Filled circles, each with its own colour.
    Dots(Vec<(f64, f64, RGBColor)>),
    /// Polylines of one colour and stroke width.
    Lines(Vec<Vec<(f64, f64)>>, RGBColor, u32),
    /// Translucent polygons.
    Fill(Vec<Vec<(f64, f64)>>, RGBAColor),
    /// Axis-aligned rectangles `[corner, opposite corner]`.
    Rects(Vec<[(f64, f64); 2]>, RGBAColor),
}

impl Marks {
    fn coordinates(&self) -> Box<dyn Iterator<Item = (f64, f64)> + '_> {
        match self {
            Marks::Dots(dots) => Box::new(dots.iter().map(|&(x, y, _)| (x, y))),
            Marks::Lines(lines, ..) | Marks::Fill(lines, _) => {
                Box::new(lines.iter().flatten().copied())
            }
            Marks::Rects(rects, _) => Box::new(rects.iter().flatten().copied()),
        }
    }
}

/// What a legend entry shows beside its label.
#[derive(Clone, Copy)]
enum Swatch {
    Dot(RGBColor),
    Line(RGBColor, u32),
    Fill(RGBAColor),
}

/// A colour bar: the scale's label and the value range mapped onto its palette.
struct ColourBar {
    label: String,
    low: f64,
    high: f64,
    palette: Palette,
}

impl ColourBar {
    /// The colour of `value` (the ends' colours beyond the range).
    fn colour_of(&self, value: f64) -> RGBColor {
        self.colour_at((value - self.low) / (self.high - self.low))
    }

    /// The palette's colour at `t` in [0, 1].
    fn colour_at(&self, t: f64) -> RGBColor {
        match self.palette {
            Palette::Viridis => viridis(t),
            Palette::BlueRed => blue_red(t),
        }
    }

    /// The layer's dot in the legend: viridis' middle; for blue-white-red, whose middle is
    /// white (invisible on the page), grey: the two sides' colours are on the bar.
    fn legend_colour(&self) -> RGBColor {
        match self.palette {
            Palette::Viridis => viridis(0.5),
            Palette::BlueRed => LEGEND_GREY,
        }
    }
}

/// The legend dot of a two-sided scale.
const LEGEND_GREY: RGBColor = RGBColor(128, 128, 128);

struct PreparedLayer {
    marks: Marks,
    legend: Vec<(String, Swatch)>,
    bar: Option<ColourBar>,
    skipped: usize,
}

struct PanelPlan<'a> {
    panel: &'a Panel,
    x: (f64, f64),
    y: (f64, f64),
    layers: Vec<PreparedLayer>,
}

impl PanelPlan<'_> {
    /// Width of the legend beside the axes: the swatch, the widest label and padding (0
    /// without a legend).
    fn legend_width(&self) -> u32 {
        self.layers
            .iter()
            .flat_map(|l| &l.legend)
            .map(|(text, _)| text_width(text, LEGEND_SIZE) + 40)
            .max()
            .unwrap_or(0)
    }

    fn bars(&self) -> impl Iterator<Item = &ColourBar> {
        self.layers.iter().filter_map(|l| l.bar.as_ref())
    }

    fn caption(&self) -> String {
        let skipped: usize = self.layers.iter().map(|l| l.skipped).sum();
        if skipped == 0 {
            self.panel.title.clone()
        } else {
            format!(
                "{} ({skipped} non-finite values not drawn)",
                self.panel.title
            )
        }
    }
}

fn plan_panel<'a>(
    figure: &str,
    index: usize,
    panel: &'a Panel,
) -> Result<PanelPlan<'a>, PlotError> {
    let panel_at = || format!("figure `{figure}`, panel {} \"{}\"", index + 1, panel.title);
    let layers = panel
        .layers
        .iter()
        .enumerate()
        .map(|(j, layer)| {
            let at = || {
                format!(
                    "{}, layer {} ({} \"{}\")",
                    panel_at(),
                    j + 1,
                    kind(layer),
                    label(layer)
                )
            };
            prepare(layer, &at)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let fitted = |axis: &crate::figure::Axis, name: &str, pick: fn((f64, f64)) -> f64| match axis
        .range
    {
        Some((low, high)) => checked_range(low, high, || format!("{}, {name} axis", panel_at())),
        None => Ok(padded(span(
            layers.iter().flat_map(|l| l.marks.coordinates()).map(pick),
        ))),
    };
    let x = drawable(fitted(&panel.x, "x", |c| c.0)?);
    let y = drawable(fitted(&panel.y, "y", |c| c.1)?);
    Ok(PanelPlan {
        panel,
        x,
        y,
        layers,
    })
}

fn kind(layer: &Layer) -> &'static str {
    match layer {
        Layer::Points { .. } => "points",
        Layer::Shaded { .. } => "shaded",
        Layer::Clusters { .. } => "clusters",
        Layer::Curve { .. } => "curve",
        Layer::Band { .. } => "band",
        Layer::Bars { .. } => "bars",
        Layer::Segments { .. } => "segments",
    }
}

fn label(layer: &Layer) -> &str {
    match layer {
        Layer::Points { label, .. }
        | Layer::Shaded { label, .. }
        | Layer::Clusters { label, .. }
        | Layer::Curve { label, .. }
        | Layer::Band { label, .. }
        | Layer::Bars { label, .. }
        | Layer::Segments { label, .. } => label,
    }
}

fn same_len(
    at: &dyn Fn() -> String,
    reference: (&'static str, usize),
    field: (&'static str, usize),
) -> Result<(), PlotError> {
    if reference.1 == field.1 {
        Ok(())
    } else {
        Err(PlotError::LengthMismatch {
            at: at(),
            field: field.0,
            reference: reference.0,
            expected: reference.1,
            found: field.1,
        })
    }
}

fn checked_range(low: f64, high: f64, at: impl Fn() -> String) -> Result<(f64, f64), PlotError> {
    if low.is_finite() && high.is_finite() && low < high {
        Ok((low, high))
    } else {
        Err(PlotError::InvalidRange {
            at: at(),
            low,
            high,
        })
    }
}

/// Smallest and largest of the finite values, if any.
fn span(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// A non-empty range around `span` ((0, 1) without data).
fn widened(span: Option<(f64, f64)>) -> (f64, f64) {
    match span {
        None => (0.0, 1.0),
        Some((lo, hi)) if lo < hi => (lo, hi),
        Some((v, _)) => {
            let half = if v == 0.0 { 0.5 } else { v.abs() * 0.1 };
            (v - half, v + half)
        }
    }
}

fn padded(span: Option<(f64, f64)>) -> (f64, f64) {
    let (lo, hi) = widened(span);
    let pad = (hi - lo) * PAD;
    (lo - pad, hi + pad)
}

/// plotters' tick search never ends on a span that overflows or that vanishes against the
/// values' magnitude, so every range handed to it is kept within ±1e300 and at least
/// 1e-9 of its magnitude (and 1e-200) wide, widened about its centre when narrower.
fn drawable((lo, hi): (f64, f64)) -> (f64, f64) {
    const LIMIT: f64 = 1e300;
    let (lo, hi) = (lo.clamp(-LIMIT, LIMIT), hi.clamp(-LIMIT, LIMIT));
    let min_span = (lo.abs().max(hi.abs()) * 1e-9).max(1e-200);
    if hi - lo >= min_span {
        (lo, hi)
    } else {
        let mid = lo / 2.0 + hi / 2.0;
        (mid - min_span / 2.0, mid + min_span / 2.0)
    }
}

fn finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

fn prepare(layer: &Layer, at: &dyn Fn() -> String) -> Result<PreparedLayer, PlotError> {
    let with_label = |swatch: Swatch| -> Vec<(String, Swatch)> {
        let label = label(layer);
        if label.is_empty() {
            Vec::new()
        } else {
            vec![(label.to_owned(), swatch)]
        }
    };
    let prepared = match layer {
        Layer::Points { x, y, colour, .. } => {
            same_len(at, ("x", x.len()), ("y", y.len()))?;
            let c = rgb(*colour);
            let dots = dots(x, y, |_| Some(c));
            PreparedLayer {
                skipped: x.len() - dots.len(),
                marks: Marks::Dots(dots),
                legend: with_label(Swatch::Dot(c)),
                bar: None,
            }
        }
        Layer::Shaded {
            x, y, value, scale, ..
        } => {
            same_len(at, ("x", x.len()), ("y", y.len()))?;
            same_len(at, ("x", x.len()), ("value", value.len()))?;
            let bar = colour_bar(scale, x, y, value, at)?;
            let dots = dots(x, y, |i| {
                value[i].is_finite().then(|| bar.colour_of(value[i]))
            });
            PreparedLayer {
                skipped: x.len() - dots.len(),
                marks: Marks::Dots(dots),
                legend: with_label(Swatch::Dot(bar.legend_colour())),
                bar: Some(bar),
            }
        }
        Layer::Clusters {
            label,
            x,
            y,
            cluster,
        } => {
            same_len(at, ("x", x.len()), ("y", y.len()))?;
            same_len(at, ("x", x.len()), ("cluster", cluster.len()))?;
            let dots = dots(x, y, |i| Some(cluster_colour(cluster[i])));
            PreparedLayer {
                skipped: x.len() - dots.len(),
                marks: Marks::Dots(dots),
                legend: cluster_legend(label, cluster),
                bar: None,
            }
        }
        Layer::Curve { x, y, colour, .. } => {
            same_len(at, ("x", x.len()), ("y", y.len()))?;
            let c = rgb(*colour);
            let pieces = finite_runs(x.len(), |i| finite(&[x[i], y[i]]), |i| vec![(x[i], y[i])]);
            let drawn: usize = pieces.iter().map(Vec::len).sum();
            PreparedLayer {
                skipped: x.len() - drawn,
                marks: Marks::Lines(pieces, c, 2),
                legend: with_label(Swatch::Line(c, 2)),
                bar: None,
            }
        }
        Layer::Band {
            x,
            low,
            high,
            colour,
            ..
        } => {
            same_len(at, ("x", x.len()), ("low", low.len()))?;
            same_len(at, ("x", x.len()), ("high", high.len()))?;
            let c = rgb(*colour).mix(0.25);
            let runs = finite_runs(
                x.len(),
                |i| finite(&[x[i], low[i], high[i]]),
                |i| vec![(x[i], low[i], high[i])],
            );
            let drawn: usize = runs.iter().map(Vec::len).sum();
            let polygons = runs
                .into_iter()
                .filter(|run| run.len() >= 2)
                .map(|run| {
                    let lower = run.iter().map(|&(x, lo, _)| (x, lo));
                    let upper = run.iter().rev().map(|&(x, _, hi)| (x, hi));
                    lower.chain(upper).collect()
                })
                .collect();
            PreparedLayer {
                skipped: x.len() - drawn,
                marks: Marks::Fill(polygons, c),
                legend: with_label(Swatch::Fill(c)),
                bar: None,
            }
        }
        Layer::Bars {
            x,
            height,
            width,
            colour,
            ..
        } => {
            same_len(at, ("x", x.len()), ("height", height.len()))?;
            if !(width.is_finite() && *width > 0.0) {
                return Err(PlotError::InvalidWidth {
                    at: at(),
                    width: *width,
                });
            }
            let c = rgb(*colour).mix(0.8);
            let rects: Vec<_> = x
                .iter()
                .zip(height)
                .filter(|&(&x, &h)| finite(&[x, h]))
                .map(|(&x, &h)| [(x - width / 2.0, 0.0), (x + width / 2.0, h)])
                .collect();
            PreparedLayer {
                skipped: x.len() - rects.len(),
                marks: Marks::Rects(rects, c),
                legend: with_label(Swatch::Fill(c)),
                bar: None,
            }
        }
        Layer::Segments {
            from, to, colour, ..
        } => {
            same_len(at, ("from", from.len()), ("to", to.len()))?;
            let c = rgb(*colour);
            let lines: Vec<_> = from
                .iter()
                .zip(to)
                .filter(|&(a, b)| finite(&[a.0, a.1, b.0, b.1]))
                .map(|(&a, &b)| vec![a, b])
                .collect();
            PreparedLayer {
                skipped: from.len() - lines.len(),
                marks: Marks::Lines(lines, c, 1),
                legend: with_label(Swatch::Line(c, 1)),
                bar: None,
            }
        }
    };
    Ok(prepared)
}

/// The points with finite coordinates whose `colour(i)` is `Some`.
fn dots(
    x: &[f64],
    y: &[f64],
    colour: impl Fn(usize) -> Option<RGBColor>,
) -> Vec<(f64, f64, RGBColor)> {
    (0..x.len())
        .filter(|&i| finite(&[x[i], y[i]]))
        .filter_map(|i| colour(i).map(|c| (x[i], y[i], c)))
        .collect()
}

/// Maximal runs of consecutive indices `i < n` where `ok(i)`, each mapped through `item`.
fn finite_runs<T>(
    n: usize,
    ok: impl Fn(usize) -> bool,
    item: impl Fn(usize) -> Vec<T>,
) -> Vec<Vec<T>> {
    let mut runs: Vec<Vec<T>> = Vec::new();
    let mut open = false;
    for i in 0..n {
        if !ok(i) {
            open = false;
            continue;
        }
        match runs.last_mut() {
            Some(run) if open => run.extend(item(i)),
            _ => runs.push(item(i)),
        }
        open = true;
    }
    runs
}

fn colour_bar(
    scale: &Scale,
    x: &[f64],
    y: &[f64],
    value: &[f64],
    at: &dyn Fn() -> String,
) -> Result<ColourBar, PlotError> {
    let (low, high) = match scale.range {
        Some((low, high)) => checked_range(low, high, || format!("{}, colour scale", at()))?,
        None => widened(span(
            (0..x.len())
                .filter(|&i| finite(&[x[i], y[i]]))
                .map(|i| value[i]),
        )),
    };
    let (low, high) = drawable((low, high));
    Ok(ColourBar {
        label: scale.label.clone(),
        low,
        high,
        palette: scale.palette,
    })
}

fn rgb(colour: Colour) -> RGBColor {
    // The "tab10" palette: distinguishable, and distinct in lightness for grey print.
    match colour {
        Colour::Blue => RGBColor(31, 119, 180),
        Colour::Red => RGBColor(214, 39, 40),
        Colour::Orange => RGBColor(255, 127, 14),
        Colour::Green => RGBColor(44, 160, 44),
        Colour::Purple => RGBColor(148, 103, 189),
        Colour::Grey => RGBColor(127, 127, 127),
        Colour::Black => RGBColor(0, 0, 0),
    }
}

/// Cluster colours: tab10 without its grey, which is reserved for noise. Ids beyond the
/// palette repeat its colours (the legend says so).
const CATEGORICAL: [RGBColor; 9] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];
const NOISE: RGBColor = RGBColor(190, 190, 190);

fn cluster_colour(cluster: Option<usize>) -> RGBColor {
    cluster.map_or(NOISE, |c| CATEGORICAL[c % CATEGORICAL.len()])
}

/// One entry per cluster present (and for noise), or a single entry when colours repeat.
fn cluster_legend(label: &str, cluster: &[Option<usize>]) -> Vec<(String, Swatch)> {
    if label.is_empty() {
        return Vec::new();
    }
    let mut ids: Vec<usize> = cluster.iter().flatten().copied().collect();
    ids.sort_unstable();
    ids.dedup();
    let mut legend = if ids.len() <= CATEGORICAL.len() {
        ids.iter()
            .map(|&c| {
                (
                    format!("{label}: cluster {c}"),
                    Swatch::Dot(cluster_colour(Some(c))),
                )
            })
            .collect()
    } else {
        vec![(
            format!("{label}: {} clusters (colours repeat)", ids.len()),
            Swatch::Dot(CATEGORICAL[0]),
        )]
    };
    if cluster.iter().any(Option::is_none) {
        legend.push((format!("{label}: noise"), Swatch::Dot(NOISE)));
    }
    legend
}

/// Blue (0) through near-white (0.5) to red (1), clamped (NaN: blue, as viridis): ColorBrewer
/// RdBu's ends and middle, linearly between them.
fn blue_red(t: f64) -> RGBColor {
    interpolated(
        &[
            (33.0, 102.0, 172.0),
            (247.0, 247.0, 247.0),
            (178.0, 24.0, 43.0),
        ],
        t,
    )
}

/// Viridis (matplotlib's perceptually uniform colormap) at `t` in [0, 1], clamped, by linear
/// interpolation between nine stops of the published table.
fn viridis(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 9] = [
        (68.0, 1.0, 84.0),
        (72.0, 40.0, 120.0),
        (62.0, 73.0, 137.0),
        (49.0, 104.0, 142.0),
        (38.0, 130.0, 142.0),
        (31.0, 158.0, 137.0),
        (53.0, 183.0, 121.0),
        (110.0, 206.0, 88.0),
        (253.0, 231.0, 37.0),
    ];
    interpolated(&STOPS, t)
}

/// The colour at `t` in [0, 1] (clamped; NaN: the first stop) of evenly spaced `stops` (at
/// least two), linearly between the two around it.
fn interpolated(stops: &[(f64, f64, f64)], t: f64) -> RGBColor {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let position = t * (stops.len() - 1) as f64;
    // `position` is in [0, stops - 1], so the floor is a valid index and the cast is exact.
    let i = (position.floor() as usize).min(stops.len() - 2);
    let f = position - i as f64;
    let (a, b) = (stops[i], stops[i + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * f).round().clamp(0.0, 255.0) as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    plan: &PanelPlan<'_>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let bars: Vec<&ColourBar> = plan.bars().collect();
    let width = area.dim_in_pixel().0;
    let (plot_area, bar_area) = if bars.is_empty() {
        (area.clone(), None)
    } else {
        let bars_w = BAR_W.saturating_mul(to_u32(bars.len()));
        let (left, right) = area.split_horizontally(width.saturating_sub(bars_w));
        (left, Some(right))
    };
    // The legend goes beside the axes, never over the data.
    let legend: Vec<&(String, Swatch)> = plan.layers.iter().flat_map(|l| &l.legend).collect();
    let (plot_area, legend_area) = if legend.is_empty() {
        (plot_area, None)
    } else {
        let plot_w = plot_area.dim_in_pixel().0;
        let (left, right) =
            plot_area.split_horizontally(plot_w.saturating_sub(plan.legend_width()));
        (left, Some(right))
    };
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(plan.caption(), (FONT, CAPTION_SIZE))
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(plan.x.0..plan.x.1, plan.y.0..plan.y.1)?;
    chart
        .configure_mesh()
        .x_desc(plan.panel.x.label.as_str())
        .y_desc(plan.panel.y.label.as_str())
        .x_labels(6)
        .y_labels(6)
        .x_label_formatter(&|v| tick_label(*v, plan.x))
        .y_label_formatter(&|v| tick_label(*v, plan.y))
        .bold_line_style(RGBColor(232, 232, 232))
        .light_line_style(TRANSPARENT)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .draw()?;
    let bounds = clip::Bounds {
        x: plan.x,
        y: plan.y,
    };
    for layer in &plan.layers {
        draw_marks(&mut chart, &layer.marks, &bounds)?;
    }
    if let Some(legend_area) = legend_area {
        draw_legend(&legend_area, &legend)?;
    }
    if let Some(bar_area) = bar_area {
        for (slot, bar) in bar_area.split_evenly((1, bars.len())).iter().zip(bars) {
            draw_colour_bar(slot, bar)?;
        }
    }
    Ok(())
}

/// A tick label: plotters' own format for ordinary magnitudes, scientific beyond them
/// (plotters would print all 300 digits of 1e300), and an exact 0 for a tick that float
/// rounding left a hair off zero (plotters prints "-0.0" for -1e-17).
fn tick_label(value: f64, (lo, hi): (f64, f64)) -> String {
    let value = if value.abs() <= (hi - lo) * 1e-9 {
        0.0
    } else {
        value
    };
    if value == 0.0 || (1e-4..1e9).contains(&value.abs()) {
        <plotters::coord::types::RangedCoordf64 as ValueFormatter<f64>>::format(&value)
    } else {
        format!("{value:.3e}")
    }
}

fn draw_marks<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    marks: &Marks,
    bounds: &clip::Bounds,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    match marks {
        Marks::Dots(dots) => {
            chart.draw_series(
                dots.iter()
                    .filter(|&&(x, y, _)| bounds.contains((x, y)))
                    .map(|&(x, y, c)| Circle::new((x, y), 3, c.filled())),
            )?;
        }
        Marks::Lines(lines, c, width) => {
            chart.draw_series(
                lines
                    .iter()
                    .flat_map(|line| bounds.polyline(line))
                    .map(|piece| PathElement::new(piece, c.stroke_width(*width))),
            )?;
        }
        Marks::Fill(polygons, c) => {
            chart.draw_series(
                polygons
                    .iter()
                    .map(|p| bounds.polygon(p))
                    .filter(|p| p.len() >= 3)
                    .map(|p| Polygon::new(p, c.filled())),
            )?;
        }
        Marks::Rects(rects, c) => {
            chart.draw_series(
                rects
                    .iter()
                    .filter_map(|r| bounds.rectangle(*r))
                    .map(|r| Rectangle::new(r, c.filled())),
            )?;
        }
    }
    Ok(())
}

/// The legend entries one below the other, level with the top of the axes: each its swatch
/// and its label.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    legend: &[&(String, Swatch)],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let top = i32::try_from(MARGIN + CAPTION_SIZE + 24).unwrap_or(i32::MAX);
    for (i, (text, swatch)) in legend.iter().enumerate() {
        let y = top.saturating_add(
            i32::try_from(i)
                .unwrap_or(i32::MAX)
                .saturating_mul(LEGEND_ROW),
        );
        match *swatch {
            Swatch::Dot(c) => area.draw(&Circle::new((14, y), 4, c.filled())),
            Swatch::Line(c, w) => {
                area.draw(&PathElement::new([(6, y), (22, y)], c.stroke_width(w)))
            }
            Swatch::Fill(c) => area.draw(&Rectangle::new([(6, y - 5), (22, y + 5)], c.filled())),
        }?;
        area.draw_text(
            text,
            &TextStyle::from((FONT, LEGEND_SIZE).into_font())
                .pos(Pos::new(HPos::Left, VPos::Center)),
            (28, y),
        )?;
    }
    Ok(())
}

fn draw_colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    bar: &ColourBar,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    // Line the bar up with the axes beside it: the same top (margin + caption) and bottom
    // (margin + x label area).
    let mut chart = ChartBuilder::on(area)
        .margin_top(MARGIN + CAPTION_SIZE + 14)
        .margin_bottom(MARGIN + X_LABEL_AREA)
        .margin_left(MARGIN)
        .margin_right(4)
        .right_y_label_area_size(72)
        .build_cartesian_2d(0.0..1.0, bar.low..bar.high)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .y_label_formatter(&|v| tick_label(*v, (bar.low, bar.high)))
        .y_desc(bar.label.as_str())
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .draw()?;
    let step = (bar.high - bar.low) / BAR_STEPS as f64;
    chart.draw_series((0..BAR_STEPS).map(|k| {
        let lo = bar.low + step * k as f64;
        let t = (k as f64 + 0.5) / BAR_STEPS as f64;
        // Each step overlaps the next one's half, so no anti-aliased seams show between them.
        let hi = (lo + 2.0 * step).min(bar.high);
        Rectangle::new([(0.0, lo), (1.0, hi)], bar.colour_at(t).filled())
    }))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blue_red_goes_from_blue_through_white_to_red() {
        assert_eq!(blue_red(0.0), RGBColor(33, 102, 172));
        assert_eq!(blue_red(0.5), RGBColor(247, 247, 247));
        assert_eq!(blue_red(1.0), RGBColor(178, 24, 43));
        assert_eq!(blue_red(2.0), blue_red(1.0));
        assert_eq!(blue_red(f64::NAN), blue_red(0.0));
        let reds: Vec<u8> = (0..=10).map(|k| blue_red(f64::from(k) / 20.0).0).collect();
        assert!(reds.windows(2).all(|w| w[0] <= w[1]), "{reds:?}");
    }

    #[test]
    fn viridis_hits_its_ends_and_is_monotone_in_green() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(-3.0), viridis(0.0));
        assert_eq!(viridis(f64::NAN), viridis(0.0));
        let greens: Vec<u8> = (0..=20).map(|k| viridis(f64::from(k) / 20.0).1).collect();
        assert!(greens.windows(2).all(|w| w[0] <= w[1]), "{greens:?}");
    }

    #[test]
    fn tick_labels_are_short_and_never_negative_zero() {
        assert_eq!(tick_label(-2.7e-17, (-0.4, 0.4)), "0.0");
        assert_eq!(tick_label(0.25, (0.0, 1.0)), "0.25");
        assert_eq!(tick_label(-1.0, (-1.0, 1.0)), "-1.0");
        assert_eq!(tick_label(2e300, (0.0, 1e301)), "2.000e300");
        assert_eq!(tick_label(3e-7, (0.0, 1e-6)), "3.000e-7");
    }

    #[test]
    fn runs_break_at_gaps() {
        let v = [1.0, f64::NAN, 2.0, 3.0, f64::INFINITY, 4.0];
        let runs = finite_runs(v.len(), |i| v[i].is_finite(), |i| vec![v[i]]);
        assert_eq!(runs, vec![vec![1.0], vec![2.0, 3.0], vec![4.0]]);
    }

    #[test]
    fn fitted_ranges_are_padded_and_never_empty() {
        assert_eq!(widened(None), (0.0, 1.0));
        assert_eq!(widened(Some((2.0, 2.0))), (1.8, 2.2));
        assert_eq!(widened(Some((0.0, 0.0))), (-0.5, 0.5));
        let (lo, hi) = padded(span([0.0, 10.0, f64::NAN].into_iter()));
        assert!((lo + 0.5).abs() < 1e-12 && (hi - 10.5).abs() < 1e-12);
        assert_eq!(drawable((-f64::MAX, f64::INFINITY)), (-1e300, 1e300));
        assert_eq!(drawable((0.0, 1.0)), (0.0, 1.0));
        let (lo, hi) = drawable((1e15, 1e15 + 1.0));
        assert!(hi - lo >= 1e6 && lo < 1e15 && hi > 1e15 + 1.0);
        let (lo, hi) = drawable((0.0, 1e-300));
        assert!(hi - lo >= 1e-200);
    }

    #[test]
    fn the_legend_is_beside_the_axes_not_on_the_data() {
        // Points over the whole data area, the top right corner included.
        let grid: Vec<f64> = (0..=10).map(|i| f64::from(i) / 10.0).collect();
        let (x, y): (Vec<f64>, Vec<f64>) = grid
            .iter()
            .flat_map(|&a| grid.iter().map(move |&b| (a, b)))
            .unzip();
        let figure = Figure {
            name: "f".into(),
            title: String::new(),
            columns: 1,
            panels: vec![Panel {
                title: "p".into(),
                x: crate::figure::Axis::fixed("x", 0.0, 1.0),
                y: crate::figure::Axis::fixed("y", 0.0, 1.0),
                layers: vec![Layer::Points {
                    label: "the data".into(),
                    x,
                    y,
                    colour: Colour::Blue,
                }],
            }],
        };
        let svg = render_svg(&figure).unwrap();
        let number = |tag: &str, attr: &str| -> Vec<f64> {
            svg.split(&format!("<{tag} "))
                .skip(1)
                .filter_map(|e| {
                    let rest = e.split(&format!("{attr}=\"")).nth(1)?;
                    rest.split('"').next()?.parse().ok()
                })
                .collect()
        };
        let rightmost_point = number("circle", "cx").into_iter().fold(0.0, f64::max);
        let label_x: f64 = svg
            .split("<text")
            .skip(1)
            .find_map(|t| {
                let (head, body) = t.split_at(t.find('>')?);
                let body = &body[1..body.find("</text>")?];
                let x = head.split("x=\"").nth(1)?.split('"').next()?;
                (body.trim() == "the data").then(|| x.parse().ok())?
            })
            .expect("the legend label is text with an x");
        assert!(label_x > rightmost_point, "{label_x} <= {rightmost_point}");
    }

    #[test]
    fn cluster_legend_lists_clusters_and_noise() {
        let legend = cluster_legend("demo", &[Some(2), None, Some(0), Some(2)]);
        let labels: Vec<&str> = legend.iter().map(|(l, _)| l.as_str()).collect();
        assert_eq!(
            labels,
            ["demo: cluster 0", "demo: cluster 2", "demo: noise"]
        );
        let many: Vec<Option<usize>> = (0..12).map(Some).collect();
        assert_eq!(cluster_legend("c", &many).len(), 1);
        assert!(cluster_legend("", &many).is_empty());
    }
}
