//! `phalanx model build HANDDIR`: the model of a whole hand from its session folder
//! (FORMATS.md, "model.json of a hand"; METHODS §17): each pass's chain by the
//! finger's steps, the thumb's CMC by its two-axis fit, all in the dorsum's frame.

use crate::model::{BuildArgs, print_report, refuse_ambiguous_sides};
use anyhow::Context as _;
use phalanx_core::digit::Digit;
use phalanx_core::hand::{HAND_BUILD_READS, HandBuildOptions, HandCapture, HandModel, HandRequest};
use std::path::Path;

/// The three joints of a digit's chain as the report labels them.
pub fn joint_labels(digit: Digit) -> [&'static str; 3] {
    if digit.is_thumb() {
        ["CMC", "MP", "IP"]
    } else {
        ["MP", "PIP", "DIP"]
    }
}

/// Reads what `request` asks of a hand folder (a model build's: [`HAND_BUILD_READS`]),
/// printing the reader's warnings; a bad folder is its one line (the pass, the file,
/// what is wrong).
pub fn read_hand_for(dir: &Path, request: &HandRequest) -> anyhow::Result<HandCapture> {
    // The reader's error is one line already; it is not chained to its source again.
    let (hand, warnings) =
        phalanx_session::hand::read_hand_for(dir, request).map_err(|e| anyhow::anyhow!("{e}"))?;
    for w in warnings {
        eprintln!("phalanx: warning: {w}");
    }
    Ok(hand)
}

/// The model of every digit of the hand folder `dir` that builds, each digit that
/// does not a warning line naming its pass and why, then `left_out` (what became of it).
pub fn build_leaving_out(
    dir: &Path,
    hand: &HandCapture,
    options: &HandBuildOptions,
    left_out: &str,
) -> anyhow::Result<HandModel> {
    let (model, failed) = HandModel::build_digits_that_build(hand, options)
        .with_context(|| format!("{}", dir.display()))?;
    for e in &failed {
        eprintln!("phalanx: warning: {}: {e}; {left_out}", dir.display());
    }
    Ok(model)
}

/// Builds and writes the model of the hand folder `args.session`: every option applies
/// to every digit; each digit's quality report is printed under its name.
pub fn build(args: &BuildArgs) -> anyhow::Result<()> {
    let dir = &args.session;
    let hand = read_hand_for(dir, &HAND_BUILD_READS)?;
    for pass in &hand.passes {
        refuse_ambiguous_sides(&pass.capture, &dir.join(pass.digit.name()))?;
    }
    let options = HandBuildOptions {
        finger: args.options(),
        ..HandBuildOptions::default()
    };
    let model = if args.all_digits {
        HandModel::build(&hand, &options).with_context(|| format!("{}", dir.display()))?
    } else {
        build_leaving_out(
            dir,
            &hand,
            &options,
            "left out of the model (record that pass again; --all-digits refuses the hand instead)",
        )?
    };
    let json = model.to_json()?;
    phalanx_session::atomic::write_atomic(&args.output, json.as_bytes())?;
    eprintln!(
        "hand model of {} ({} hand): {}",
        model.subject,
        model.hand,
        crate::hand_track::names(&model.digit_list())
    );
    for (digit, m) in &model.digits {
        let prefix = format!("{digit}: ");
        print_report(&prefix, &m.chain, &m.chain.quality, joint_labels(*digit));
        if let Some(cmc) = &m.cmc {
            let q = &cmc.quality;
            eprintln!(
                "{prefix}CMC: two axes {:.2} mm apart at {:.1}°; fit over {} frames, RMS {:.3} mm and {:.3}°; \
                 flexion range {:.1}°, abduction range {:.1}°; flexion valley {}; direction SE {}",
                cmc.separation_mm,
                cmc.angle_between_deg,
                q.frames,
                q.position_rms_mm,
                q.orientation_rms_deg,
                q.flexion_range_deg,
                q.abduction_range_deg,
                q.flexion_valley_ratio
                    .map_or_else(|| "not reported".to_owned(), |r| format!("{r:.1}×")),
                q.direction_se_deg.map_or_else(
                    || "not defined (the fit's system is singular)".to_owned(),
                    |[f, a]| format!("{f:.2}° / {a:.2}°")
                ),
            );
        }
    }
    Ok(())
}
