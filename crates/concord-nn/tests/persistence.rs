//! JSON save and load: identical parameters, identical predictions, clear errors.

use concord_nn::{Activation, Architecture, Init, Network, NnError, Table, seeded_rng};
use rand::RngExt;

fn split_net(seed: u64) -> Network<f32> {
    let arch =
        Architecture::split(3, &[32, 16], Activation::LeakyRelu, 2, 3).with_hidden_dropout(0.1);
    Network::new(arch, Init::KaimingUniform, &mut seeded_rng(seed, 0)).unwrap()
}

fn inputs(rows: usize) -> Table<f32> {
    let mut rng = seeded_rng(5, 5);
    Table::new(
        rows,
        3,
        (0..rows * 3).map(|_| rng.random_range(-3.0..3.0)).collect(),
    )
    .unwrap()
}

#[test]
fn json_round_trip_reproduces_predictions_bit_for_bit() {
    let net = split_net(1);
    let text = net.to_json().unwrap();
    let copy = Network::<f32>::from_json(&text).unwrap();
    assert_eq!(copy, net);
    let x = inputs(300);
    assert_eq!(copy.predict(&x).unwrap(), net.predict(&x).unwrap());
    // Sampled (MC dropout) predictions too, from the same seed.
    assert_eq!(
        copy.predict_sampled(&x, &mut seeded_rng(2, 0)).unwrap(),
        net.predict_sampled(&x, &mut seeded_rng(2, 0)).unwrap()
    );
    // Saving again gives the same text.
    assert_eq!(copy.to_json().unwrap(), text);
}

#[test]
fn f64_networks_round_trip_too() {
    let arch = Architecture::mlp(2, &[8], Activation::Softplus, 1);
    let net: Network<f64> = Network::new(
        arch,
        Init::GaussianPrior {
            variance_scale: 1.0,
        },
        &mut seeded_rng(3, 0),
    )
    .unwrap();
    let copy = Network::<f64>::from_json(&net.to_json().unwrap()).unwrap();
    assert_eq!(copy.params(), net.params());
}

#[test]
fn every_f32_bit_pattern_class_survives_json() {
    // Parameters sweep exponents from tiny subnormals to huge values: each must parse back
    // to the same bits, or loaded networks would drift from saved ones.
    let arch = Architecture::mlp(1, &[4], Activation::Identity, 1);
    let count = 4 + 4 + 4 + 1;
    let mut rng = seeded_rng(4, 0);
    for _ in 0..2000 {
        let params: Vec<f32> = (0..count)
            .map(|_| {
                loop {
                    let v = f32::from_bits(rng.random::<u32>());
                    if v.is_finite() {
                        break v;
                    }
                }
            })
            .collect();
        let net = Network::from_params(arch.clone(), params.clone()).unwrap();
        let copy = Network::<f32>::from_json(&net.to_json().unwrap()).unwrap();
        let bits = |p: &[f32]| p.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(copy.params()), bits(&params));
    }
}

#[test]
fn save_and_load_through_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("net.json");
    let net = split_net(6);
    net.save(&path).unwrap();
    let copy = Network::<f32>::load(&path).unwrap();
    let x = inputs(10);
    assert_eq!(copy.predict(&x).unwrap(), net.predict(&x).unwrap());
    let missing = dir.path().join("missing.json");
    match Network::<f32>::load(&missing) {
        Err(NnError::Io { path, .. }) => assert!(path.ends_with("missing.json")),
        other => panic!("{other:?}"),
    }
}

#[test]
fn corrupt_files_are_rejected() {
    let net = split_net(7);
    let value: serde_json::Value = serde_json::from_str(&net.to_json().unwrap()).unwrap();

    let mut short = value.clone();
    short["params"].as_array_mut().unwrap().pop();
    let err = Network::<f32>::from_json(&short.to_string()).unwrap_err();
    assert!(err.to_string().contains("parameters"), "{err}");

    // NaN is written by serde_json as null, which is not a number.
    let mut null = value.clone();
    null["params"][0] = serde_json::Value::Null;
    assert!(Network::<f32>::from_json(&null.to_string()).is_err());

    let mut bad_arch = value;
    bad_arch["architecture"]["heads"] = serde_json::json!([]);
    let err = Network::<f32>::from_json(&bad_arch.to_string()).unwrap_err();
    assert!(err.to_string().contains("head"), "{err}");

    assert!(matches!(
        Network::<f32>::from_json("{"),
        Err(NnError::Json(_))
    ));
}

#[test]
fn the_file_format_is_documented_json() {
    let arch = Architecture::mlp(1, &[1], Activation::Relu, 1);
    let net = Network::from_params(arch, vec![0.5f32, 0.0, -1.0, 0.25]).unwrap();
    let expected = r#"{"architecture":{"inputs":1,"trunk":[],"heads":[[{"units":1,"activation":"relu","dropout":0.0},{"units":1,"activation":"identity","dropout":0.0}]]},"params":[0.5,0.0,-1.0,0.25]}"#;
    assert_eq!(net.to_json().unwrap(), expected);
}
