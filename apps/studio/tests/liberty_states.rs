//! The studio (its device, session and recorder threads, no window) on a
//! simulated Liberty served on a pseudo-terminal, in each state a lab finds a
//! unit in: self-testing for 6 s after power-on, left streaming binary by
//! another program, left streaming ASCII with echo on, started from a saved
//! configuration in centimetres at 120 Hz. Each must come up with the lab's
//! settings read back, stream whole frames, and write them into session.json's
//! `device_settings` when the setup is accepted; the unit's distortion level
//! shows live.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use phalanx_core::capture::{DeviceSettings, FilterSetting, HemisphereSetting};
use phalanx_liberty::driver::Link;
use phalanx_liberty::protocol::{Format, Rate, Units};
use phalanx_liberty::settings::{Hemisphere, Settings};
use phalanx_liberty::sim::{self, LeftState, SavedStart, SimConfig};
use phalanx_liberty::source::{self, FnSource};
use phalanx_liberty::transport::Transport;
use phalanx_session::protocol::Step;
use phalanx_studio::device::DeviceChoice;
use phalanx_studio::session::Command;
use phalanx_studio::{Studio, StudioConfig};
use phalanx_synth::{self as synth, LiveSubject, Subject};
use std::time::{Duration, Instant};

fn wait(studio: &Studio, what: &str, limit: Duration, done: impl Fn(&Studio) -> bool) {
    let start = Instant::now();
    while !done(studio) {
        assert!(start.elapsed() < limit, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Brings the studio up on a unit in `state`, accepts the setup, and returns
/// what session.json recorded and the worst distortion level shown.
fn bring_up(state: SimConfig, settings: Settings) -> (DeviceSettings, Option<(u8, u8)>) {
    let mut hand = LiveSubject::new(
        Subject::from_id("A", 2),
        synth::SimConfig {
            seed: 2,
            ..synth::SimConfig::default()
        },
    );
    let live = source::shared(FnSource::new(move |_| Some(hand.next_frame())));
    let (_unit, device_end) = sim::serve_on_pty(state, live).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let config = StudioConfig {
        device: DeviceChoice::Port {
            path: device_end.name(),
            link: Link::Usb,
            baud: 115_200,
            settings,
        },
        dir: dir.path().to_owned(),
        subject: "A".into(),
    };
    let mut studio = Studio::start(&config).expect("the studio brings the unit up");
    wait(
        &studio,
        "five receivers seen",
        Duration::from_secs(10),
        |s| {
            s.live()
                .frame
                .as_ref()
                .is_some_and(|f| f.samples.len() == 5)
        },
    );
    wait(
        &studio,
        "the device's figures",
        Duration::from_secs(5),
        |s| !s.live().device.distortion.is_empty(),
    );
    let distortion = studio.live().device.worst_distortion();
    studio.command(Command::Next);
    wait(&studio, "the pivot step", Duration::from_secs(10), |s| {
        s.live().protocol.current() == Step::StylusPivot
    });
    studio.shutdown();
    let meta = phalanx_session::read_session_meta(&dir.path().join("session.json")).unwrap();
    drop(device_end);
    (*meta.device_settings.expect("device_settings"), distortion)
}

fn check(s: &DeviceSettings, rate_hz: f64) {
    assert_eq!(s.link, "pty");
    assert_eq!(s.units.as_deref(), Some("cm"));
    assert_eq!(s.rate_hz, Some(rate_hz));
    assert_eq!(s.output_list, Some(vec![9, 8, 2, 4, 11]));
    assert!(s.whoami.as_deref().is_some_and(|w| w.contains("LIBERTY")));
}

#[test]
fn the_studio_brings_up_a_unit_in_every_state_a_lab_finds_one_in() {
    let states = [
        (
            "self-testing 6 s",
            SimConfig::new(1..=5).with_boot(Duration::from_secs(6)),
        ),
        (
            "left streaming binary",
            SimConfig::new(1..=5).left(LeftState {
                format: Some(Format::Binary),
                streaming: true,
                echo: false,
            }),
        ),
        (
            "left streaming ASCII, echo on",
            SimConfig::new(1..=5).left(LeftState {
                format: Some(Format::Ascii),
                streaming: true,
                echo: true,
            }),
        ),
        (
            "saved configuration, cm at 120 Hz",
            SimConfig::new(1..=5).with_saved(SavedStart::new(Units::Centimetres, Rate::Hz120)),
        ),
    ];
    // In parallel: the self-test alone takes 6 s.
    std::thread::scope(|scope| {
        let runs: Vec<_> = states
            .into_iter()
            .map(|(name, state)| scope.spawn(move || (name, bring_up(state, Settings::default()))))
            .collect();
        for run in runs {
            let (name, (settings, distortion)) = run.join().unwrap();
            eprintln!("{name}: {settings:?}");
            check(&settings, 240.0);
            assert_eq!(
                settings.hemisphere,
                Some(HemisphereSetting::Zenith([1.0, 0.0, 0.0])),
                "{name}"
            );
            assert_eq!(distortion.map(|(_, level)| level), Some(0), "{name}");
        }
    });
}

#[test]
fn the_setup_choices_are_applied_and_the_distortion_level_shows() {
    let mut state = SimConfig::new(1..=5).with_saved(SavedStart::new(Units::Inches, Rate::Hz240));
    state.distortion = 1;
    let settings = Settings {
        rate: Rate::Hz120,
        hemisphere: Hemisphere::Tracking,
        filters: false,
        usb_buffering: false,
        distortion: true,
    };
    let (s, distortion) = bring_up(state, settings);
    check(&s, 120.0);
    assert_eq!(s.hemisphere, Some(HemisphereSetting::Tracking));
    assert_eq!(s.position_filter, Some(FilterSetting::Off));
    assert_eq!(s.attitude_filter, Some(FilterSetting::Off));
    assert_eq!(s.usb_buffering, Some(false));
    assert_eq!(distortion, Some((1, 1)), "station 1 at level 1 (minor)");
}
