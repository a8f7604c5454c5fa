//! Two receivers strapped to one leg, crossing a Liberty's hemisphere boundary, and
//! what the device reports for them (LIBERTY.md "Hemisphere"; manual rev. H p. 12 and
//! p. 33; `phalanx_core::hemisphere`).
//!
//! The truth is a knee flexed in open chain: a thigh receiver 200 mm above the knee
//! and a shank receiver 150 mm below it (250-330 mm apart, as on the real knees
//! recorded with a Liberty), about 0.7 m from the transmitter, the leg drifting along
//! the transmitter's x axis so that the receivers sit near the default hemisphere's
//! boundary plane (zenith +X, x = 0) and cross it where the test wants.
//!
//! What the device reports is reproduced as it behaves: the position folded into the
//! hemisphere (`p` where `p · h ≥ 0`, else `−p`; the orientation untouched), and each
//! switch of side drawn out by the position filter (on by default) over
//! [`BLEND_FRAMES`] frames on the straight line from the old solution through the
//! transmitter to the new one, as `data/real/liberty-two-receivers-hemisphere.csv`
//! shows it (8 frames at 120 Hz there).

use phalanx_core::hemisphere::fold;
use phalanx_core::math::{Rotation3, Vector3};
use phalanx_core::pose::Pose;
use phalanx_core::sample::Frame;

/// The thigh receiver's station.
pub const THIGH: u8 = 1;
/// The shank receiver's station.
pub const SHANK: u8 = 2;
/// The frame rate, Hz.
pub const RATE_HZ: f64 = 120.0;
/// Frames of the position filter's blend at each switch of side.
pub const BLEND_FRAMES: usize = 6;
/// The device's hemisphere zenith (the power-on default, manual p. 33).
pub const ZENITH: Vector3 = Vector3::new(1.0, 0.0, 0.0);

/// The knee's truth over `seconds`: `x_of(t)` is the knee's distance from the boundary
/// plane along the zenith, mm (the thigh receiver sits 40 mm further out, the shank
/// receiver 20 mm further in); the knee flexes 0-90° and back every 4 s.
pub fn knee_truth(seconds: f64, x_of: impl Fn(f64) -> f64) -> Vec<Frame> {
    // `seconds * RATE_HZ` is a small positive count.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n = (seconds * RATE_HZ) as usize;
    (0..n)
        .map(|i| {
            let t = i as f64 / RATE_HZ;
            let flex = 90f64.to_radians() * 0.5 * (1.0 - (t * std::f64::consts::TAU / 4.0).cos());
            let knee = Vector3::new(x_of(t), 650.0 + 20.0 * (0.3 * t).sin(), -150.0);
            let thigh_r = Rotation3::new(Vector3::new(0.05 * (0.5 * t).sin(), 0.0, 0.0));
            let shank_r = thigh_r * Rotation3::new(Vector3::x() * flex);
            let thigh = Pose::new(thigh_r, knee + thigh_r * Vector3::new(40.0, 0.0, 200.0));
            let shank = Pose::new(shank_r, knee + shank_r * Vector3::new(-20.0, 30.0, -150.0));
            // The frame counter and clock (`i` is below the recording's length).
            let mut f = Frame::new(i as u64, t);
            f.insert(THIGH, thigh, None);
            f.insert(SHANK, shank, None);
            f
        })
        .collect()
}

/// What a Liberty with hemisphere zenith `zenith` reports for `truth`: each position
/// folded ([`fold`]), each switch of side blended over [`BLEND_FRAMES`] frames. Returns
/// the report and the `(frame index, station)` of every blended sample.
pub fn liberty_report(truth: &[Frame], zenith: &Vector3) -> (Vec<Frame>, Vec<(usize, u8)>) {
    let mut out = truth.to_vec();
    let mut blended = Vec::new();
    for station in [THIGH, SHANK] {
        // (frames left in the blend, side switched from).
        let mut blend: Option<usize> = None;
        let mut last_side: Option<f64> = None;
        for (i, f) in out.iter_mut().enumerate() {
            let Some(s) = f.samples.iter_mut().find(|s| s.station == station) else {
                continue;
            };
            let p = s.pose.translation;
            let reported = fold(&p, zenith);
            let side = if reported == p { 1.0 } else { -1.0 };
            if let Some(prev) = last_side
                && (prev - side).abs() > 0.5
            {
                blend = Some(0);
            }
            last_side = Some(side);
            s.pose.translation = match blend {
                Some(k) if k < BLEND_FRAMES => {
                    blend = Some(k + 1);
                    blended.push((i, station));
                    // From the old solution (−reported) through the transmitter to the
                    // new one, in equal steps.
                    let c = 1.0 - 2.0 * (k + 1) as f64 / (BLEND_FRAMES + 1) as f64;
                    -reported * c
                }
                _ => reported,
            };
        }
    }
    (out, blended)
}
