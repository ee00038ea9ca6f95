//! Property: whatever numbers a figure holds (NaN, infinities, huge, tiny, mismatched
//! lengths, odd ranges), rendering returns a value or a `PlotError` — it never panics and
//! never hangs — and the same figure always gives the same SVG.

use concord_plot::{Axis, Colour, Figure, Layer, Panel, Scale, render_svg};
use proptest::prelude::*;

fn number() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -10.0..10.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(f64::MAX),
        1 => Just(-1e300),
        1 => Just(1e-310),
        1 => Just(0.0),
    ]
}

/// `n` numbers, or (rarely, to reach the length checks) some other count.
fn numbers(n: usize) -> impl Strategy<Value = Vec<f64>> {
    let len = prop_oneof![12 => Just(n), 1 => 0..8usize];
    len.prop_flat_map(|len| prop::collection::vec(number(), len))
}

fn range() -> impl Strategy<Value = Option<(f64, f64)>> {
    prop_oneof![
        4 => Just(None),
        2 => Just(Some((-1.0, 1.0))),
        1 => (number(), number()).prop_map(Some),
    ]
}

fn layer() -> impl Strategy<Value = Layer> {
    (0..8usize).prop_flat_map(layer_of)
}

fn layer_of(n: usize) -> impl Strategy<Value = Layer> {
    let numbers = move || numbers(n);
    prop_oneof![
        (numbers(), numbers()).prop_map(|(x, y)| Layer::Points {
            label: "points".into(),
            x,
            y,
            colour: Colour::Blue,
        }),
        (numbers(), numbers(), numbers(), range()).prop_map(|(x, y, value, range)| {
            Layer::Shaded {
                label: "shaded".into(),
                x,
                y,
                value,
                scale: Scale {
                    label: "value".into(),
                    range,
                    ..Scale::default()
                },
            }
        }),
        (
            numbers(),
            numbers(),
            prop::collection::vec(prop::option::of(0..20usize), n)
        )
            .prop_map(|(x, y, cluster)| Layer::Clusters {
                label: "clusters".into(),
                x,
                y,
                cluster,
            }),
        (numbers(), numbers()).prop_map(|(x, y)| Layer::Curve {
            label: String::new(),
            x,
            y,
            colour: Colour::Black,
        }),
        (numbers(), numbers(), numbers()).prop_map(|(x, low, high)| Layer::Band {
            label: "band".into(),
            x,
            low,
            high,
            colour: Colour::Orange,
        }),
        (
            numbers(),
            numbers(),
            prop_oneof![3 => Just(0.5), 1 => number()]
        )
            .prop_map(|(x, height, width)| Layer::Bars {
                label: "bars".into(),
                x,
                height,
                width,
                colour: Colour::Green,
            }),
        (numbers(), numbers()).prop_map(|(a, b)| Layer::Segments {
            label: "segments".into(),
            from: a.iter().map(|&v| (v, -v)).collect(),
            to: b.iter().map(|&v| (-v, v)).collect(),
            colour: Colour::Grey,
        }),
    ]
}

fn figure() -> impl Strategy<Value = Figure> {
    let panel = (prop::collection::vec(layer(), 0..4), range(), range())
        .prop_map(|(layers, x, y)| Panel {
            title: "panel".into(),
            x: Axis {
                label: "x".into(),
                range: x,
            },
            y: Axis {
                label: "y".into(),
                range: y,
            },
            layers,
        })
        .boxed();
    let panels = prop_oneof![1 => Just(0), 8 => 1..4usize]
        .prop_flat_map(move |n| prop::collection::vec(panel.clone(), n));
    let columns = prop_oneof![1 => Just(0), 8 => 1..4usize];
    (panels, columns).prop_map(|(panels, columns)| Figure {
        name: "random".into(),
        title: "random".into(),
        columns,
        panels,
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn rendering_never_panics_and_is_deterministic(figure in figure()) {
        let first = render_svg(&figure);
        let second = render_svg(&figure);
        match (first, second) {
            (Ok(a), Ok(b)) => {
                prop_assert!(a.starts_with("<svg"));
                prop_assert_eq!(a, b);
            }
            (Err(a), Err(b)) => prop_assert_eq!(a.to_string(), b.to_string()),
            (a, b) => prop_assert!(false, "{:?} then {:?}", a.is_ok(), b.is_ok()),
        }
    }
}
