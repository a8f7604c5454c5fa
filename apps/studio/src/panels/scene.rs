//! The centre panel's scene: the receivers, the stylus, the landmarks and the
//! skeleton of the shared state, and what the camera keeps in view.

use crate::session::Live;
use crate::view3d::Scene;
use phalanx_core::math::Point3;
use phalanx_core::sample::Segment;
use phalanx_session::protocol::Step;

/// What the camera keeps in view: the hand's receivers and skeleton, and the
/// stylus while it is being used (parked, it would shrink the hand).
pub(super) fn framed_points(scene: &Scene, step: Step) -> Vec<Point3> {
    let mut points: Vec<Point3> = scene.receivers.iter().map(|(p, _, _)| *p).collect();
    if let Some(joints) = &scene.skeleton {
        points.extend(joints.iter().flatten());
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
    for s in &frame.samples {
        let role = meta.stations.segment(s.station);
        if role == Some(Segment::Stylus) {
            continue;
        }
        let m = s.pose.rotation.matrix();
        let axes = [
            m.column(0).into_owned(),
            m.column(1).into_owned(),
            m.column(2).into_owned(),
        ];
        let label = role.map_or_else(
            || format!("{}", s.station),
            |r| format!("{} {r}", s.station),
        );
        scene
            .receivers
            .push((s.pose.translation.into(), axes, label));
    }
    if let Some(p) = meta
        .stations
        .station(Segment::Stylus)
        .and_then(|st| frame.pose(st))
    {
        scene.stylus = Some((p.translation.into(), l.protocol.stylus_tip(frame)));
    }
    // Landmarks are where the stylus touched them, in the world: they mean
    // something only while the hand holds that posture.
    if l.protocol.current() == Step::Landmarks {
        scene.landmarks = l
            .protocol
            .landmark_statuses()
            .into_iter()
            .filter_map(|s| Some((s.world_mm?, s.label.to_owned())))
            .collect();
    }
    scene.skeleton = l.skeleton;
    scene
}
