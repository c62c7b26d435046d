//! The weights file on arbitrary bytes: parsing never panics, and a file that parses is
//! re-emitted from its view into bytes that parse to the same model.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(weights) = floor_gcn::Weights::parse(data) else {
        return;
    };
    let mut tensors = vec![0.0; weights.tensors().len()];
    weights.tensors().copy_to(&mut tensors);
    let again = floor_gcn::WeightsRepr::new(*weights.config(), &tensors)
        .to_vec()
        .unwrap();
    let reparsed = floor_gcn::Weights::parse(&again).unwrap();
    assert_eq!(reparsed.config(), weights.config());
    assert!(reparsed.tensors().iter().eq(weights.tensors().iter()));
});
