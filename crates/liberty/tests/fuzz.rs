//! The short version of the structure-aware fuzzing CI runs; the long one is
//! `cargo run --release -p phalanx-liberty --example fuzz -- --inputs 10000000`.
#![allow(clippy::unwrap_used)]

#[test]
fn damaged_streams_never_panic_and_no_corrupt_sample_is_accepted() {
    let inputs = std::env::var("FUZZ_INPUTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20_000);
    let r = phalanx_liberty::fuzz::run(7, inputs);
    eprintln!("{r:?}");
    assert!(r.inputs >= inputs);
    assert_eq!(r.panics, 0);
    assert_eq!(r.decoder_faults, 0);
    assert_eq!(r.corrupt_accepted, 0);
    // Undamaged streams arrive whole; the damage is real: samples are lost to it.
    assert!(r.clean_sent > 0);
    assert_eq!(r.clean_delivered, r.clean_sent);
    assert!(r.samples_accepted < r.samples_sent);
}
