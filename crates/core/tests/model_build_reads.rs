//! `model::BUILD_READS` says which receivers a model build reads in each recording; a
//! reader that leaves the others out (`phalanx_session::read_capture_steps`) must get
//! the same model, bit for bit, with every option that changes what the build computes.

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use phalanx_core::capture::{Capture, Receivers};
use phalanx_core::model::{
    AxesKind, AxisMethod, BUILD_READS, BuildOptions, ModelError, build_model_report,
};
use phalanx_core::sample::{Hand, Segment, StationMap};
use phalanx_synth::{Realism, SimConfig, Subject, simulate_session};

use phalanx_testkit::{build_reads as what_the_build_reads, only_segments as only};

/// The model file and the whole report, as text: equal text is an equal build.
fn built(capture: &Capture, options: &BuildOptions) -> Result<(String, String), String> {
    build_model_report(capture, options)
        .map(|(model, quality)| (model.to_json().unwrap(), format!("{quality:?}")))
        .map_err(|e: ModelError| e.to_string())
}

#[test]
fn the_model_is_the_same_from_the_receivers_the_build_reads() {
    let options = [
        BuildOptions::default(),
        BuildOptions {
            axis_method: AxisMethod::Thesis,
            axes: AxesKind::Orthogonal,
            ..BuildOptions::default()
        },
        BuildOptions {
            artefact_drift: false,
            mp_reference_axis: false,
            stylus_correction: true,
            ..BuildOptions::default()
        },
    ];
    let mut cases = 0;
    for (k, realism) in [Realism::Basic, Realism::Thesis].into_iter().enumerate() {
        for hand in [Hand::Right, Hand::Left] {
            let config = realism.config(SimConfig {
                seed: 11 + k as u64,
                hand,
                rate_hz: 60.0,
                two_receiver_s: 1.0,
                ..SimConfig::default()
            });
            let full = simulate_session(&realism.subject("B", 0), &config).capture;
            let read = what_the_build_reads(&full);
            // The projection takes something away: the stylus from the grasp, the finger
            // from the pivot.
            assert!(read.grasp[0].samples.len() < full.grasp[0].samples.len());
            assert_eq!(read.stylus_pivot[0].samples.len(), 1);
            for o in &options {
                assert_eq!(built(&read, o), built(&full, o), "{realism:?} {hand}");
                cases += 1;
            }
            // The control: leaving out a receiver the build does read changes the model.
            let map = &full.meta.stations;
            let mut less = read.clone();
            less.stylus_pivot = only(&full.stylus_pivot, map, &[Segment::Stylus, Segment::Dorsum]);
            assert_eq!(built(&less, &options[0]), built(&full, &options[0]));
            let Receivers::Only(finger) = BUILD_READS.reference else {
                panic!("the build reads the finger receivers of the reference");
            };
            less.reference = only(&full.reference, map, &finger[..3]);
            assert_ne!(built(&less, &options[0]), built(&full, &options[0]));
        }
    }
    // A random subject on other station numbers.
    let config = SimConfig {
        seed: 5,
        rate_hz: 60.0,
        ..SimConfig::default()
    };
    let mut full = simulate_session(&Subject::random(5), &config).capture;
    let renumber = |s: u8| [0, 12, 3, 9, 1, 16][usize::from(s)];
    for frames in [&mut full.stylus_pivot, &mut full.reference, &mut full.grasp] {
        for f in frames.iter_mut() {
            for s in &mut f.samples {
                s.station = renumber(s.station);
            }
            f.samples.sort_by_key(|s| s.station);
        }
    }
    for l in &mut full.landmarks {
        for f in &mut l.frames {
            for s in &mut f.samples {
                s.station = renumber(s.station);
            }
            f.samples.sort_by_key(|s| s.station);
        }
    }
    full.meta.stations = StationMap::new(
        [
            Segment::Dorsum,
            Segment::Proximal,
            Segment::Middle,
            Segment::Distal,
            Segment::Stylus,
        ]
        .map(|seg| {
            (
                seg,
                u32::from(renumber(config.stations.station(seg).unwrap())),
            )
        }),
    )
    .unwrap();
    let read = what_the_build_reads(&full);
    assert_eq!(
        built(&read, &BuildOptions::default()),
        built(&full, &BuildOptions::default())
    );
    assert!(built(&full, &BuildOptions::default()).is_ok());
    assert_eq!(cases, 12);
}
