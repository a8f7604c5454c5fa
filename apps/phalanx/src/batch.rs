//! `phalanx batch`: every session folder under a root, in parallel: the model, the
//! evaluation, the joints and angles of every recording, their exports, and one
//! summary table. One bad session never stops the others.

use crate::angles::{MethodArg, angles_of, resolve};
use crate::export::{Format, export};
use anyhow::Context as _;
use indicatif::{ProgressBar, ProgressStyle};
use phalanx_core::capture::{Capture, JointSample};
use phalanx_core::kinematics::angles::AngleMethod;
use phalanx_core::kinematics::fk::{fk_recording, joint_samples};
use phalanx_core::kinematics::ik::IkMethod;
use phalanx_core::kinematics::tracker::Tracker;
use phalanx_core::model::{BuildOptions, FingerModel, build_model_report};
use phalanx_core::sample::Frame;
use phalanx_export::angles_csv::write_angles;
use phalanx_session::atomic::write_atomic;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Arguments of `phalanx batch`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The folder to search for session folders (any folder holding a session.json).
    pub root: PathBuf,
    /// Where to write each session's results (a folder per session, as under ROOT) and
    /// summary.csv / summary.txt.
    #[arg(short = 'o', long = "out", default_value = "phalanx-batch")]
    pub out: PathBuf,
    /// Sessions processed at once (default: one per core).
    #[arg(long)]
    pub jobs: Option<usize>,
}

/// One session's line of the summary.
#[derive(Debug, Clone, Default)]
pub struct Summary {
    /// The session folder, relative to the root.
    pub session: String,
    /// `session.json`'s subject.
    pub subject: String,
    /// Its hand.
    pub hand: String,
    /// Bone lengths `[proximal, middle, distal]`, mm.
    pub lengths_mm: Option<[f64; 3]>,
    /// Each axis's tilt from the sagittal normal, degrees, `[mp, pip, dip]`.
    pub tilt_deg: Option<[f64; 3]>,
    /// Stylus pivot RMS, mm.
    pub pivot_rms_mm: Option<f64>,
    /// Fewest grasp cycles found for a joint.
    pub cycles: Option<usize>,
    /// Cycle centres to the PIP and DIP axes, mean, mm.
    pub centre_to_axis_mm: Option<[f64; 2]>,
    /// Fingertip error at maximal flexion, user-axis model, mm.
    pub fingertip_mm: Option<f64>,
    /// The user model's PIP centre against the true one (simulated sessions), mm.
    pub truth_pip_mm: Option<f64>,
    /// Recordings turned into joints, angles and exports.
    pub recordings: usize,
    /// Warnings, each in a few words.
    pub warnings: Vec<String>,
    /// Why the session failed, in one line.
    pub error: Option<String>,
}

/// The session folders under `root` (folders holding a `session.json`; a hand folder
/// is one, its passes are not searched), sorted; the output folder is not searched.
pub fn find_sessions(root: &Path, out: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let out = out.canonicalize().ok();
    let mut found = Vec::new();
    let mut stack = vec![root.to_owned()];
    while let Some(dir) = stack.pop() {
        if out
            .as_ref()
            .is_some_and(|o| dir.canonicalize().ok().as_ref() == Some(o))
        {
            continue;
        }
        // A hand folder (its passes inside) is one entry: `hand_batch`.
        if dir.join(phalanx_session::SESSION_JSON).is_file() {
            found.push(dir);
            continue;
        }
        let entries =
            std::fs::read_dir(&dir).with_context(|| format!("{}: cannot list", dir.display()))?;
        for e in entries.flatten() {
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                stack.push(e.path());
            }
        }
    }
    found.sort();
    Ok(found)
}

/// The joints of a recording by a method: fk's rows, or the default IK's.
fn joints_of(
    model: &FingerModel,
    frames: &[Frame],
    method: AngleMethod,
) -> anyhow::Result<Vec<JointSample>> {
    Ok(match method {
        AngleMethod::Fk => joint_samples(&fk_recording(model, frames)),
        AngleMethod::Ik => Tracker::new(model, IkMethod::UserAxis)?
            .track(frames)
            .iter()
            .flat_map(phalanx_core::kinematics::tracker::TrackedFrame::joint_samples)
            .collect(),
    })
}

/// Joints, angles and the three exports of one recording, into `dir` as `NAME.*`.
fn recording_outputs(
    model: &FingerModel,
    frames: &[Frame],
    dir: &Path,
    name: &str,
) -> anyhow::Result<()> {
    let method = resolve(MethodArg::Auto, model, frames);
    let joints = joints_of(model, frames, method)?;
    let angles = angles_of(model, frames, method)?;
    anyhow::ensure!(
        !joints.is_empty(),
        "{name}: no frame has the receivers {method} needs"
    );
    let joints_path = dir.join(format!("{name}.joints.csv"));
    let angles_path = dir.join(format!("{name}.angles.csv"));
    phalanx_session::write_joints(&joints_path, &joints)?;
    write_angles(&angles_path, &angles)?;
    for (to, ext, input) in [
        (Format::C3d, "c3d", &joints_path),
        (Format::Trc, "trc", &joints_path),
        (Format::Mot, "mot", &angles_path),
    ] {
        export(input, to, &dir.join(format!("{name}.{ext}")), None)
            .with_context(|| format!("{name}.{ext}"))?;
    }
    Ok(())
}

/// Everything for one session folder: its summary row, filled in as far as the work
/// got; a hand folder's rows, one per digit (`hand_batch`).
fn session_rows(root: &Path, dir: &Path, out_root: &Path) -> Vec<Summary> {
    if phalanx_session::hand::is_hand_folder(dir) {
        let rel = dir.strip_prefix(root).unwrap_or(dir);
        let name = if rel.as_os_str().is_empty() {
            ".".to_owned()
        } else {
            rel.display().to_string()
        };
        return crate::hand_batch::hand_session(&name, dir, &out_root.join(rel));
    }
    vec![session(root, dir, out_root)]
}

/// Everything for one session; the summary is filled in as far as the work got.
fn session(root: &Path, dir: &Path, out_root: &Path) -> Summary {
    let rel = dir.strip_prefix(root).unwrap_or(dir);
    let mut s = Summary {
        session: if rel.as_os_str().is_empty() {
            ".".into()
        } else {
            rel.display().to_string()
        },
        ..Summary::default()
    };
    if let Err(e) = session_steps(dir, &out_root.join(rel), &mut s) {
        // One line: the first line of the error chain, joined.
        let text = format!("{e:#}");
        s.error = Some(text.lines().next().unwrap_or("failed").to_owned());
    }
    s
}

fn session_steps(dir: &Path, out: &Path, s: &mut Summary) -> anyhow::Result<()> {
    let meta = phalanx_session::read_session_meta(&dir.join(phalanx_session::SESSION_JSON))?;
    s.subject.clone_from(&meta.subject);
    s.hand = meta.hand.to_string();
    let (capture, warnings): (Capture, _) = phalanx_session::read_capture(dir)?;
    s.warnings.extend(warnings.iter().map(ToString::to_string));
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    let options = BuildOptions::default();
    let (model, quality) = build_model_report(&capture, &options).context("model build")?;
    write_atomic(&out.join("model.json"), model.to_json()?.as_bytes())?;
    let l = model.lengths_mm;
    s.lengths_mm = Some([l.proximal, l.middle, l.distal]);
    let q = &quality.joints;
    s.tilt_deg = Some([
        q.mp.tilt_from_plane_normal_deg,
        q.pip.tilt_from_plane_normal_deg,
        q.dip.tilt_from_plane_normal_deg,
    ]);
    s.pivot_rms_mm = Some(quality.pivot.rms_mm);
    s.cycles = Some(
        q.mp.cycles
            .len()
            .min(q.pip.cycles.len())
            .min(q.dip.cycles.len()),
    );

    let truth = phalanx_session::read_truth(dir)?;
    let report = crate::evaluate::report(&s.session, &capture, truth.as_ref(), &options)
        .context("evaluate")?;
    let e = &report.eval;
    s.centre_to_axis_mm = Some([e.centre_to_axis_mm.pip.mean, e.centre_to_axis_mm.dip.mean]);
    s.fingertip_mm = Some(e.fingertip_user_mm.mean);
    s.truth_pip_mm = e.truth.as_ref().map(|t| t.centre_mm.pip);
    write_atomic(&out.join("evaluate.txt"), report.to_table().as_bytes())?;
    let json = serde_json::to_string_pretty(&report.to_json()?)?;
    write_atomic(&out.join("evaluate.json"), json.as_bytes())?;

    recording_outputs(&model, &capture.grasp, out, "grasp")?;
    s.recordings = 1;
    if !capture.trials.is_empty() {
        let trials = out.join("trials");
        std::fs::create_dir_all(&trials)
            .with_context(|| format!("{}: cannot create", trials.display()))?;
        for t in &capture.trials {
            recording_outputs(&model, &t.frames, &trials, &t.name)
                .with_context(|| format!("trials/{}", t.name))?;
            s.recordings += 1;
        }
    }
    Ok(())
}

fn opt(v: Option<f64>, decimals: usize) -> String {
    v.map(|v| format!("{v:.decimals$}")).unwrap_or_default()
}

/// The summary's CSV columns.
pub const SUMMARY_HEADER: &str = "session,subject,hand,status,proximal_mm,middle_mm,distal_mm,mp_tilt_deg,pip_tilt_deg,dip_tilt_deg,pivot_rms_mm,cycles,pip_centre_to_axis_mm,dip_centre_to_axis_mm,fingertip_user_mm,truth_pip_centre_mm,recordings,warnings,error";

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_owned()
    }
}

/// The summary as CSV.
pub fn summary_csv(rows: &[Summary]) -> String {
    let mut out = format!("{SUMMARY_HEADER}\n");
    for r in rows {
        let l = r.lengths_mm.map_or([None; 3], |l| l.map(Some));
        let t = r.tilt_deg.map_or([None; 3], |t| t.map(Some));
        let c = r.centre_to_axis_mm.map_or([None; 2], |c| c.map(Some));
        let fields = [
            csv_field(&r.session),
            csv_field(&r.subject),
            r.hand.clone(),
            if r.error.is_some() { "failed" } else { "ok" }.to_owned(),
            opt(l[0], 3),
            opt(l[1], 3),
            opt(l[2], 3),
            opt(t[0], 2),
            opt(t[1], 2),
            opt(t[2], 2),
            opt(r.pivot_rms_mm, 3),
            r.cycles.map(|c| c.to_string()).unwrap_or_default(),
            opt(c[0], 3),
            opt(c[1], 3),
            opt(r.fingertip_mm, 2),
            opt(r.truth_pip_mm, 2),
            r.recordings.to_string(),
            csv_field(&r.warnings.join("; ")),
            csv_field(r.error.as_deref().unwrap_or("")),
        ];
        out.push_str(&fields.join(","));
        out.push('\n');
    }
    out
}

/// One aligned line of the text table.
fn text_row(f: &[String; 16]) -> String {
    format!(
        "{:<24} {:<8} {:<5} {:>6} {:>6} {:>6}  {:>5} {:>5} {:>5}  {:>6} {:>6} {:>6} {:>6} {:>4} {:>4}  {}\n",
        f[0],
        f[1],
        f[2],
        f[3],
        f[4],
        f[5],
        f[6],
        f[7],
        f[8],
        f[9],
        f[10],
        f[11],
        f[12],
        f[13],
        f[14],
        f[15]
    )
}

/// The summary as an aligned text table.
pub fn summary_text(rows: &[Summary]) -> String {
    let header = [
        "session", "subject", "hand", "prox", "mid", "dist", "mp°", "pip°", "dip°", "pivot", "tip",
        "PIPtr", "cycles", "recs", "warn", "status",
    ]
    .map(str::to_owned);
    let mut out = text_row(&header);
    for r in rows {
        let l = r.lengths_mm.map_or([None; 3], |l| l.map(Some));
        let t = r.tilt_deg.map_or([None; 3], |t| t.map(Some));
        out.push_str(&text_row(&[
            r.session.clone(),
            r.subject.clone(),
            r.hand.clone(),
            opt(l[0], 1),
            opt(l[1], 1),
            opt(l[2], 1),
            opt(t[0], 1),
            opt(t[1], 1),
            opt(t[2], 1),
            opt(r.pivot_rms_mm, 2),
            opt(r.fingertip_mm, 2),
            opt(r.truth_pip_mm, 2),
            r.cycles.map(|c| c.to_string()).unwrap_or_default(),
            r.recordings.to_string(),
            r.warnings.len().to_string(),
            if r.error.is_some() { "FAILED" } else { "ok" }.to_owned(),
        ]));
    }
    out.push_str(
        "(prox, mid, dist: bone lengths; pivot: stylus pivot RMS; tip: fingertip error at maximal flexion; PIPtr: the PIP centre's error against the truth; all mm. mp°, pip°, dip°: each axis's tilt from the sagittal normal)\n",
    );
    out
}

/// Runs `phalanx batch`: exit status non-zero when any session failed, each named with
/// its reason.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let sessions = find_sessions(&args.root, &args.out)?;
    anyhow::ensure!(
        !sessions.is_empty(),
        "{}: no session folder (a folder holding session.json) under it",
        args.root.display()
    );
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create", args.out.display()))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs.unwrap_or(0))
        .thread_name(|i| format!("batch-{i}"))
        .build()?;
    let bar = ProgressBar::new(sessions.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} sessions  {elapsed_precise}  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let rows: Vec<Summary> = pool.install(|| {
        sessions
            .par_iter()
            .flat_map_iter(|dir| {
                let rows = session_rows(&args.root, dir, &args.out);
                if let Some(s) = rows.first() {
                    bar.set_message(s.session.clone());
                }
                bar.inc(1);
                rows
            })
            .collect()
    });
    bar.finish_and_clear();
    let csv = args.out.join("summary.csv");
    let txt = args.out.join("summary.txt");
    let text = summary_text(&rows);
    write_atomic(&csv, summary_csv(&rows).as_bytes())?;
    write_atomic(&txt, text.as_bytes())?;
    print!("{text}");
    println!("summary: {} and {}", csv.display(), txt.display());
    let failed: Vec<&Summary> = rows.iter().filter(|r| r.error.is_some()).collect();
    if failed.is_empty() {
        return Ok(());
    }
    for f in &failed {
        eprintln!(
            "FAILED {}: {}",
            f.session,
            f.error.as_deref().unwrap_or("failed")
        );
    }
    anyhow::bail!("{} of {} sessions failed", failed.len(), rows.len())
}
