//! Where a simulated Liberty's frames come from: a recording replayed, or a closure
//! of the frame index (a live simulated subject, hand-made motion: anything that
//! yields [`Frame`]s in millimetres).

use phalanx_core::sample::Frame;
use std::sync::{Arc, Mutex};

/// A stream of true receiver poses (millimetres, transmitter frame), one frame per
/// sampling period. The simulated Liberty asks for one frame per period it outputs.
pub trait FrameSource: Send {
    /// The next frame; `None` when the source has ended (a recording played out).
    fn next_frame(&mut self) -> Option<Frame>;
}

/// A source shared between the simulated Liberty and whoever steers it (the studio
/// sets a live subject's activity while the simulator runs).
pub type SharedSource = Arc<Mutex<dyn FrameSource>>;

/// Shares a source.
pub fn shared<S: FrameSource + 'static>(source: S) -> Arc<Mutex<S>> {
    Arc::new(Mutex::new(source))
}

/// A recording replayed frame by frame, once.
#[derive(Debug, Clone, Default)]
pub struct ReplaySource {
    frames: Vec<Frame>,
    next: usize,
}

impl ReplaySource {
    /// Replays these frames in order.
    pub fn new(frames: Vec<Frame>) -> Self {
        Self { frames, next: 0 }
    }

    /// Frames not yet played.
    pub fn remaining(&self) -> usize {
        self.frames.len() - self.next
    }
}

impl FrameSource for ReplaySource {
    fn next_frame(&mut self) -> Option<Frame> {
        let f = self.frames.get(self.next).cloned();
        self.next += usize::from(f.is_some());
        f
    }
}

/// A source computed by a closure of the frame index (for tests and hand-made motion).
pub struct FnSource<F: FnMut(u64) -> Option<Frame> + Send> {
    f: F,
    index: u64,
}

impl<F: FnMut(u64) -> Option<Frame> + Send> FnSource<F> {
    /// Frames `f(0)`, `f(1)`, … until `f` returns `None`.
    pub fn new(f: F) -> Self {
        Self { f, index: 0 }
    }
}

impl<F: FnMut(u64) -> Option<Frame> + Send> FrameSource for FnSource<F> {
    fn next_frame(&mut self) -> Option<Frame> {
        let out = (self.f)(self.index);
        self.index += 1;
        out
    }
}
