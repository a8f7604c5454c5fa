//! `phalanx simulate`: a simulated session folder with its ground truth (FORMATS.md).

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use phalanx_core::digit::Digit;
use phalanx_core::sample::{Hand, Segment, StationMap};
use phalanx_synth::hand::{HandSubject, simulate_hand};
use phalanx_synth::{FieldDistortion, Mount, Realism, SimConfig, TrackerError, simulate_session};
use std::path::PathBuf;

/// Arguments of `phalanx simulate`.
// Command-line switches are naturally booleans, one per flag.
#[allow(clippy::struct_excessive_bools)]
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Subject: a preset `A`-`E` (the thesis's five subjects), or any other name for a
    /// random subject drawn from the seed.
    #[arg(long)]
    pub subject: String,
    /// Seed of the random subject, noise, motions and dropouts.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The session folder to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Which hand: `right` or `left` (the mirror image of the right).
    #[arg(long, default_value = "right")]
    pub hand: Hand,
    /// Station numbers of the segment roles, e.g. `dorsum=1,proximal=2,middle=3,distal=4,stylus=5`;
    /// roles left out are not simulated.
    #[arg(long, default_value = "dorsum=1,proximal=2,middle=3,distal=4,stylus=5")]
    pub stations: String,
    /// Device rate, Hz (the Liberty's 240 or 120).
    #[arg(long, default_value_t = 240.0)]
    pub rate: f64,
    /// Position noise, standard deviation per axis, mm.
    #[arg(long = "noise-mm", default_value_t = 0.05)]
    pub noise_mm: f64,
    /// Orientation noise, standard deviation per axis, degrees.
    #[arg(long = "noise-deg", default_value_t = 0.05)]
    pub noise_deg: f64,
    /// Soft-tissue artefact scale: 1 the subject's own (0.3-1 mm and 0.3-1° at full
    /// flexion), 0 off.
    #[arg(long = "soft-tissue", default_value_t = 1.0)]
    pub soft_tissue: f64,
    /// Probability that a station row is lost from a frame (never a whole frame).
    #[arg(long, default_value_t = 0.0)]
    pub dropouts: f64,
    /// No slow drift or sway of the hand.
    #[arg(long = "no-drift")]
    pub no_drift: bool,
    /// Over-extend the finger at the open end of each grasp.
    #[arg(long)]
    pub hyperextension: bool,
    /// Also digitise the evaluation target's notches (`target_20` … `target_120`) and record
    /// the trial `targets`, the fingertip touching each notch in turn.
    #[arg(long)]
    pub targets: bool,
    /// Store every n-th device frame only (smaller files; the frame counter then jumps).
    #[arg(long = "keep-every", default_value_t = 1)]
    pub keep_every: usize,
    /// `created` in session.json (RFC 3339); default: now.
    #[arg(long)]
    pub created: Option<String>,
    /// Write into an existing, non-empty folder.
    #[arg(long)]
    pub force: bool,
    /// How hard the session is: `basic` (white noise and a small artefact, as `data/A-E`)
    /// or `thesis` (the Liberty's systematic error at its published accuracy, a larger
    /// artefact varying from grasp to grasp, axes tilted 10-25°; see data/README.md).
    #[arg(long, default_value = "basic")]
    pub realism: Realism,
    /// The tracker's systematic position error, RMS per axis, mm (default: the realism's,
    /// 0.762 for `thesis`, none for `basic`).
    #[arg(long = "tracker-error-mm")]
    pub tracker_error_mm: Option<f64>,
    /// The tracker's systematic orientation error, RMS per axis, degrees (default: the
    /// realism's, 0.15 for `thesis`).
    #[arg(long = "tracker-error-deg")]
    pub tracker_error_deg: Option<f64>,
    /// Field distortion by metal nearby, position RMS per axis, mm (default none).
    #[arg(long = "distortion-mm", default_value_t = 0.0)]
    pub distortion_mm: f64,
    /// Field distortion by metal nearby, orientation RMS per axis, degrees (default none).
    #[arg(long = "distortion-deg", default_value_t = 0.0)]
    pub distortion_deg: f64,
    /// The non-repeatable part of the soft-tissue artefact, a fraction (default: the
    /// realism's, 0.05 for `thesis`).
    #[arg(long = "artefact-variation")]
    pub artefact_variation: Option<f64>,
    /// The fingertip receiver on the `nail` (rigid) or on the `skin` (it slides).
    #[arg(long = "distal-mount", default_value = "nail")]
    pub distal_mount: Mount,
    /// Report positions as a Liberty set to the hemisphere with zenith X,Y,Z (`H*,X,Y,Z`)
    /// does: a receiver outside it appears at its mirror image -p (the truth is unchanged).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_zenith)]
    pub hemisphere: Option<phalanx_core::math::Vector3>,
    /// The digits to capture: `index` (the default) writes a single-finger session
    /// folder as ever; any other list (`thumb,index,middle`, or `all`) writes the
    /// session folder of a hand, one pass per digit, with its trials `six_receiver`
    /// and `pinch` (FORMATS.md; its stations are the hand's, `--stations` is not used).
    #[arg(long, default_value = "index")]
    pub digits: String,
}

/// Parses `--digits`: `all`, or digit names separated by commas, each once.
pub(crate) fn parse_digits(text: &str) -> anyhow::Result<Vec<Digit>> {
    if text.trim() == "all" {
        return Ok(Digit::ALL.to_vec());
    }
    let mut digits = Vec::new();
    for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let d: Digit = item
            .parse()
            .with_context(|| format!("--digits: {item:?}"))?;
        if digits.contains(&d) {
            bail!("--digits: {item} is listed twice");
        }
        digits.push(d);
    }
    if digits.is_empty() {
        bail!("--digits: no digit given (thumb, index, middle, ring, little, or all)");
    }
    Ok(digits)
}

/// Parses `X,Y,Z` into a hemisphere zenith.
fn parse_zenith(text: &str) -> Result<phalanx_core::math::Vector3, String> {
    let v: Vec<f64> = text
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{text:?}: {e}"))?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => {
            Ok(phalanx_core::math::Vector3::new(*x, *y, *z))
        }
        _ => Err(format!("{text:?} is not three numbers X,Y,Z")),
    }
}

/// Parses `dorsum=1,proximal=2,...` into a station map.
fn parse_stations(text: &str) -> anyhow::Result<StationMap> {
    let mut pairs = Vec::new();
    for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let Some((role, number)) = item.split_once('=') else {
            bail!("--stations: {item:?} is not role=number");
        };
        let segment: Segment = role
            .trim()
            .parse()
            .with_context(|| format!("--stations: {item:?}"))?;
        let station: u32 = number
            .trim()
            .parse()
            .with_context(|| format!("--stations: {item:?}: {number:?} is not a station number"))?;
        pairs.push((segment, station));
    }
    StationMap::new(pairs).context("--stations")
}

/// Runs `phalanx simulate`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let config = SimConfig {
        hand: args.hand,
        stations: parse_stations(&args.stations)?,
        rate_hz: args.rate,
        noise_pos_mm: args.noise_mm,
        noise_rot_deg: args.noise_deg,
        soft_tissue: args.soft_tissue,
        drift: !args.no_drift,
        dropout_prob: args.dropouts,
        hyperextension: args.hyperextension,
        seed: args.seed,
        created: args
            .created
            .clone()
            .unwrap_or_else(phalanx_session::now_rfc3339),
        keep_every: args.keep_every,
        targets: args.targets,
        distal_mount: args.distal_mount,
        ..SimConfig::default()
    };
    let mut config = args.realism.config(config);
    if args.tracker_error_mm.is_some() || args.tracker_error_deg.is_some() {
        let base = config.tracker_error.unwrap_or(TrackerError {
            position_rms_mm: 0.0,
            orientation_rms_deg: 0.0,
            ..TrackerError::LIBERTY
        });
        config.tracker_error = Some(TrackerError {
            position_rms_mm: args.tracker_error_mm.unwrap_or(base.position_rms_mm),
            orientation_rms_deg: args.tracker_error_deg.unwrap_or(base.orientation_rms_deg),
            ..base
        });
    }
    if args.distortion_mm != 0.0 || args.distortion_deg != 0.0 {
        config.distortion = Some(FieldDistortion {
            position_rms_mm: args.distortion_mm,
            orientation_rms_deg: args.distortion_deg,
        });
    }
    if let Some(v) = args.artefact_variation {
        config.artefact_variation = v;
    }
    config.validate().context("phalanx simulate")?;
    if !args.force
        && args
            .out
            .read_dir()
            .is_ok_and(|mut entries| entries.next().is_some())
    {
        bail!(
            "{}: folder exists and is not empty (use --force to write into it)",
            args.out.display()
        );
    }

    let digits = parse_digits(&args.digits)?;
    if digits != [Digit::Index] {
        return run_hand(args, &config, &digits);
    }

    let progress = ProgressBar::new(3).with_style(
        ProgressStyle::with_template("{spinner} {msg} [{bar:20}] {pos}/{len}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    progress.set_message(format!("simulating subject {}", args.subject));
    let subject = args.realism.subject(&args.subject, args.seed);
    let mut session = simulate_session(&subject, &config);
    if let Some(zenith) = &args.hemisphere {
        phalanx_core::hemisphere::fold_capture(&mut session.capture, zenith);
    }
    progress.inc(1);
    progress.set_message(format!("writing {}", args.out.display()));
    phalanx_session::write_capture(&args.out, &session.capture)
        .with_context(|| format!("writing {}", args.out.display()))?;
    progress.inc(1);
    progress.set_message("writing the ground truth");
    phalanx_session::write_truth(&args.out, &session.truth, &session.truth_joints)
        .with_context(|| format!("writing the truth into {}", args.out.display()))?;
    progress.inc(1);
    progress.finish_and_clear();

    let c = &session.capture;
    let frames = c.stylus_pivot.len()
        + c.reference.len()
        + c.landmarks.iter().map(|l| l.frames.len()).sum::<usize>()
        + c.grasp.len()
        + c.trials.iter().map(|t| t.frames.len()).sum::<usize>();
    println!(
        "{}: subject {} ({} hand), {frames} frames at {} Hz, with truth.json and truth/",
        args.out.display(),
        c.meta.subject,
        c.meta.hand,
        c.meta.rate_hz
    );
    Ok(())
}

/// `phalanx simulate --digits …`: the session folder of a hand (FORMATS.md), written
/// under `<out>.partial` and renamed into place, so a failed run leaves nothing
/// under `<out>` (with `--force` into a non-empty folder, file by file).
fn run_hand(args: &Args, config: &SimConfig, digits: &[Digit]) -> anyhow::Result<()> {
    if args.hemisphere.is_some() {
        bail!(
            "--hemisphere: folding a hand session's passes is not supported; simulate it without"
        );
    }
    let mut subject = HandSubject::random(&args.subject, args.seed);
    if args.realism == Realism::Thesis {
        subject = subject.realistic();
    }
    let session = simulate_hand(&subject, config, digits);
    let in_place = args
        .out
        .read_dir()
        .is_ok_and(|mut entries| entries.next().is_some());
    let target = if in_place {
        args.out.clone()
    } else {
        phalanx_session::partial_path(&args.out)
    };
    if !in_place && target.exists() {
        std::fs::remove_dir_all(&target)
            .with_context(|| format!("removing the unfinished {}", target.display()))?;
    }
    let written = phalanx_session::hand::write_hand(&target, &session.capture).and_then(|()| {
        phalanx_session::hand::write_hand_truth(&target, &session.truth, &session.truth_joints)
    });
    if let Err(e) = written {
        if !in_place {
            let _ = std::fs::remove_dir_all(&target);
        }
        return Err(anyhow::Error::new(e).context(format!("writing {}", args.out.display())));
    }
    if !in_place {
        if args.out.is_dir() {
            std::fs::remove_dir(&args.out)
                .with_context(|| format!("replacing the empty folder {}", args.out.display()))?;
        }
        std::fs::rename(&target, &args.out)
            .with_context(|| format!("renaming {} into place", target.display()))?;
    }
    let c = &session.capture;
    let frames: usize = c
        .passes
        .iter()
        .map(|p| {
            let k = &p.capture;
            k.stylus_pivot.len()
                + k.reference.len()
                + k.landmarks.iter().map(|l| l.frames.len()).sum::<usize>()
                + k.grasp.len()
                + p.extra.iter().map(|t| t.frames.len()).sum::<usize>()
        })
        .sum::<usize>()
        + c.trials.iter().map(|t| t.frames.len()).sum::<usize>();
    let names: Vec<&str> = c.meta.digits.iter().map(|d| d.name()).collect();
    println!(
        "{}: subject {} ({} hand: {}), {frames} frames at {} Hz, with truth.json and truth/",
        args.out.display(),
        c.meta.subject,
        c.meta.hand,
        names.join(", "),
        config.rate_hz
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stations_parse_and_errors_name_the_item() {
        let map = parse_stations("dorsum=7, distal=3").unwrap();
        assert_eq!(map.station(Segment::Distal), Some(3));
        assert_eq!(map.station(Segment::Proximal), None);
        let err = parse_stations("dorsum=1,thumb=2").unwrap_err();
        assert!(format!("{err:#}").contains("thumb"));
        assert!(parse_stations("dorsum=1,distal=1").is_err());
        assert!(parse_stations("dorsum:1").is_err());
        assert!(parse_stations("dorsum=40").is_err());
    }

    #[test]
    fn now_is_rfc3339() {
        let now = phalanx_session::now_rfc3339();
        assert_eq!(now.len(), 20);
        assert!(now.starts_with("20") && now.ends_with('Z'), "{now}");
    }

    #[test]
    fn writes_a_session_that_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("s");
        let args = Args {
            subject: "B".into(),
            seed: 2,
            out: out.clone(),
            hand: Hand::Left,
            stations: "dorsum=1,proximal=2,middle=3,distal=4,stylus=5".into(),
            rate: 120.0,
            noise_mm: 0.05,
            noise_deg: 0.05,
            soft_tissue: 1.0,
            dropouts: 0.01,
            no_drift: false,
            hyperextension: true,
            keep_every: 2,
            targets: true,
            created: Some("2026-12-13T10:00:00Z".into()),
            force: false,
            realism: Realism::Thesis,
            tracker_error_mm: None,
            tracker_error_deg: Some(0.1),
            distortion_mm: 1.0,
            distortion_deg: 0.0,
            artefact_variation: None,
            distal_mount: Mount::Skin,
            hemisphere: None,
            digits: "index".into(),
        };
        run(&args).unwrap();
        let (capture, _) = phalanx_session::read_capture(&out).unwrap();
        assert_eq!(capture.meta.subject, "B");
        assert_eq!(capture.meta.hand, Hand::Left);
        assert!(capture.trial("targets").is_some());
        assert!(capture.landmark("target_120").is_some());
        let (_, joints) = phalanx_session::read_truth(&out).unwrap().unwrap();
        assert_eq!(joints.len(), 6);
        assert!(run(&args).is_err(), "refuses a non-empty folder");
    }
}
