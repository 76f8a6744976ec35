//! Fuzz-style robustness: every decoder gets at least 10^5 random, truncated and mutated byte
//! strings and must return (never panic); accepted inputs must be exactly one message long.

mod common;

use cheetah_lcm::wire::SampleRng;
use cheetah_lcm::LcmMessage;

const PER_DECODER: usize = 100_000;

fn check<T: LcmMessage>(input: &[u8]) -> bool {
    match T::decode(input) {
        Ok(m) => {
            assert_eq!(m.encoded_len(), input.len(), "{}", T::LCM_TYPE_NAME);
            true
        }
        Err(_) => false,
    }
}

fn fuzz<T: LcmMessage>() -> (usize, usize) {
    let mut rng = SampleRng::new(T::FINGERPRINT);
    let samples: Vec<Vec<u8>> = (0..16)
        .map(|_| T::sample(&mut rng).encode_to_vec().unwrap())
        .collect();
    let max_len = samples.iter().map(Vec::len).max().unwrap_or(8) * 2;
    let (mut fed, mut accepted) = (0usize, 0usize);
    // Every truncation of every sample.
    for s in &samples {
        for n in 0..s.len() {
            assert!(!check::<T>(&s[..n]) || n == s.len());
            fed += 1;
        }
        assert!(check::<T>(s));
        fed += 1;
        accepted += 1;
    }
    let mut buf = Vec::with_capacity(max_len);
    while fed < PER_DECODER {
        buf.clear();
        match rng.below(3) {
            // Pure noise, sometimes behind the right fingerprint.
            0 | 1 => {
                let len = rng.below(max_len as u64 + 1) as usize;
                buf.extend((0..len).map(|_| rng.next_u64() as u8));
                if rng.below(2) == 0 && buf.len() >= 8 {
                    buf[..8].copy_from_slice(&T::FINGERPRINT.to_be_bytes());
                }
            }
            // A valid message with a few bytes changed (often a length field), maybe cut.
            _ => {
                let s = &samples[rng.below(samples.len() as u64) as usize];
                buf.extend_from_slice(s);
                for _ in 0..=rng.below(4) {
                    if buf.len() > 8 {
                        let i = 8 + rng.below(buf.len() as u64 - 8) as usize;
                        buf[i] = match rng.below(4) {
                            0 => 0xff,
                            1 => 0x80,
                            2 => 0,
                            _ => rng.next_u64() as u8,
                        };
                    }
                }
                if rng.below(3) == 0 {
                    let cut = rng.below(buf.len() as u64 + 1) as usize;
                    buf.truncate(cut);
                }
            }
        }
        if check::<T>(&buf) {
            accepted += 1;
        }
        fed += 1;
    }
    (fed, accepted)
}

macro_rules! fuzz_one {
    ($t:ty) => {{
        let (fed, accepted) = fuzz::<$t>();
        assert!(fed >= PER_DECODER);
        eprintln!("{}: {fed} inputs, {accepted} accepted", stringify!($t));
    }};
}

#[test]
fn decoders_survive_random_and_truncated_input() {
    for_each_type_with_tests!(fuzz_one);
}
