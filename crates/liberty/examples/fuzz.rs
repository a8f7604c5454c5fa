//! Structure-aware fuzzing of the Liberty decoder and sample pipeline
//! (`phalanx_liberty::fuzz`): real records damaged every way a link does.
//!
//! `cargo run --release -p phalanx-liberty --example fuzz -- --inputs 10000000 [--seed N]`
//!
//! Prints the figures and exits non-zero if anything panicked, a decoder left
//! bytes pending, or a corrupt sample was accepted.
#![allow(clippy::unwrap_used)]

use std::time::Instant;

fn arg(name: &str) -> Option<u64> {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.replace('_', "").parse().ok())
}

fn main() -> std::process::ExitCode {
    let inputs = arg("--inputs").unwrap_or(10_000_000);
    let seed = arg("--seed").unwrap_or(20_261_213);
    let started = Instant::now();
    // In slices, so that a long run shows it is alive.
    let slice = 1_000_000u64.min(inputs.max(1));
    let mut total = phalanx_liberty::fuzz::Report::default();
    let mut k = 0;
    while total.inputs < inputs {
        let r = phalanx_liberty::fuzz::run(seed.wrapping_add(k), slice.min(inputs - total.inputs));
        total.add(&r);
        k += 1;
        eprintln!(
            "{:>10} inputs, {:.1} s: panics {}, corrupt accepted {}",
            total.inputs,
            started.elapsed().as_secs_f64(),
            total.panics,
            total.corrupt_accepted
        );
    }
    let t = &total;
    println!(
        "inputs {}\nbytes {}\npanics {}\ndecoder faults {}\nsamples sent {}\nsamples accepted {}\n\
         intact accepted {}\ncorrupt accepted {}\nundetectable value changes {} \
         (damage no reader can see: a pose within the motion bound, a flag or level into another)\n\
         mixed-stream events {}\nseconds {:.1}",
        t.inputs,
        t.bytes,
        t.panics,
        t.decoder_faults,
        t.samples_sent,
        t.samples_accepted,
        t.intact_accepted,
        t.corrupt_accepted,
        t.undetectable_value_changes,
        t.mixed_events,
        started.elapsed().as_secs_f64()
    );
    if t.panics == 0 && t.decoder_faults == 0 && t.corrupt_accepted == 0 {
        std::process::ExitCode::SUCCESS
    } else {
        std::process::ExitCode::FAILURE
    }
}
