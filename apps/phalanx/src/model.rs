//! `phalanx model …`: build the skeletal finger model of a session (FORMATS.md).

use anyhow::Context as _;
use phalanx_core::model::{AxesKind, AxisMethod, BuildOptions, build_model_report};
use std::path::{Path, PathBuf};

/// Subcommands of `phalanx model`.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Build the skeletal finger model from a session folder (never reads the truth).
    Build(BuildArgs),
}

/// Which axes the model uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum AxesArg {
    /// The estimated joint axes (thesis 4-1-4-2).
    User,
    /// Axes orthogonal to the bones (thesis 4-1-4-1).
    Orthogonal,
}

/// How the axes are estimated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum AxisMethodArg {
    /// SARA: one solve over all cycles (the default).
    Sara,
    /// The thesis's line fit through per-cycle centres (eq. 4.1).
    Thesis,
}

/// How the joint centres are solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum CentreArg {
    /// Per joint, the drifting-offset centre where the data bear its slide model out,
    /// plain SCoRE elsewhere; `quality.selection` says which and why (the default).
    Auto,
    /// SCoRE with the proximal and middle receivers' offsets drifting linearly with the
    /// joint angle (the soft-tissue artefact model), at every joint.
    Drift,
    /// Plain SCoRE over the grasp, as in the thesis.
    Score,
}

/// Which MP axis the model takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MpAxisArg {
    /// The flexion axis at the reference posture unless it is implausibly far from the
    /// hinge axis (the default).
    Auto,
    /// The flexion axis at the reference posture.
    Reference,
    /// The mean hinge axis over the grasp, as for PIP and DIP (the thesis).
    Hinge,
}

/// The estimator choices shared by `model build` and `evaluate`.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct EstimatorArgs {
    /// Joint centre solve.
    #[arg(long, value_enum, default_value = "auto")]
    pub centre: CentreArg,
    /// MP axis.
    #[arg(long = "mp-axis", value_enum, default_value = "auto")]
    pub mp_axis: MpAxisArg,
}

impl EstimatorArgs {
    /// These choices applied to `options`.
    pub fn apply(self, options: BuildOptions) -> BuildOptions {
        BuildOptions {
            artefact_drift: self.centre != CentreArg::Score,
            choose_centres_from_data: self.centre == CentreArg::Auto,
            mp_reference_axis: self.mp_axis != MpAxisArg::Hinge,
            choose_mp_axis_from_data: self.mp_axis == MpAxisArg::Auto,
            ..options
        }
    }
}

/// Arguments of `phalanx model build`.
#[derive(Debug, clap::Args)]
pub struct BuildArgs {
    /// The session folder.
    pub session: PathBuf,
    /// Estimated (`user`) or orthogonal axes.
    #[arg(long, value_enum, default_value = "user")]
    pub axes: AxesArg,
    /// Axis estimation method.
    #[arg(long = "axis-method", value_enum, default_value = "sara")]
    pub axis_method: AxisMethodArg,
    /// Centre and MP-axis estimators.
    #[command(flatten)]
    pub estimator: EstimatorArgs,
    /// Where to write model.json.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
    /// A hand folder: refuse the hand when any digit's model fails. Without it the
    /// model holds every digit that builds, and each that does not is a warning
    /// naming its pass and why.
    #[arg(long = "all-digits")]
    pub all_digits: bool,
}

impl BuildArgs {
    /// The library options these arguments ask for.
    pub fn options(&self) -> BuildOptions {
        self.estimator.apply(BuildOptions {
            axes: match self.axes {
                AxesArg::User => AxesKind::User,
                AxesArg::Orthogonal => AxesKind::Orthogonal,
            },
            axis_method: match self.axis_method {
                AxisMethodArg::Sara => AxisMethod::Sara,
                AxisMethodArg::Thesis => AxisMethod::Thesis,
            },
            ..BuildOptions::default()
        })
    }
}

/// Reads a session's capture, printing the reader's warnings to stderr.
pub fn read_capture(dir: &Path) -> anyhow::Result<phalanx_core::capture::Capture> {
    let (capture, warnings) = phalanx_session::read_capture(dir)?;
    for w in warnings {
        eprintln!("phalanx: warning: {w}");
    }
    Ok(capture)
}

/// [`read_capture`] without `trials/`, which a model build does not use.
pub fn read_capture_steps(dir: &Path) -> anyhow::Result<phalanx_core::capture::Capture> {
    let (capture, warnings) = phalanx_session::read_capture_steps(dir)?;
    for w in warnings {
        eprintln!("phalanx: warning: {w}");
    }
    Ok(capture)
}

/// Refuses a capture holding samples whose hemisphere side the import could not decide
/// (flag `h`, METHODS §13): half of such a run is on the mirror side.
pub(crate) fn refuse_ambiguous_sides(
    capture: &phalanx_core::capture::Capture,
    dir: &Path,
) -> anyhow::Result<()> {
    use phalanx_core::hemisphere::ambiguous_samples;
    let mut recordings: Vec<(&str, &[phalanx_core::sample::Frame])> = vec![
        ("stylus_pivot.csv", &capture.stylus_pivot),
        ("reference.csv", &capture.reference),
        ("grasp.csv", &capture.grasp),
    ];
    for l in &capture.landmarks {
        recordings.push(("landmarks.csv", &l.frames));
    }
    for (name, frames) in recordings {
        if let Some((station, n)) = ambiguous_samples(frames, None).first() {
            anyhow::bail!(
                "{}: the input is ambiguous: {n} samples of station {station} have a hemisphere side nothing in the recording decides (flag h, left as the device reported them by the import); re-import stating the hemisphere the device was set to, or record again inside it",
                dir.join(name).display()
            );
        }
    }
    Ok(())
}

/// The quality lines of one chain's build: `prefix` starts every line (`""` for a
/// single finger, `"index: "` for a digit of a hand), `names` labels its three joints
/// (`MP`, `PIP`, `DIP`; the thumb's `CMC`, `MP`, `IP`) and `bones` its lengths.
pub(crate) fn print_report(
    prefix: &str,
    model: &phalanx_core::model::FingerModel,
    q: &phalanx_core::model::ModelQuality,
    names: [&str; 3],
) {
    eprintln!(
        "{prefix}model of {} ({} axes, {}): pivot RMS {:.3} mm; lengths {:.2} / {:.2} / {:.2} mm; cycles {} {} {} {} {} {}",
        model.subject,
        match model.axes_kind {
            AxesKind::User => "user",
            AxesKind::Orthogonal => "orthogonal",
        },
        q.axis_method.name(),
        q.pivot.rms_mm,
        model.lengths_mm.proximal,
        model.lengths_mm.middle,
        model.lengths_mm.distal,
        names[0],
        q.joints.mp.cycles.len(),
        names[1],
        q.joints.pip.cycles.len(),
        names[2],
        q.joints.dip.cycles.len(),
    );
    if let Some(sel) = &q.selection {
        // The thumb's first joint is the CMC: its axes are the two-axis fit's, no
        // choice of an MP axis.
        let first_axis = if names[0] == "CMC" {
            "CMC axes from the two-axis fit".to_owned()
        } else {
            format!("{} axis {}", names[0], sel.mp_axis.name())
        };
        eprintln!(
            "{prefix}estimators: centres {} {} {} {} {} {}, {first_axis} ({}; quality.selection says why)",
            names[0],
            sel.centre.mp.name(),
            names[1],
            sel.centre.pip.name(),
            names[2],
            sel.centre.dip.name(),
            if names[0] == "CMC" {
                "the thumb's, METHODS §17"
            } else if sel.from_data {
                "chosen from the data"
            } else {
                "as asked"
            }
        );
    }
    for w in &q.length_warnings {
        eprintln!("phalanx: warning: {prefix}{w}");
    }
}

/// Runs a `phalanx model` subcommand.
pub fn run(command: &Command) -> anyhow::Result<()> {
    match command {
        Command::Build(args) => {
            if phalanx_session::hand::is_hand_folder(&args.session) {
                return crate::hand_model::build(args);
            }
            let capture = read_capture_steps(&args.session)?;
            refuse_ambiguous_sides(&capture, &args.session)?;
            let (model, q) = build_model_report(&capture, &args.options())
                .with_context(|| format!("{}", args.session.display()))?;
            let json = model.to_json()?;
            phalanx_session::atomic::write_atomic(&args.output, json.as_bytes())?;
            print_report("", &model, &q, ["MP", "PIP", "DIP"]);
            Ok(())
        }
    }
}
