//! Which columns hold what: a layout, PiMgr's export or our own format matched
//! against the file's header once, before the first row is read.

#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::{
    Clock, Layout, Missing, Orientation, Path, Problem, ReceiverColumns, SessionError, Shape,
    Station, TimeUnit,
};

/// The column indices of one receiver.
#[derive(Debug, Clone)]
pub(super) enum OrientationColumns {
    Wxyz([usize; 4]),
    Xyzw([usize; 4]),
    Euler([usize; 3]),
    Matrix([usize; 9]),
}

#[derive(Debug, Clone)]
pub(super) struct ReceiverPlan {
    pub(super) station: Station,
    pub(super) position: [usize; 3],
    pub(super) orientation: OrientationColumns,
    /// The receiver's status column (layout `status`).
    pub(super) status: Option<usize>,
}

/// The columns resolved against the file's header.
#[derive(Debug, Clone)]
pub(super) struct Plan {
    pub(super) decimal: u8,
    pub(super) header: Vec<String>,
    pub(super) time: Option<(usize, TimeUnit, Clock)>,
    /// Time split over columns: each column with its seconds per unit, and the clock.
    pub(super) time_parts: Option<(Vec<(usize, f64)>, Clock)>,
    pub(super) rate_hz: Option<f64>,
    /// When a receiver's record is no sample.
    pub(super) missing: Missing,
    pub(super) frame: Option<usize>,
    pub(super) flags: Option<usize>,
    pub(super) station: Option<usize>,
    pub(super) receivers: Vec<ReceiverPlan>,
    pub(super) extras: Vec<usize>,
    pub(super) extra_names: Vec<String>,
    /// Keep each row's own text for its numbers (our own format: a record left as it is
    /// is written back byte for byte).
    pub(super) keep_text: bool,
}

impl Plan {
    /// The clock `t_s` comes from.
    pub(super) fn clock(&self) -> Clock {
        self.time
            .map(|t| t.2)
            .or(self.time_parts.as_ref().map(|t| t.1))
            .unwrap_or(Clock::Device)
    }

    /// The column that names the time in errors: the time column, or the finest of
    /// the split ones.
    pub(super) fn time_column(&self) -> Option<usize> {
        self.time.map(|t| t.0).or_else(|| {
            self.time_parts
                .as_ref()
                .and_then(|t| t.0.last().map(|c| c.0))
        })
    }
}

/// Lower case, letters and digits only: how headers are compared leniently.
pub(super) fn normalise(name: &str) -> String {
    name.chars()
        .filter(char::is_ascii_alphanumeric)
        .map(|c| c.to_ascii_lowercase())
        .collect()
}

pub(super) struct Header<'a> {
    pub(super) path: &'a Path,
    pub(super) line: u64,
    pub(super) names: &'a [String],
}

impl Header<'_> {
    /// The column named `name`: exactly, or else the one column equal to it ignoring
    /// case, blanks and punctuation.
    pub(super) fn find(&self, name: &str, field: &str) -> Result<usize, SessionError> {
        if let Some(i) = self.names.iter().position(|n| n == name) {
            return Ok(i);
        }
        let want = normalise(name);
        let loose: Vec<usize> = (0..self.names.len())
            .filter(|&i| !want.is_empty() && normalise(&self.names[i]) == want)
            .collect();
        match loose.as_slice() {
            [i] => Ok(*i),
            [] => Err(SessionError::invalid(
                self.path,
                self.line,
                field,
                Problem::Layout {
                    message: format!(
                        "the layout names column {name:?}, which the header does not have (it has {})",
                        self.names
                            .iter()
                            .filter(|n| !n.is_empty())
                            .map(|n| format!("{n:?}"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                },
            )),
            _ => Err(SessionError::invalid(
                self.path,
                self.line,
                field,
                Problem::Layout {
                    message: format!(
                        "column {name:?} matches several header columns when case and punctuation are ignored; spell it exactly"
                    ),
                },
            )),
        }
    }

    pub(super) fn find_all<const N: usize>(
        &self,
        names: &[String; N],
        field: &str,
    ) -> Result<[usize; N], SessionError> {
        let mut out = [0; N];
        for (o, n) in out.iter_mut().zip(names) {
            *o = self.find(n, field)?;
        }
        Ok(out)
    }
}

pub(super) const OUR_COLUMNS: [&str; 11] =
    crate::recording::joined(crate::recording::SAMPLE_COLUMNS, ["flags", "host_t_s"]);

pub(super) fn receiver_plan(
    h: &Header<'_>,
    r: &ReceiverColumns,
    field: &str,
) -> Result<ReceiverPlan, SessionError> {
    let position = h.find_all(&r.position, &format!("{field}.position"))?;
    let f = format!("{field}.{}", r.orientation.key());
    let orientation = match &r.orientation {
        Orientation::QuaternionWxyz(c) => OrientationColumns::Wxyz(h.find_all(c, &f)?),
        Orientation::QuaternionXyzw(c) => OrientationColumns::Xyzw(h.find_all(c, &f)?),
        Orientation::EulerDeg(c) => OrientationColumns::Euler(h.find_all(c, &f)?),
        Orientation::Matrix(c) => OrientationColumns::Matrix(h.find_all(c, &f)?),
    };
    let status = r
        .status
        .as_ref()
        .map(|c| h.find(c, &format!("{field}.status")))
        .transpose()?;
    Ok(ReceiverPlan {
        station: r.station,
        position,
        orientation,
        status,
    })
}

pub(super) fn used_columns(plan: &Plan) -> Vec<usize> {
    let mut used: Vec<usize> = plan
        .receivers
        .iter()
        .flat_map(|r| {
            let mut v: Vec<usize> = r.position.to_vec();
            match &r.orientation {
                OrientationColumns::Wxyz(c) | OrientationColumns::Xyzw(c) => v.extend(c),
                OrientationColumns::Euler(c) => v.extend(c),
                OrientationColumns::Matrix(c) => v.extend(c),
            }
            v.extend(r.status);
            v
        })
        .collect();
    used.extend(plan.time.map(|t| t.0));
    if let Some((parts, _)) = &plan.time_parts {
        used.extend(parts.iter().map(|p| p.0));
    }
    used.extend(plan.frame);
    used.extend(plan.flags);
    used.extend(plan.station);
    used
}

/// Gives the columns nobody asked for their output names.
pub(super) fn keep_extras(plan: &mut Plan, lower: bool) {
    let used = used_columns(plan);
    for (i, name) in plan.header.iter().enumerate() {
        if used.contains(&i) || name.is_empty() {
            continue;
        }
        let mut out = if lower { normalise(name) } else { name.clone() };
        if out.is_empty() {
            continue;
        }
        if OUR_COLUMNS.contains(&out.as_str()) || plan.extra_names.contains(&out) {
            // Never shadow one of ours (the recording's own host_t_s is ours too).
            if out != "host_t_s" || plan.time.is_some_and(|t| t.2 == Clock::Host) {
                out = format!("source_{out}");
            }
        }
        plan.extras.push(i);
        plan.extra_names.push(out);
    }
}

pub(super) fn plan_layout(
    layout: &Layout,
    h: &Header<'_>,
    lower_extras: bool,
) -> Result<Plan, SessionError> {
    let mut plan = Plan {
        decimal: layout.decimal,
        header: h.names.to_vec(),
        time: layout
            .time
            .as_ref()
            .map(|t| {
                h.find(&t.column, "time.column")
                    .map(|i| (i, t.unit, t.clock))
            })
            .transpose()?,
        time_parts: layout
            .time_parts
            .as_ref()
            .map(|t| -> Result<_, SessionError> {
                let mut parts = Vec::new();
                for (name, scale) in t.columns() {
                    parts.push((h.find(name, "time")?, scale));
                }
                Ok((parts, t.clock))
            })
            .transpose()?,
        rate_hz: layout.rate_hz,
        missing: layout.missing.clone(),
        frame: layout
            .frame
            .as_ref()
            .map(|c| h.find(c, "frame"))
            .transpose()?,
        flags: None,
        station: None,
        receivers: Vec::new(),
        extras: Vec::new(),
        extra_names: Vec::new(),
        keep_text: false,
    };
    // A flags column the file lacks is no error: there is nothing to keep.
    plan.flags = layout.flags.as_ref().and_then(|c| h.find(c, "flags").ok());
    match &layout.shape {
        Shape::Wide(receivers) => {
            for (k, r) in receivers.iter().enumerate() {
                plan.receivers
                    .push(receiver_plan(h, r, &format!("receivers.{k}"))?);
            }
        }
        Shape::Long {
            station_column,
            receiver,
        } => {
            plan.station = Some(h.find(station_column, "station_column")?);
            plan.receivers.push(receiver_plan(h, receiver, "receiver")?);
        }
    }
    keep_extras(&mut plan, lower_extras);
    // Our own host_t_s column stays what it was.
    Ok(plan)
}

pub(super) fn plan_pimgr(h: &Header<'_>) -> Result<Plan, SessionError> {
    let norm: Vec<String> = h.names.iter().map(|n| normalise(n)).collect();
    let one = |want: &[&str], what: &str| -> Result<usize, SessionError> {
        norm.iter()
            .position(|n| want.contains(&n.as_str()))
            .ok_or_else(|| {
                SessionError::invalid(
                    h.path,
                    h.line,
                    what,
                    Problem::Layout {
                        message: format!(
                            "PiMgr's CSV has a {what:?} column (FieldTrip's liberty_csv.m); this header has none"
                        ),
                    },
                )
            })
    };
    let station = one(&["sensor"], "sensor")?;
    let frame = one(&["sample"], "sample")?;
    let time = one(&["timestamp"], "timestamp")?;
    let starting = |prefix: &str| -> Vec<usize> {
        (0..norm.len())
            .filter(|&i| norm[i].starts_with(prefix))
            .collect()
    };
    let pos = starting("position");
    let ori = starting("orientation");
    let bad = |what: &str, n: usize, need: &str| {
        SessionError::invalid(
            h.path,
            h.line,
            what,
            Problem::Layout {
                message: format!("PiMgr's CSV has {need} {what}… columns; this header has {n}"),
            },
        )
    };
    let [px, py, pz] = pos.as_slice() else {
        return Err(bad("position", pos.len(), "three"));
    };
    let orientation = match ori.as_slice() {
        [a, e, r] => OrientationColumns::Euler([*a, *e, *r]),
        [w, x, y, z] => OrientationColumns::Wxyz([*w, *x, *y, *z]),
        _ => {
            return Err(bad(
                "orientation",
                ori.len(),
                "three (Euler) or four (quaternion)",
            ));
        }
    };
    let mut plan = Plan {
        decimal: b'.',
        header: h.names.to_vec(),
        time: Some((time, TimeUnit::Millisecond, Clock::Device)),
        time_parts: None,
        rate_hz: None,
        missing: Missing::default(),
        frame: Some(frame),
        flags: None,
        station: Some(station),
        receivers: vec![ReceiverPlan {
            station: 0,
            position: [*px, *py, *pz],
            orientation,
            status: None,
        }],
        extras: Vec::new(),
        extra_names: Vec::new(),
        keep_text: false,
    };
    keep_extras(&mut plan, true);
    Ok(plan)
}
