//! The mapper's GAN cleaning stage: the generator runs on its own thread, so the mapping hot path
//! never waits for it. The mapper offers snapshots (dropped while the cleaner is still busy,
//! which gives the real-time view), and the final map is always cleaned once at the end.
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::thread::JoinHandle;

use ogm::io::{MapIoError, SaveOptions, save_map, write_png_preview};
use ogm::{ProbGrid, TrinaryGrid};

#[derive(Debug, thiserror::Error)]
pub enum CleaningError {
    #[error("cannot load the generator {path}: {source}")]
    Load {
        path: PathBuf,
        source: gan::GanError,
    },
    #[error(transparent)]
    Write(#[from] MapIoError),
    #[error("the cleaning thread panicked")]
    Panicked,
}

/// Writes `OUT/map_clean.yaml` (+ `.pgm`) after every cleaned snapshot and `map_clean.png` once
/// at the end.
/// A map snapshot and its time channel ([`ogm::LogOddsGrid::first_seen`]).
pub type Snapshot = (TrinaryGrid, Option<ProbGrid>);

pub struct BackgroundCleaner {
    tx: mpsc::SyncSender<Option<Snapshot>>,
    handle: JoinHandle<Result<Option<TrinaryGrid>, CleaningError>>,
}

impl BackgroundCleaner {
    /// Start the thread; the model is loaded there, so a bad model path surfaces at `finish`.
    pub fn spawn(model: &Path, out: &Path) -> BackgroundCleaner {
        let (tx, rx) = mpsc::sync_channel::<Option<Snapshot>>(1);
        let (model, out) = (model.to_path_buf(), out.to_path_buf());
        let handle = std::thread::spawn(move || {
            let cleaner = gan::Cleaner::load(&model, &gan::default_device()).map_err(|source| {
                CleaningError::Load {
                    path: model,
                    source,
                }
            })?;
            let mut last = None;
            while let Ok(Some((grid, time))) = rx.recv() {
                let clean = cleaner.clean_timed(&grid, time.as_ref());
                save_map(out.join("map_clean.yaml"), &clean, &SaveOptions::default())?;
                last = Some(clean);
            }
            if let Some(clean) = &last {
                write_png_preview(out.join("map_clean.png"), clean, &[])?;
            }
            Ok(last)
        });
        BackgroundCleaner { tx, handle }
    }

    /// Offer a snapshot without blocking; dropped if the cleaner is still on the previous one.
    pub fn offer(&self, snapshot: Snapshot) {
        let _ = self.tx.try_send(Some(snapshot));
    }

    /// Clean the final map (waiting for the thread) and stop; returns that cleaned map (`None`
    /// only if the thread took no snapshot at all).
    pub fn finish(self, snapshot: Snapshot) -> Result<Option<TrinaryGrid>, CleaningError> {
        let _ = self.tx.send(Some(snapshot));
        let _ = self.tx.send(None);
        drop(self.tx);
        self.handle.join().map_err(|_| CleaningError::Panicked)?
    }
}
