//! The centre panel's scene: the receivers, the stylus, the landmarks and the
//! skeleton of the shared state, and what the camera keeps in view.

use crate::session::Live;
use crate::view3d::solid::palm_of;
use crate::view3d::{DigitDraw, Scene};
use phalanx_core::math::Point3;
use phalanx_core::sample::Segment;
use phalanx_session::protocol::Step;

/// What the camera keeps in view: the hand's receivers and skeleton, and the
/// stylus while it is being used (parked, it would shrink the hand).
pub(super) fn framed_points(scene: &Scene, step: Step) -> Vec<Point3> {
    let mut points: Vec<Point3> = scene.receivers.iter().map(|(p, _, _)| *p).collect();
    for digit in &scene.digits {
        points.extend(digit.joints.iter().flatten());
    }
    points.extend(scene.landmarks.iter().map(|(p, _)| *p));
    if matches!(step, Step::StylusPivot | Step::Landmarks)
        && let Some((receiver, tip)) = &scene.stylus
    {
        points.push(*receiver);
        points.extend(tip);
    }
    points
}

pub(super) fn scene_of(l: &Live) -> Scene {
    let mut scene = Scene::default();
    let Some(frame) = &l.frame else {
        return scene;
    };
    let meta = l.protocol.meta();
    // A hand session's stations by the plan's names (the pass's roles do not
    // name the other digits' nails).
    let hand_name = |st| {
        l.hand
            .as_ref()
            .and_then(|h| h.station_names.iter().find(|(s, _)| *s == st))
            .map(|(_, n)| n.clone())
    };
    let is_stylus = |st| match &l.hand {
        Some(_) => hand_name(st).as_deref() == Some("stylus"),
        None => meta.stations.segment(st) == Some(Segment::Stylus),
    };
    for s in &frame.samples {
        let role = meta.stations.segment(s.station);
        if is_stylus(s.station) {
            continue;
        }
        let m = s.pose.rotation.matrix();
        let axes = [
            m.column(0).into_owned(),
            m.column(1).into_owned(),
            m.column(2).into_owned(),
        ];
        let label = match (&l.hand, hand_name(s.station)) {
            (Some(_), Some(n)) => format!("{} {n}", s.station),
            (Some(_), None) => format!("{}", s.station),
            (None, _) => role.map_or_else(
                || format!("{}", s.station),
                |r| format!("{} {r}", s.station),
            ),
        };
        scene
            .receivers
            .push((s.pose.translation.into(), axes, label));
    }
    let stylus = match &l.hand {
        Some(h) => h
            .station_names
            .iter()
            .find(|(_, n)| n == "stylus")
            .map(|(s, _)| *s),
        None => meta.stations.station(Segment::Stylus),
    };
    if let Some(p) = stylus.and_then(|st| frame.pose(st)) {
        scene.stylus = Some((p.translation.into(), l.protocol.stylus_tip()));
    }
    // Landmarks are where the stylus touched them, in the world: they mean
    // something only while the hand holds that posture.
    if l.protocol.current() == Step::Landmarks {
        scene.landmarks = l
            .protocol
            .landmark_statuses()
            .iter()
            .filter_map(|s| Some((s.world_mm?, s.label.to_owned())))
            .collect();
    }
    // The digits once a model places them (the skeleton is the first's).
    if l.skeleton.is_some() {
        let several = l.digits.len() > 1;
        let digits: Vec<(DigitDraw, _, _)> = l
            .digits
            .iter()
            .map(|d| {
                let draw = DigitDraw {
                    name: d.digit.clone(),
                    labels: d
                        .joint_names
                        .iter()
                        .map(|j| {
                            if several {
                                format!("{}.{j}", d.digit)
                            } else {
                                (*j).to_owned()
                            }
                        })
                        .collect(),
                    joints: d.joints.clone(),
                    axes: d.axes.clone(),
                    radii_mm: d.radii_mm.clone(),
                    outside: d.model_outside || d.live_alarm(),
                };
                (draw, d.distal_dir, d.length_mm)
            })
            .collect();
        scene.palm = palm_of(&digits);
        scene.digits = digits.into_iter().map(|(d, _, _)| d).collect();
    }
    scene
}
