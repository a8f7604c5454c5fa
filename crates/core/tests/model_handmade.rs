//! `build_model` on a hand-made hinge-chain session with known answers,
//! independent of the simulator: exact data must give exact centres, axes and lengths.

// Test code: a failed unwrap is a failed test; the casts are of small frame counts.
#![allow(
    clippy::unwrap_used,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss
)]

mod model_support;

use model_support::{chain, session};
use phalanx_core::kinematics::fk::{fk_frame, model_fingertip};
use phalanx_core::math::Vector3;
use phalanx_core::model::{AxesKind, AxisMethod, BuildOptions, ModelError, build_model};
use phalanx_core::sample::Hand;

#[test]
fn exact_hinge_chain_gives_exact_model() {
    let ch = chain(8.0);
    let capture = session(&ch, Hand::Right, 10, 0.0, 0.0);
    let model = build_model(&capture, &BuildOptions::default()).unwrap();
    let tol = 1e-6;
    assert!(
        (model.reference.mp - ch.mp).norm() < tol,
        "{:?}",
        model.reference.mp - ch.mp
    );
    assert!((model.reference.pip - ch.pip).norm() < tol);
    assert!((model.reference.dip - ch.dip).norm() < tol);
    assert!((model.reference.tip - ch.tip).norm() < tol);
    assert!((model.lengths_mm.proximal - (ch.mp - ch.pip).norm()).abs() < tol);
    for (est, truth) in [
        (model.axes.mp, ch.a_mp),
        (model.axes.pip, ch.a_pip),
        (model.axes.dip, ch.a_dip),
    ] {
        assert!(est.dot(&truth) > 0.0, "sign");
        assert!(est.angle(&truth) < 1e-8, "{est:?} {truth:?}");
    }
    assert!(
        (model.quality_report().unwrap().pivot.tip_in_sensor_mm - Vector3::new(1.5, -0.5, -140.0))
            .norm()
            < 1e-9
    );
    assert_eq!(model.quality_report().unwrap().joints.pip.cycles.len(), 10);
    // Noise-free: the line fit is undefined, so asking for it falls back to SARA.
    let thesis = build_model(
        &capture,
        &BuildOptions {
            axis_method: AxisMethod::Thesis,
            ..BuildOptions::default()
        },
    )
    .unwrap();
    assert_eq!(
        thesis.quality_report().unwrap().joints.dip.axis_method_used,
        AxisMethod::Sara
    );
    assert!(
        thesis
            .quality_report()
            .unwrap()
            .joints
            .dip
            .thesis_axis_error
            .is_some()
    );
    // FK: every joint agrees from both receivers, and the model fingertip is exact.
    for f in capture.grasp.iter().step_by(37) {
        let k = fk_frame(&model, f);
        for d in [k.mp, k.pip, k.dip] {
            assert!(d.disagreement_mm().unwrap() < 1e-6);
        }
        assert!((k.model_tip.unwrap() - k.tip.unwrap()).norm() < 1e-6);
        let (m, d) = (f.pose(3).unwrap(), f.pose(4).unwrap());
        assert!((model_fingertip(&model, m, d).unwrap() - k.tip.unwrap()).norm() < 1e-6);
    }
    // The model file alone reproduces the model.
    let back = phalanx_core::model::FingerModel::from_json(&model.to_json().unwrap()).unwrap();
    // serde_json's default float parsing may differ in the last bit.
    for (a, b) in [
        (back.joints.mp, model.joints.mp),
        (back.joints.pip, model.joints.pip),
        (back.joints.dip, model.joints.dip),
    ] {
        assert!((a.centre_in_parent_mm - b.centre_in_parent_mm).norm() < 1e-12);
        assert!((a.axis_in_child - b.axis_in_child).norm() < 1e-12);
    }
    assert_eq!(back.quality_report().unwrap().joints.pip.cycles.len(), 10);
}

#[test]
fn orthogonal_axes_miss_the_fingertip_of_a_tilted_finger() {
    let ch = chain(10.0);
    let capture = session(&ch, Hand::Left, 10, 0.0, 0.0);
    let ortho = build_model(
        &capture,
        &BuildOptions {
            axes: AxesKind::Orthogonal,
            ..BuildOptions::default()
        },
    )
    .unwrap();
    let user = build_model(&capture, &BuildOptions::default()).unwrap();
    assert!(ortho.axes.pip.dot(&user.axes.pip) > 0.9);
    let f = &capture.grasp[capture.grasp.len() / 2 - 60];
    let (m, d) = (f.pose(3).unwrap(), f.pose(4).unwrap());
    let reference_tip = d.transform_point(&user.tip_in_distal_mm);
    let e_user = (model_fingertip(&user, m, d).unwrap() - reference_tip).norm();
    let e_ortho = (model_fingertip(&ortho, m, d).unwrap() - reference_tip).norm();
    assert!(e_user < 1e-6, "{e_user}");
    assert!(e_ortho > 1.0, "{e_ortho}");
}

#[test]
fn noisy_chain_is_close_and_line_fit_is_defined() {
    let ch = chain(6.0);
    let capture = session(&ch, Hand::Right, 10, 0.05, 0.05);
    for method in [AxisMethod::Sara, AxisMethod::Thesis] {
        let model = build_model(
            &capture,
            &BuildOptions {
                axis_method: method,
                ..BuildOptions::default()
            },
        )
        .unwrap();
        let q = &model.quality_report().unwrap().joints;
        assert_eq!(q.pip.axis_method_used, method);
        assert!((model.reference.pip - ch.pip).norm() < 1.0, "{method:?}");
        assert!((model.reference.dip - ch.dip).norm() < 1.0, "{method:?}");
        assert!(
            model.axes.pip.angle(&ch.a_pip).to_degrees() < 2.0,
            "{method:?}"
        );
    }
}

#[test]
fn degenerate_sessions_say_what_to_redo() {
    let ch = chain(5.0);
    let capture = session(&ch, Hand::Right, 2, 0.0, 0.0);
    let err = build_model(&capture, &BuildOptions::default()).unwrap_err();
    assert!(matches!(err, ModelError::Cycles(_)), "{err}");
    assert!(err.to_string().contains("ten"), "{err}");

    let mut capture = session(&ch, Hand::Right, 10, 0.0, 0.0);
    capture.landmarks.retain(|l| l.label != "pip");
    let err = build_model(&capture, &BuildOptions::default()).unwrap_err();
    assert!(matches!(err, ModelError::MissingLandmark { .. }), "{err}");

    let mut capture = session(&ch, Hand::Right, 10, 0.0, 0.0);
    let still = capture.reference.clone();
    capture.grasp = still.iter().cycle().take(2000).cloned().collect();
    let err = build_model(&capture, &BuildOptions::default()).unwrap_err();
    assert!(err.to_string().contains("grasp.csv"), "{err}");

    let mut capture = session(&ch, Hand::Right, 10, 0.0, 0.0);
    for f in &mut capture.grasp {
        f.samples.retain(|s| s.station != 3);
    }
    let err = build_model(&capture, &BuildOptions::default()).unwrap_err();
    assert!(
        matches!(err, ModelError::StationAbsent { station: 3, .. }),
        "{err}"
    );

    let mut capture = session(&ch, Hand::Right, 10, 0.0, 0.0);
    let first = capture.stylus_pivot[0].clone();
    capture.stylus_pivot = vec![first; 300];
    let err = build_model(&capture, &BuildOptions::default()).unwrap_err();
    assert!(err.to_string().contains("swing"), "{err}");
}

#[test]
fn evaluation_reports_the_thesis_figures() {
    let ch = chain(8.0);
    let capture = session(&ch, Hand::Right, 10, 0.05, 0.05);
    let eval = phalanx_core::metrics::evaluate(&capture, None, &BuildOptions::default()).unwrap();
    assert_eq!(eval.cycles.pip, 10);
    assert_eq!(eval.lengths.per_cycle.len(), 10);
    // The bones are rigid: lengths over the grasp vary only by the noise.
    assert!(eval.lengths.proximal.sd < 0.2, "{:?}", eval.lengths);
    assert!((eval.lengths.proximal.mean - (ch.mp - ch.pip).norm()).abs() < 1.0);
    // Tilted axes: the orthogonal model misses the fingertip by more.
    assert!(
        eval.fingertip_user_mm.mean * 2.0 < eval.fingertip_orthogonal_mm.mean,
        "{} vs {}",
        eval.fingertip_user_mm,
        eval.fingertip_orthogonal_mm
    );
    assert_eq!(eval.methods.len(), 2);
    assert!(eval.methods.iter().all(|m| m.defined));
    let table = eval.to_table();
    assert!(table.contains("Table 4.1"), "{table}");
    assert!(table.contains("user axis model"));
    println!("{table}");
}

/// Advanced calibration (METHODS §2): the segment frame stays fixed to its receiver, so
/// at any frame `R_WS(t) · R_SSeg` has `x` along the bone towards its proximal end and
/// `y` along the flexion axis of the user model where it is orthogonal to the bone.
/// (1e-6 rad: the centres are exact to about 1e-6 mm over a 25-41 mm bone.)
#[test]
fn segment_frames_follow_their_bones() {
    let ch = chain(0.0);
    let capture = session(&ch, Hand::Right, 10, 0.0, 0.0);
    let model = build_model(&capture, &BuildOptions::default()).unwrap();
    for f in capture.grasp.iter().step_by(53) {
        let k = fk_frame(&model, f);
        let (mp, pip, dip) = (
            k.mp.position().unwrap(),
            k.pip.position().unwrap(),
            k.dip.position().unwrap(),
        );
        let frame_x = |station: u8, r: &phalanx_core::math::Rotation3| {
            f.pose(station).unwrap().rotation * r * Vector3::x()
        };
        let x_prox = frame_x(2, &model.segment_in_receiver.proximal);
        let x_mid = frame_x(3, &model.segment_in_receiver.middle);
        assert!(
            x_prox.angle(&(mp - pip)) < 1e-6,
            "{} {}",
            x_prox.angle(&(mp - pip)),
            f.t_s
        );
        assert!(x_mid.angle(&(pip - dip)) < 1e-6);
        // Orthogonal axes: the PIP axis, in the proximal segment, is its frame's y.
        let y_prox =
            f.pose(2).unwrap().rotation * model.segment_in_receiver.proximal * Vector3::y();
        let pip_axis = f.pose(2).unwrap().rotation * model.joints.pip.axis_in_parent;
        assert!(
            y_prox.angle(&pip_axis) < 1e-6,
            "{}",
            y_prox.angle(&pip_axis)
        );
    }
}
