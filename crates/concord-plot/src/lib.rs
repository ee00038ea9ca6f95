//! Figures as data, rendered to self-contained SVG, and the HTML pages that link them.
//!
//! A [`Figure`] is plain serialisable data: a grid of [`Panel`]s, each with two [`Axis`]es and
//! [`Layer`]s (points, points shaded on a continuous [`Scale`], cluster-coloured points,
//! curves, translucent bands, bars, segments). `cargo xtask reproduce` stores it in its JSON
//! files and [`render_svg`] draws it into a string; `concord demo` and `concord audit` draw
//! their plots the same way. [`Panel::shaded`] and [`Panel::clusters`] build the two
//! panels those commands draw most (points coloured by a value, or by cluster). A [`Page`]
//! of [`Section`]s (text, an image href, [`CheckRow`]s, a [`Table`], [`Link`]s) becomes one
//! HTML5 document with [`Page::to_html`], and [`missing_links`] lists the hrefs of a page
//! that do not exist on disk (the reproduction index and the audit refuse to write a page
//! with any, and their tests assert there are none).
//!
//! The crate writes no files: callers write the strings it returns (the CLI and `xtask`
//! through `concord_data::io::write_with`, so a reader never sees a half-written file).
//!
//! ```
//! use concord_plot::{Axis, Colour, Figure, Layer, Panel, Scale, render_svg};
//!
//! let x = vec![0.0, 1.0, 2.0, 3.0];
//! let figure = Figure {
//!     name: "example".into(),
//!     title: "Conflict along a line".into(),
//!     columns: 1,
//!     panels: vec![Panel {
//!         title: "(a) demonstrations".into(),
//!         x: Axis::new("state x"),
//!         y: Axis::fixed("action", -1.0, 1.0),
//!         layers: vec![
//!             Layer::Shaded {
//!                 label: "demonstrations".into(),
//!                 x: x.clone(),
//!                 y: vec![0.5, -0.5, 0.4, -0.6],
//!                 value: vec![0.1, 0.9, 0.8, 0.2],
//!                 scale: Scale { label: "conflict value".into(), range: Some((0.0, 1.0)), ..Scale::default() },
//!             },
//!             Layer::Curve {
//!                 label: "policy".into(),
//!                 x,
//!                 y: vec![0.0, 0.0, 0.0, 0.0],
//!                 colour: Colour::Black,
//!             },
//!         ],
//!     }],
//! };
//! let svg = render_svg(&figure)?;
//! assert!(svg.starts_with("<svg"));
//! for text in ["Conflict along a line", "state x", "action", "policy", "conflict value"] {
//!     assert!(svg.contains(text));
//! }
//! # Ok::<(), concord_plot::PlotError>(())
//! ```
//!
//! # Drawing rules
//! - Each panel has its title, axis labels, tick labels and, for layers with a non-empty
//!   label, a legend (a cluster layer gets one entry per cluster and one for noise; with
//!   more than nine clusters the colours repeat and the clusters share one entry saying
//!   how many there are). Each
//!   [`Layer::Shaded`] gets a colour bar with its scale's label beside the panel, in its
//!   [`Palette`]: viridis (computed here from nine stops of matplotlib's table) or, for
//!   signed values with two sides, blue-white-red (ColorBrewer's RdBu ends); values beyond a
//!   fixed scale range take the end colours. Clusters use tab10 without grey; noise is light grey.
//! - The legend goes beside the axes, between the data area and any colour bar, one entry
//!   below the other: it never covers data. Panels are 460 x 360 px plus 100 px per colour
//!   bar plus the legend's width, widened when a caption or the figure title would not fit
//!   (plotters does not wrap text); `columns` panels per row, fewer when there are fewer
//!   panels.
//! - Axes without a fixed range fit the drawn data with 5% padding; data outside a fixed
//!   range is clipped (plotters itself does not clip). Every range is kept within ±1e300
//!   and at least 1e-9 of its magnitude wide (plotters' tick search does not end on
//!   overflowing or vanishing spans), so finite data beyond ±1e300 falls outside even a
//!   fitted axis and is clipped too (without a note in the title).
//! - Non-finite coordinates and values (NaN, ±inf) are not drawn — a curve or band is broken
//!   at the gap — and the panel title says how many were dropped. Everything a caller can
//!   get wrong (no panels, 0 columns, series of one layer with different lengths, a fixed
//!   range that is not finite and increasing, a bar width that is not positive) is a
//!   [`PlotError`] naming the figure, the panel and the layer; rendering never panics.
//! - Output is deterministic: the same figure gives byte-identical SVG, also after a JSON
//!   round trip of a figure whose numbers are all finite (serde_json writes NaN and ±inf
//!   as `null`, which does not read back as a number).
//!
//! # Why plotters without fonts
//! plotters (pinned with `default-features = false` and only `svg_backend`, `line_series`,
//! `point_series`) draws text on its SVG backend as `<text>` elements with
//! `font-family="sans-serif"`, leaving glyphs to the browser. Without its `ttf` (fontconfig
//! and freetype) or `ab_glyph` features it falls back to a built-in width estimate for
//! layout, which is all a vector backend needs, so no font files are read at build or run
//! time; the tests assert that every title, label, tick, legend entry and colour-bar label
//! is present as text. plotters brings its axes and tick placement; the legend,
//! geometry, clipping, colours and colour bars are done here.

mod clip;
mod error;
mod figure;
mod page;
mod render;

pub use error::PlotError;
pub use figure::{Axis, Colour, Figure, Layer, Palette, Panel, Scale};
pub use page::{CheckRow, Link, Page, Section, Table, escape, missing_links};
pub use render::render_svg;
