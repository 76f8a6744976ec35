//! Property tests: every type, library and test-only, survives encode then decode bit-exactly.

mod common;

use cheetah_lcm::wire::{Sample, SampleRng};
use cheetah_lcm::LcmMessage;
use proptest::prelude::*;

static CASES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

fn roundtrip<T: LcmMessage>(seed: u64) -> Result<(), TestCaseError> {
    CASES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let m = T::sample(&mut SampleRng::new(seed));
    let b = m
        .encode_to_vec()
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert_eq!(b.len(), m.encoded_len());
    prop_assert_eq!(&b[..8], &T::FINGERPRINT.to_be_bytes()[..]);
    let d = T::decode(&b).map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert_eq!(&d, &m);
    prop_assert_eq!(d.encode_to_vec().unwrap(), b.clone());
    // Into a larger caller buffer, and decode_prefix with trailing bytes.
    let mut big = vec![0xAAu8; b.len() + 9];
    prop_assert_eq!(m.encode(&mut big).unwrap(), b.len());
    let (p, used) = T::decode_prefix(&big).map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert_eq!(used, b.len());
    prop_assert_eq!(p, m);
    Ok(())
}

macro_rules! roundtrip_test {
    ($t:ty) => {
        proptest!(|(seed in any::<u64>())| roundtrip::<$t>(seed)?);
    };
}

#[test]
fn every_type_round_trips() {
    let mut types = 0;
    macro_rules! count {
        ($t:ty) => {
            types += 1;
        };
    }
    for_each_type_with_tests!(count);
    for_each_type_with_tests!(roundtrip_test);
    // proptest's default of 256 cases per type really ran.
    assert!(CASES.load(std::sync::atomic::Ordering::Relaxed) >= 256 * types);
}

#[test]
fn samples_vary_and_fill_variable_arrays() {
    use common::test_types::NestedT;
    let mut lens = std::collections::BTreeSet::new();
    for seed in 0..200 {
        let n = NestedT::sample(&mut SampleRng::new(seed));
        assert_eq!(n.readings.len(), n.n as usize);
        lens.insert(n.readings.len());
    }
    assert!(lens.len() >= 4, "{lens:?}");
}
