//! A figure as plain data: what `cargo xtask reproduce` writes into its JSON files and what
//! [`crate::render_svg`] draws. Nothing here knows about SVG.

use serde::{Deserialize, Serialize};

/// One figure: a grid of panels, read left to right, top to bottom.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Figure {
    /// File stem: `concord demo`, `concord audit` and `cargo xtask reproduce` draw a
    /// figure named `fig3_5` to `fig3_5.svg`. Error messages name the figure by it.
    pub name: String,
    /// Shown above the panels.
    pub title: String,
    /// Panels per row of the grid (at least 1).
    pub columns: usize,
    /// The panels, each one sub-figure of the thesis figure (3.5a, 3.5b, ...).
    pub panels: Vec<Panel>,
}

/// One set of axes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Panel {
    /// Shown above the axes, e.g. "(a) training data".
    pub title: String,
    /// The horizontal axis.
    pub x: Axis,
    /// The vertical axis.
    pub y: Axis,
    /// Drawn in order: later layers on top.
    pub layers: Vec<Layer>,
}

impl Panel {
    /// A panel of one [`Layer::Shaded`]: the points `(x[i], y[i])` of `points`, each
    /// coloured by `value[i]` on `scale`. An empty `label` keeps the layer out of the legend
    /// (the colour bar already names the value).
    pub fn shaded(
        title: impl Into<String>,
        (x_axis, y_axis): (Axis, Axis),
        label: impl Into<String>,
        (x, y): (Vec<f64>, Vec<f64>),
        value: Vec<f64>,
        scale: Scale,
    ) -> Self {
        Self {
            title: title.into(),
            x: x_axis,
            y: y_axis,
            layers: vec![Layer::Shaded {
                label: label.into(),
                x,
                y,
                value,
                scale,
            }],
        }
    }

    /// A panel of one [`Layer::Clusters`]: the points `(x[i], y[i])` of `points`, each
    /// coloured by its `cluster[i]` (`None`: noise, grey); `label` heads the legend entries.
    pub fn clusters(
        title: impl Into<String>,
        (x_axis, y_axis): (Axis, Axis),
        label: impl Into<String>,
        (x, y): (Vec<f64>, Vec<f64>),
        cluster: Vec<Option<usize>>,
    ) -> Self {
        Self {
            title: title.into(),
            x: x_axis,
            y: y_axis,
            layers: vec![Layer::Clusters {
                label: label.into(),
                x,
                y,
                cluster,
            }],
        }
    }
}

/// An axis: its label and, optionally, a fixed range (otherwise fitted to the data).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    /// E.g. "state x" or "aleatoric variance".
    pub label: String,
    /// `(low, high)`, `low < high`; `None` fits the data with a small margin.
    pub range: Option<(f64, f64)>,
}

impl Axis {
    /// An axis fitted to the data.
    pub fn new(label: impl Into<String>) -> Self {
        Self {
            label: label.into(),
            range: None,
        }
    }

    /// An axis with a fixed range.
    pub fn fixed(label: impl Into<String>, low: f64, high: f64) -> Self {
        Self {
            label: label.into(),
            range: Some((low, high)),
        }
    }
}

/// A fixed colour of the figure palette (distinguishable, also in grey print).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Colour {
    /// The default series colour.
    Blue,
    /// Training data overlaid on predictions, as in the thesis.
    Red,
    /// Second series.
    Orange,
    /// Third series.
    Green,
    /// Fourth series.
    Purple,
    /// Context: noise points, unchanged data.
    Grey,
    /// Reference lines.
    Black,
}

/// A continuous colour scale for values (uncertainty, conflict, action): drawn as a colour
/// bar with its label beside the panel.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Scale {
    /// E.g. "conflict value".
    pub label: String,
    /// `(low, high)`; `None` fits the values.
    pub range: Option<(f64, f64)>,
    /// The colours the range maps onto (absent in JSON: viridis).
    #[serde(default)]
    pub palette: Palette,
}

/// The colour map of a [`Scale`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Palette {
    /// Viridis, dark to bright: for magnitudes (uncertainty, conflict).
    #[default]
    Viridis,
    /// Blue through white to red: for signed values whose two ends are two sides, as the
    /// thesis draws a sidestep to the left (blue) and to the right (red).
    BlueRed,
}

/// Something drawn on a panel. Every layer with a non-empty `label` appears in the legend.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Layer {
    /// Points in one colour.
    Points {
        /// Legend entry.
        label: String,
        /// Horizontal coordinates.
        x: Vec<f64>,
        /// Vertical coordinates, as many as `x`.
        y: Vec<f64>,
        /// Their colour.
        colour: Colour,
    },
    /// Points coloured by a value on a continuous scale.
    Shaded {
        /// Legend entry.
        label: String,
        /// Horizontal coordinates.
        x: Vec<f64>,
        /// Vertical coordinates, as many as `x`.
        y: Vec<f64>,
        /// The value of each point, as many as `x`.
        value: Vec<f64>,
        /// How values map to colours.
        scale: Scale,
    },
    /// Points coloured by cluster id; `None` is noise (grey).
    Clusters {
        /// Legend entry.
        label: String,
        /// Horizontal coordinates.
        x: Vec<f64>,
        /// Vertical coordinates, as many as `x`.
        y: Vec<f64>,
        /// Cluster of each point, as many as `x`.
        cluster: Vec<Option<usize>>,
    },
    /// A polyline through `(x[i], y[i])` in order.
    Curve {
        /// Legend entry.
        label: String,
        /// Horizontal coordinates.
        x: Vec<f64>,
        /// Vertical coordinates, as many as `x`.
        y: Vec<f64>,
        /// Its colour.
        colour: Colour,
    },
    /// A shaded band between two curves over the same `x` (an uncertainty interval).
    Band {
        /// Legend entry.
        label: String,
        /// Horizontal coordinates, ascending.
        x: Vec<f64>,
        /// Lower edge, as many as `x`.
        low: Vec<f64>,
        /// Upper edge, as many as `x`.
        high: Vec<f64>,
        /// Its colour (drawn translucent).
        colour: Colour,
    },
    /// Bars from 0 to `height` centred on `x` (histograms).
    Bars {
        /// Legend entry.
        label: String,
        /// Bar centres.
        x: Vec<f64>,
        /// Bar heights, as many as `x`.
        height: Vec<f64>,
        /// Bar width in data units.
        width: f64,
        /// Their colour.
        colour: Colour,
    },
    /// Line segments `from[i] -> to[i]` (trajectories, corrections, pairs).
    Segments {
        /// Legend entry.
        label: String,
        /// Start points `(x, y)`.
        from: Vec<(f64, f64)>,
        /// End points, as many as `from`.
        to: Vec<(f64, f64)>,
        /// Their colour.
        colour: Colour,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shaded_and_clusters_build_one_layer_panels() {
        let axes = || (Axis::new("x"), Axis::fixed("y", 0.0, 1.0));
        let points = || (vec![0.0, 1.0], vec![0.5, 0.5]);
        let scale = Scale {
            label: "v".into(),
            range: None,
            ..Scale::default()
        };
        let shaded = Panel::shaded("s", axes(), "", points(), vec![0.1, 0.2], scale.clone());
        assert_eq!(
            shaded,
            Panel {
                title: "s".into(),
                x: Axis::new("x"),
                y: Axis::fixed("y", 0.0, 1.0),
                layers: vec![Layer::Shaded {
                    label: String::new(),
                    x: vec![0.0, 1.0],
                    y: vec![0.5, 0.5],
                    value: vec![0.1, 0.2],
                    scale,
                }],
            }
        );
        let clusters = Panel::clusters("c", axes(), "classes", points(), vec![Some(0), None]);
        assert_eq!(
            clusters.layers,
            [Layer::Clusters {
                label: "classes".into(),
                x: vec![0.0, 1.0],
                y: vec![0.5, 0.5],
                cluster: vec![Some(0), None],
            }]
        );
        assert_eq!(
            (clusters.title.as_str(), clusters.x, clusters.y),
            ("c", axes().0, axes().1)
        );
    }
}
