//! Rendering a figure with every kind of layer: the text a reader needs is in the SVG, the
//! output is deterministic, and bad input is an error naming where it is.

use concord_plot::{Axis, Colour, Figure, Layer, Palette, Panel, PlotError, Scale, render_svg};

fn sample() -> Figure {
    let xs: Vec<f64> = (0..40).map(|i| f64::from(i) / 39.0 * 6.0 - 3.0).collect();
    let mean: Vec<f64> = xs.iter().map(|x| x.sin()).collect();
    Figure {
        name: "sample".into(),
        title: "Sample figure & <friends>".into(),
        columns: 2,
        panels: vec![
            Panel {
                title: "(a) curve, band and data".into(),
                x: Axis::new("state x"),
                y: Axis::new("action a"),
                layers: vec![
                    Layer::Band {
                        label: "±2σ".into(),
                        x: xs.clone(),
                        low: mean.iter().map(|m| m - 0.4).collect(),
                        high: mean.iter().map(|m| m + 0.4).collect(),
                        colour: Colour::Blue,
                    },
                    Layer::Curve {
                        label: "mean".into(),
                        x: xs.clone(),
                        y: mean.clone(),
                        colour: Colour::Blue,
                    },
                    Layer::Points {
                        label: "training data".into(),
                        x: vec![-2.0, 0.0, 1.0, f64::NAN],
                        y: vec![-0.9, 0.1, 0.8, 0.0],
                        colour: Colour::Red,
                    },
                ],
            },
            Panel {
                title: "(b) conflict per point".into(),
                x: Axis::fixed("state x", -3.0, 3.0),
                y: Axis::fixed("state y", -1.0, 1.0),
                layers: vec![Layer::Shaded {
                    label: "demonstrations".into(),
                    x: xs.clone(),
                    y: mean.clone(),
                    value: xs.iter().map(|x| x.abs() / 3.0).collect(),
                    scale: Scale {
                        label: "conflict value".into(),
                        range: Some((0.0, 1.0)),
                        ..Scale::default()
                    },
                }],
            },
            Panel {
                title: "(c) clusters".into(),
                x: Axis::new("state x"),
                y: Axis::new("state y"),
                layers: vec![
                    Layer::Clusters {
                        label: "options".into(),
                        x: vec![0.0, 0.1, 1.0, 1.1, 3.0],
                        y: vec![0.0, 0.1, 1.0, 1.1, 0.0],
                        cluster: vec![Some(0), Some(0), Some(1), Some(1), None],
                    },
                    Layer::Segments {
                        label: "corrections".into(),
                        from: vec![(0.0, 0.0)],
                        to: vec![(1.0, 1.0)],
                        colour: Colour::Black,
                    },
                ],
            },
            Panel {
                title: "(d) histogram".into(),
                x: Axis::new("lateral action"),
                y: Axis::new("count"),
                layers: vec![Layer::Bars {
                    label: String::new(),
                    x: vec![-1.0, 0.0, 1.0],
                    height: vec![3.0, 1.0, 5.0],
                    width: 0.8,
                    colour: Colour::Green,
                }],
            },
        ],
    }
}

/// The text of every `<text>` element, in document order.
fn texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let body = &t[t.find('>')? + 1..];
            Some(body[..body.find("</text>")?].trim().to_owned())
        })
        .collect()
}

/// The `width` and `height` attributes of the root `<svg>` element.
fn size(svg: &str) -> (u32, u32) {
    let head = &svg[..svg.find('>').unwrap()];
    let attr = |name: &str| -> u32 {
        let start = head.find(&format!(" {name}=\"")).unwrap() + name.len() + 3;
        head[start..start + head[start..].find('"').unwrap()]
            .parse()
            .unwrap()
    };
    (attr("width"), attr("height"))
}

#[test]
fn titles_axis_labels_ticks_legend_and_colour_bar_are_text_in_the_svg() {
    let svg = render_svg(&sample()).unwrap();
    assert!(svg.starts_with("<svg"), "{}", &svg[..80]);
    let texts = texts(&svg);
    for expected in [
        "Sample figure &amp; &lt;friends&gt;",
        "(a) curve, band and data (1 non-finite values not drawn)",
        "(b) conflict per point",
        "state x",
        "action a",
        "state y",
        "lateral action",
        "count",
        "±2σ",
        "mean",
        "training data",
        "demonstrations",
        "conflict value",
        "options: cluster 0",
        "options: cluster 1",
        "options: noise",
        "corrections",
    ] {
        assert!(
            texts.iter().any(|t| t == expected),
            "no text {expected:?} in {texts:?}"
        );
    }
    // Tick labels: the colour bar of panel (b) runs over the fixed scale 0..1.
    for tick in ["0.0", "0.5", "1.0"] {
        assert!(
            texts.iter().any(|t| t == tick),
            "no tick {tick} in {texts:?}"
        );
    }
    // The colour bar is a viridis gradient from its dark to its light end.
    let upper = svg.to_uppercase();
    // First and last of its 64 steps (viridis at 1/128 and 127/128).
    assert!(upper.contains("FILL=\"#440356\""), "no dark viridis end");
    assert!(upper.contains("FILL=\"#F4E528\""), "no light viridis end");
    assert!(!svg.contains("NaN") && !svg.contains("inf"));
}

#[test]
fn a_blue_red_scale_draws_the_two_sides_blue_and_red() {
    let figure = Figure {
        name: "sides".into(),
        title: "two sides".into(),
        columns: 1,
        panels: vec![Panel::shaded(
            "lateral action",
            (Axis::new("x"), Axis::new("y")),
            "demonstrations",
            (vec![0.0, 1.0], vec![0.0, 1.0]),
            vec![-1.0, 1.0],
            Scale {
                label: "action a_x".into(),
                range: Some((-1.0, 1.0)),
                palette: Palette::BlueRed,
            },
        )],
    };
    let upper = render_svg(&figure).unwrap().to_uppercase();
    // The dots at -1 and +1 take the palette's ends; nothing is drawn in viridis.
    assert!(upper.contains("FILL=\"#2166AC\""), "no blue (left) dot");
    assert!(upper.contains("FILL=\"#B2182B\""), "no red (right) dot");
    assert!(!upper.contains("#440356") && !upper.contains("#F4E528"));
    // The legend's dot is grey, not the white middle of the scale.
    assert!(upper.contains("FILL=\"#808080\""), "no grey legend dot");
    let json = serde_json::to_string(&figure).unwrap();
    assert!(json.contains("\"palette\":\"blue_red\""), "{json}");
}

#[test]
fn the_same_figure_gives_the_same_bytes_also_after_a_json_round_trip() {
    let figure = sample();
    let first = render_svg(&figure).unwrap();
    assert_eq!(first, render_svg(&figure).unwrap());
    let mut finite = figure.clone();
    if let Layer::Points { x, .. } = &mut finite.panels[0].layers[2] {
        x[3] = 2.5;
    }
    let json = serde_json::to_string(&finite).unwrap();
    let back: Figure = serde_json::from_str(&json).unwrap();
    assert_eq!(render_svg(&finite).unwrap(), render_svg(&back).unwrap());
    assert_ne!(render_svg(&finite).unwrap(), first);
}

#[test]
fn columns_lay_the_panels_out_in_a_grid() {
    let mut figure = sample();
    let (w2, h2) = size(&render_svg(&figure).unwrap());
    figure.columns = 1;
    let (w1, h1) = size(&render_svg(&figure).unwrap());
    assert_eq!(w2, 2 * w1);
    figure.columns = 4;
    let (w4, h4) = size(&render_svg(&figure).unwrap());
    assert_eq!(w4, 4 * w1);
    // Four panels: 4, 2 and 1 rows below the same title band.
    assert_eq!(h1 - h2, 2 * (h2 - h4));
    assert_eq!(h1 - h4, 3 * (h2 - h4));
    // More columns than panels: no empty cells.
    figure.columns = 9;
    assert_eq!(size(&render_svg(&figure).unwrap()).0, w4);
}

fn one_panel(layer: Layer, x: Axis, y: Axis) -> Figure {
    Figure {
        name: "one".into(),
        title: String::new(),
        columns: 1,
        panels: vec![Panel {
            title: "only".into(),
            x,
            y,
            layers: vec![layer],
        }],
    }
}

#[test]
fn points_outside_a_fixed_range_are_clipped_and_unlabelled_layers_have_no_legend() {
    let points = Layer::Points {
        label: String::new(),
        x: vec![0.5, 0.2, 7.0],
        y: vec![0.5, 0.9, 0.5],
        colour: Colour::Blue,
    };
    let fixed = one_panel(
        points.clone(),
        Axis::fixed("x", 0.0, 1.0),
        Axis::fixed("y", 0.0, 1.0),
    );
    assert_eq!(render_svg(&fixed).unwrap().matches("<circle").count(), 2);
    let fitted = one_panel(points, Axis::new("x"), Axis::new("y"));
    assert_eq!(render_svg(&fitted).unwrap().matches("<circle").count(), 3);
}

#[test]
fn mismatched_lengths_name_figure_panel_and_layer() {
    let mut figure = sample();
    if let Layer::Shaded { value, .. } = &mut figure.panels[1].layers[0] {
        value.pop();
    }
    let err = render_svg(&figure).unwrap_err();
    assert!(matches!(err, PlotError::LengthMismatch { .. }), "{err:?}");
    assert_eq!(
        err.to_string(),
        "figure `sample`, panel 2 \"(b) conflict per point\", layer 1 (shaded \"demonstrations\"): \
         `value` has 39 entries but `x` has 40"
    );
}

#[test]
fn bad_figures_are_errors_not_panics() {
    let mut empty = sample();
    empty.panels.clear();
    assert_eq!(
        render_svg(&empty).unwrap_err().to_string(),
        "figure `sample` has no panels"
    );
    let mut no_columns = sample();
    no_columns.columns = 0;
    assert!(matches!(
        render_svg(&no_columns),
        Err(PlotError::NoColumns { .. })
    ));
    let mut reversed = sample();
    reversed.panels[3].y = Axis::fixed("count", 5.0, 1.0);
    let err = render_svg(&reversed).unwrap_err().to_string();
    assert!(
        err.contains("panel 4 \"(d) histogram\", y axis: range (5, 1)"),
        "{err}"
    );
    let mut bad_scale = sample();
    if let Layer::Shaded { scale, .. } = &mut bad_scale.panels[1].layers[0] {
        scale.range = Some((0.0, f64::NAN));
    }
    let err = render_svg(&bad_scale).unwrap_err().to_string();
    assert!(
        err.contains("layer 1 (shaded \"demonstrations\"), colour scale"),
        "{err}"
    );
    let mut bad_width = sample();
    if let Layer::Bars { width, .. } = &mut bad_width.panels[3].layers[0] {
        *width = 0.0;
    }
    assert!(matches!(
        render_svg(&bad_width),
        Err(PlotError::InvalidWidth { .. })
    ));
}

#[test]
fn all_non_finite_data_still_renders_empty_axes() {
    let figure = one_panel(
        Layer::Curve {
            label: "gone".into(),
            x: vec![f64::NAN, 1.0],
            y: vec![0.0, f64::INFINITY],
            colour: Colour::Black,
        },
        Axis::new("x"),
        Axis::new("y"),
    );
    let svg = render_svg(&figure).unwrap();
    assert!(
        texts(&svg)
            .iter()
            .any(|t| t == "only (2 non-finite values not drawn)")
    );
}

#[test]
fn extreme_magnitudes_render_without_panicking() {
    for (lo, hi) in [
        (-1e300, 1e300),
        (0.0, 1e-300),
        (1e15, 1e15 + 1.0),
        (-1e308, 1e308),
        (-f64::MAX, f64::MAX),
    ] {
        let figure = one_panel(
            Layer::Points {
                label: "p".into(),
                x: vec![lo, hi],
                y: vec![hi, lo],
                colour: Colour::Blue,
            },
            Axis::new("x"),
            Axis::new("y"),
        );
        let svg = render_svg(&figure).unwrap();
        let texts = texts(&svg);
        assert!(texts.iter().any(|t| t == "p"), "{lo} {hi}: no legend entry");
        // Ranges are kept within ±1e300 (see the crate doc): points inside are both drawn,
        // beside the legend's swatch.
        if lo.abs().max(hi.abs()) <= 1e300 {
            assert_eq!(svg.matches("<circle").count(), 3, "{lo} {hi}");
        }
        assert!(
            texts
                .iter()
                .any(|t| t.contains('e') && t.parse::<f64>().is_ok()),
            "{lo} {hi}: no tick in e-notation among {texts:?}"
        );
        for t in &texts {
            let lower = t.to_lowercase();
            assert!(
                !lower.contains("nan") && !lower.contains("inf"),
                "{lo} {hi}: {t}"
            );
        }
    }
}

#[test]
fn long_titles_widen_the_panels_instead_of_being_cut() {
    let mut figure = sample();
    let (base, _) = size(&render_svg(&figure).unwrap());
    figure.panels[0].title = "a caption far longer than one panel of the grid is wide, ".repeat(2);
    let (wider, _) = size(&render_svg(&figure).unwrap());
    assert!(wider > base, "{wider} <= {base}");
    let mut titled = sample();
    titled.title = "a figure title that is much longer than two panels side by side ".repeat(3);
    assert!(size(&render_svg(&titled).unwrap()).0 > base);
}
