//! `build_model` on a hand-made hinge-chain session with known answers,
//! independent of the simulator: exact data must give exact centres, axes and lengths.

// Test code: a failed unwrap is a failed test; the casts are of small frame counts.
#![allow(
    clippy::unwrap_used,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss
)]

use phalanx_core::capture::{Capture, LandmarkRecording, SessionMeta};
use phalanx_core::kinematics::fk::{fk_frame, model_fingertip};
use phalanx_core::math::{Point3, Rotation3, Vector3};
use phalanx_core::model::{AxesKind, AxisMethod, BuildOptions, ModelError, build_model};
use phalanx_core::pose::Pose;
use phalanx_core::sample::{Frame, Hand, StationMap};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

struct Chain {
    mp: Point3,
    pip: Point3,
    dip: Point3,
    tip: Point3,
    a_mp: Vector3,
    a_pip: Vector3,
    a_dip: Vector3,
    /// Receiver poses (dorsum, proximal, middle, distal) at the reference posture.
    receivers: [Pose; 4],
}

fn chain(tilt_deg: f64) -> Chain {
    let tilt = |deg: f64| {
        Rotation3::from_axis_angle(&Vector3::x_axis(), deg.to_radians())
            * Rotation3::from_axis_angle(&Vector3::z_axis(), (0.5 * deg).to_radians())
            * Vector3::y()
    };
    let mp = Point3::new(120.0, 10.0, 20.0);
    let pip = mp + Vector3::new(41.0, 0.0, -1.5);
    let dip = pip + Vector3::new(25.0, 0.0, -1.0);
    let tip = dip + Vector3::new(21.0, 0.0, 3.0);
    let r = |x: f64, y: f64, z: f64| Rotation3::new(Vector3::new(x, y, z));
    Chain {
        mp,
        pip,
        dip,
        tip,
        a_mp: tilt(0.3 * tilt_deg),
        a_pip: tilt(tilt_deg),
        a_dip: tilt(-0.8 * tilt_deg),
        receivers: [
            Pose::new(
                r(0.1, -0.05, 0.3),
                mp.coords + Vector3::new(-40.0, 2.0, 12.0),
            ),
            Pose::new(r(-0.2, 0.1, 0.0), mp.coords + Vector3::new(20.0, -1.0, 9.0)),
            Pose::new(
                r(0.05, 0.2, -0.4),
                pip.coords + Vector3::new(12.0, 1.0, 8.0),
            ),
            Pose::new(r(0.3, 0.0, 0.1), dip.coords + Vector3::new(10.0, 0.0, 7.0)),
        ],
    }
}

fn about(c: &Point3, a: &Vector3, theta: f64) -> Pose {
    let r = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(*a), theta);
    Pose::new(r, c.coords - r * c.coords)
}

/// Segment transforms (world, from the reference posture) for joint angles.
fn segments(ch: &Chain, hand: &Pose, angles: [f64; 3]) -> [Pose; 4] {
    let d = *hand;
    let p = d * about(&ch.mp, &ch.a_mp, angles[0]);
    let m = p * about(&ch.pip, &ch.a_pip, angles[1]);
    let t = m * about(&ch.dip, &ch.a_dip, angles[2]);
    [d, p, m, t]
}

struct Noise {
    rng: ChaCha8Rng,
    mm: f64,
    rad: f64,
}

impl Noise {
    fn pose(&mut self, p: Pose) -> Pose {
        let n = Normal::new(0.0, 1.0).unwrap();
        let mut v = || {
            Vector3::new(
                n.sample(&mut self.rng),
                n.sample(&mut self.rng),
                n.sample(&mut self.rng),
            )
        };
        let dt = v() * self.mm;
        let dr = Rotation3::new(v() * self.rad);
        Pose::new(dr * p.rotation, p.translation + dt)
    }
}

fn frame(i: u64, rate: f64, poses: &[(u8, Pose)], noise: &mut Noise) -> Frame {
    let mut f = Frame::new(i, i as f64 / rate);
    for &(s, p) in poses {
        f.insert(s, noise.pose(p), None);
    }
    f
}

fn session(ch: &Chain, hand: Hand, cycles: usize, noise_mm: f64, noise_deg: f64) -> Capture {
    let rate = 120.0;
    let mut noise = Noise {
        rng: ChaCha8Rng::seed_from_u64(7),
        mm: noise_mm,
        rad: noise_deg.to_radians(),
    };
    let q = Vector3::new(1.5, -0.5, -140.0);
    let stylus_at = |point: &Point3, r: Rotation3| Pose::new(r, point.coords - r * q);
    let rec = |segs: &[Pose; 4]| -> Vec<(u8, Pose)> {
        (0..4)
            .map(|k| (k as u8 + 1, segs[k] * ch.receivers[k]))
            .collect()
    };
    let rest = segments(ch, &Pose::identity(), [0.0; 3]);
    // Stylus pivot: the hand at rest, the stylus swinging about a point on the table.
    let pivot = Point3::new(300.0, -80.0, 0.0);
    let stylus_pivot: Vec<Frame> = (0..600u64)
        .map(|i| {
            let s = i as f64 / 600.0 * std::f64::consts::TAU * 3.0;
            let r = Rotation3::new(Vector3::new(0.6 * s.cos(), 0.6 * s.sin(), 0.3 * s));
            let mut poses = rec(&rest);
            poses.push((5, stylus_at(&pivot, r)));
            frame(i, rate, &poses, &mut noise)
        })
        .collect();
    let reference: Vec<Frame> = (0..120u64)
        .map(|i| frame(i, rate, &rec(&rest), &mut noise))
        .collect();
    let dorsal = Vector3::new(0.0, 0.0, 8.0);
    let labels = [
        ("tip", ch.tip),
        ("dip", ch.dip + dorsal * 0.7),
        ("pip", ch.pip + dorsal * 0.85),
        ("mp", ch.mp + dorsal),
    ];
    let mut counter = 0u64;
    let landmarks = labels
        .iter()
        .map(|(label, point)| {
            let frames = (0..60)
                .map(|k| {
                    // The hand sways a little while the stylus rests on the landmark.
                    let sway = Pose::new(
                        Rotation3::new(Vector3::new(0.0, 0.0, 0.002 * f64::from(k))),
                        Vector3::new(0.01 * f64::from(k), 0.0, 0.0),
                    );
                    let segs = segments(ch, &sway, [0.0; 3]);
                    let mut poses = rec(&segs);
                    let r = Rotation3::new(Vector3::new(0.4, -0.2, 0.1));
                    poses.push((5, sway * stylus_at(point, r)));
                    counter += 1;
                    frame(counter, rate, &poses, &mut noise)
                })
                .collect();
            LandmarkRecording {
                label: (*label).to_owned(),
                frames,
            }
        })
        .collect();
    let period = 2.0;
    let total = 1.0 + period * cycles as f64;
    let n = (total * rate) as u64;
    let grasp = (0..n)
        .map(|i| {
            let t = i as f64 / rate - 0.5;
            let phase = if t < 0.0 || t > period * cycles as f64 {
                0.0
            } else {
                0.5 * (1.0 - (std::f64::consts::TAU * t / period).cos())
            };
            let hand_pose = Pose::new(
                Rotation3::new(Vector3::new(
                    0.05 * (0.7 * t).sin(),
                    0.03 * (0.5 * t).cos(),
                    0.02 * t,
                )),
                Vector3::new(3.0 * (0.3 * t).sin(), 2.0 * t.cos(), 1.0),
            );
            let angles = [
                phase * 60f64.to_radians(),
                phase * 85f64.to_radians() - 5f64.to_radians() * (1.0 - phase),
                phase * 55f64.to_radians(),
            ];
            frame(i, rate, &rec(&segments(ch, &hand_pose, angles)), &mut noise)
        })
        .collect();
    Capture {
        meta: SessionMeta {
            subject: "H".into(),
            hand,
            finger: "index".into(),
            rate_hz: rate,
            stations: StationMap::standard(),
            created: "2026-12-13T10:00:00Z".into(),
            device: "handmade".into(),
        },
        stylus_pivot,
        reference,
        landmarks,
        grasp,
        trials: Vec::new(),
    }
}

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
