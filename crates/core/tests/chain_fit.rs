//! The whole-chain fit (`model::chain_fit`, METHODS §6b) against simulated truth.
//!
//! What is asserted, and why:
//! - On exact data (no noise, no artefact, no tracker error) SCoRE over every grasp frame
//!   is exact, its measured uncertainty vanishes, and the fused centre stays on it
//!   whatever the landmark priors say: within 1e-3 mm (the landmark's pull is its
//!   weight, σ_S² / σ_L² with σ_S at its 1e-3 mm floor, times its few-mm error).
//! - With nothing on, the chain fit is the textbook SCoRE + SARA of
//!   `python/numpy_model_build.py` (every grasp frame, the centre where the axis
//!   crosses the sagittal plane): the same centres to rounding.
//! - On the `thesis` preset (the first two subjects of the 40-session study, both
//!   hands) the default build takes the chain fit where it takes plain SCoRE, and its
//!   mean centre error is at least 25 % below textbook SCoRE's (the target of METHODS
//!   §6b; the 40-session study measures 29 %, the four sessions here 29 %), its model
//!   consistent: each joint's centre in both receivers is the world centre.
//! - With every simulated joint 2 / 1.5 / 1.2 mm shallower under its landmark than the
//!   priors say (one prior SD), or 3 / 2 / 1.5 mm deeper, no joint of the default build
//!   is worse than textbook SCoRE by more than 0.3 mm (issue 21's requirement, the
//!   shrink's purpose; the 40-session study's worst is +0.26 mm), and the mean stays at
//!   least 25 % below textbook (the study: 28-32 %). Subjects 1000-1009 include the
//!   session whose dorsal side the landmarks alone got wrong (+6.4 mm at the MP).

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use phalanx_core::joint::{sara_axis, score};
use phalanx_core::math::Point3;
use phalanx_core::model::{
    BuildOptions, CentreMethod, ChainOptions, build_model_report, chain_fit,
};
use phalanx_core::pose::Pose;
use phalanx_core::sample::{Hand, Segment};
use phalanx_synth::study::{StudyOptions, study_session, study_session_with};
use phalanx_synth::{SimConfig, Subject, simulate_session};

fn plain() -> BuildOptions {
    BuildOptions {
        artefact_drift: false,
        mp_reference_axis: false,
        choose_centres_from_data: false,
        choose_mp_axis_from_data: false,
        ..BuildOptions::default()
    }
}

#[test]
fn exact_data_stay_exact_and_nothing_on_is_the_textbook_score() {
    let s = simulate_session(
        &Subject::preset("B").unwrap(),
        &SimConfig {
            rate_hz: 60.0,
            ..SimConfig::noiseless()
        },
    );
    let (model, q) = build_model_report(&s.capture, &plain()).unwrap();
    let t = &s.truth.reference;
    let truth = [t.mp, t.pip, t.dip];
    for options in [
        ChainOptions::none(),
        ChainOptions::default(),
        ChainOptions::all(),
    ] {
        let fit = chain_fit(&s.capture, &model, &q, &options).unwrap();
        assert!(fit.consistent(), "{fit:?}");
        if options.shrink {
            // The priors are off by the depth's deviation from the population's (at most
            // 1.5 / 1 / 0.75 mm, under 1 SD): forgiven, SCoRE's centre kept exactly.
            for j in &fit.joints {
                assert_eq!(j.shrink, Some(0.0), "{options:?}: {j:?}");
            }
        }
        for (c, t) in fit.centres().iter().zip(&truth) {
            assert!((c - t).norm() < 1e-3, "{options:?}: {}", (c - t).norm());
        }
    }
    // The textbook solve by hand: every grasp frame, the SARA line across the plane.
    let map = &s.capture.meta.stations;
    let r = &model.reference_receivers;
    let plane = &q.sagittal_plane;
    let fit = chain_fit(&s.capture, &model, &q, &ChainOptions::none()).unwrap();
    for (k, (p, c, reference)) in [
        (Segment::Dorsum, Segment::Proximal, r.dorsum),
        (Segment::Proximal, Segment::Middle, r.proximal),
        (Segment::Middle, Segment::Distal, r.middle),
    ]
    .into_iter()
    .enumerate()
    {
        let (sp, sc) = (map.station(p).unwrap(), map.station(c).unwrap());
        let pairs: Vec<(Pose, Pose)> = s
            .capture
            .grasp
            .iter()
            .filter_map(|f| Some((*f.pose(sp)?, *f.pose(sc)?)))
            .collect();
        let f = score("joint", &pairs, true).unwrap();
        let a = reference.rotation * sara_axis(&f).dir_in_parent;
        let p0: Point3 = reference.transform_point(&f.centre_in_parent);
        let x = p0 + a * ((plane.point - p0).dot(&plane.normal) / a.dot(&plane.normal));
        assert!((fit.centres()[k] - x).norm() < 1e-9, "{k}");
    }
}

#[test]
fn on_thesis_data_the_default_takes_the_chain_fit_and_beats_textbook_score() {
    let options = StudyOptions::default();
    let (mut chain, mut textbook) = (0.0, 0.0);
    for k in 0..2 {
        for hand in [Hand::Right, Hand::Left] {
            let (s, _) = study_session(&options, k, hand);
            let t = &s.truth.reference;
            let truth = [t.mp, t.pip, t.dip];
            let (pm, pq) = build_model_report(&s.capture, &plain()).unwrap();
            let none = chain_fit(&s.capture, &pm, &pq, &ChainOptions::none()).unwrap();
            let (model, q) = build_model_report(&s.capture, &BuildOptions::default()).unwrap();
            let sel = q.selection.as_ref().unwrap();
            for c in [sel.centre.mp, sel.centre.pip, sel.centre.dip] {
                assert_eq!(c, CentreMethod::Chain, "{:?}", sel.reasons);
            }
            let r = &model.reference_receivers;
            let m = &model.reference;
            for (j, centre, parent, child) in [
                (&model.joints.mp, m.mp, r.dorsum, r.proximal),
                (&model.joints.pip, m.pip, r.proximal, r.middle),
                (&model.joints.dip, m.dip, r.middle, r.distal),
            ] {
                assert!((parent.transform_point(&j.centre_in_parent_mm) - centre).norm() < 1e-9);
                assert!((child.transform_point(&j.centre_in_child_mm) - centre).norm() < 1e-9);
            }
            assert!((model.lengths_mm.middle - (m.pip - m.dip).norm()).abs() < 1e-9);
            for (k, t) in truth.iter().enumerate() {
                chain += ([m.mp, m.pip, m.dip][k] - t).norm();
                textbook += (none.centres()[k] - t).norm();
            }
        }
    }
    assert!(
        chain < 0.75 * textbook,
        "chain {chain:.2}, textbook {textbook:.2}"
    );
}

/// Textbook SCoRE's and the default build's centre errors at the three joints of a
/// `thesis` session whose landmark depths are `shift` mm more than drawn.
fn errors_with_shifted_depths(k: usize, hand: Hand, shift: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let (s, _) = study_session_with(&StudyOptions::default(), k, hand, |subject| {
        for (d, s) in subject.landmark_depth_mm.iter_mut().zip(shift) {
            *d += s;
        }
    });
    let t = &s.truth.reference;
    let truth = [t.mp, t.pip, t.dip];
    let (pm, pq) = build_model_report(&s.capture, &plain()).unwrap();
    let textbook = chain_fit(&s.capture, &pm, &pq, &ChainOptions::none())
        .unwrap()
        .centres();
    let (model, _) = build_model_report(&s.capture, &BuildOptions::default()).unwrap();
    let m = &model.reference;
    let default = [m.mp, m.pip, m.dip];
    (
        std::array::from_fn(|j| (textbook[j] - truth[j]).norm()),
        std::array::from_fn(|j| (default[j] - truth[j]).norm()),
    )
}

#[test]
fn a_prior_one_sd_off_costs_no_joint_more_than_0_3_mm() {
    for (shift, subjects) in [([-2.0, -1.5, -1.2], 10), ([3.0, 2.0, 1.5], 5)] {
        let (mut chain, mut textbook) = (0.0, 0.0);
        for k in 0..subjects {
            for hand in [Hand::Right, Hand::Left] {
                let (tb, de) = errors_with_shifted_depths(k, hand, shift);
                for j in 0..3 {
                    assert!(
                        de[j] <= tb[j] + 0.3,
                        "{shift:?} subject {k} {hand} joint {j}: {:.2} against textbook {:.2}",
                        de[j],
                        tb[j]
                    );
                }
                chain += de.iter().sum::<f64>();
                textbook += tb.iter().sum::<f64>();
            }
        }
        assert!(
            chain < 0.75 * textbook,
            "{shift:?}: chain {chain:.2}, textbook {textbook:.2}"
        );
    }
}

/// A landmark digitised at the wrong crease (the PIP's 20 mm distal, on the middle
/// phalanx): the priors disagree with SCoRE as a whole (the χ² gate), but agree without
/// that joint's, so the build leaves that one prior out, keeps the PIP's textbook SCoRE
/// centre, and still fuses the MP and DIP with theirs (`ChainFusedLeftOut`): no joint
/// worse than textbook SCoRE by more than 0.3 mm, and the two others no worse than with
/// the landmark where it belongs by more than its correlation's share (the depths are
/// tied: 0.5 mm).
#[test]
fn a_landmark_at_the_wrong_crease_is_left_out_and_the_others_still_fuse() {
    use phalanx_core::model::SelectionReason;
    use phalanx_core::sample::Joint;
    let options = StudyOptions::default();
    let mut left_out = 0;
    for k in 0..2 {
        for hand in [Hand::Right, Hand::Left] {
            let (mut s, _) = study_session(&options, k, hand);
            let t = &s.truth.reference;
            let truth = [t.mp, t.pip, t.dip];
            let (right, _) = build_model_report(&s.capture, &BuildOptions::default()).unwrap();
            let along = (t.dip - t.pip).normalize() * 20.0;
            let stylus = s.capture.meta.stations.station(Segment::Stylus).unwrap();
            for l in s.capture.landmarks.iter_mut().filter(|l| l.label == "pip") {
                for f in &mut l.frames {
                    for x in f.samples.iter_mut().filter(|x| x.station == stylus) {
                        x.pose.translation += along;
                    }
                }
            }
            let (pm, pq) = build_model_report(&s.capture, &plain()).unwrap();
            let textbook = chain_fit(&s.capture, &pm, &pq, &ChainOptions::none())
                .unwrap()
                .centres();
            let (model, q) = build_model_report(&s.capture, &BuildOptions::default()).unwrap();
            let reasons = &q.selection.as_ref().unwrap().reasons;
            let chosen = reasons.iter().find_map(|r| match r.made() {
                Some(SelectionReason::ChainFusedLeftOut { joint, .. }) => Some(*joint),
                _ => None,
            });
            assert_eq!(chosen, Some(Joint::Pip), "{k} {hand}: {reasons:?}");
            left_out += 1;
            let m = &model.reference;
            let r = &right.reference;
            let (default, right) = ([m.mp, m.pip, m.dip], [r.mp, r.pip, r.dip]);
            assert!(
                (default[1] - textbook[1]).norm() < 1e-9,
                "the PIP is textbook's"
            );
            for j in 0..3 {
                let (e, tb) = (
                    (default[j] - truth[j]).norm(),
                    (textbook[j] - truth[j]).norm(),
                );
                assert!(
                    e <= tb + 0.3,
                    "{k} {hand} joint {j}: {e:.2} against textbook {tb:.2}"
                );
            }
            for j in [0, 2] {
                let (e, ok) = ((default[j] - truth[j]).norm(), (right[j] - truth[j]).norm());
                assert!(
                    e <= ok + 0.5,
                    "{k} {hand} joint {j}: {e:.2}, with the landmark right {ok:.2}"
                );
            }
        }
    }
    assert_eq!(left_out, 4);
}
