//! The mapper's cleaning stage: a [`MapCleaner`] runs on its own thread, so the mapping hot
//! path never waits for it. The mapper offers snapshots (dropped while the cleaner is still
//! busy, which gives the real-time view), and the final map is always cleaned once at the end.
//! `slam` knows no network: the `ganslam` binary implements [`MapCleaner`] with the GAN.
use std::path::Path;
use std::sync::mpsc;
use std::thread::JoinHandle;

use ogm::io::{MapIoError, SaveOptions, save_map, write_png_preview};
use ogm::{ProbGrid, TrinaryGrid};

#[derive(Debug, thiserror::Error)]
pub enum CleaningError {
    #[error("cannot load the map cleaner: {0}")]
    Load(String),
    #[error(transparent)]
    Write(#[from] MapIoError),
    #[error("the cleaning thread panicked")]
    Panicked,
}

/// Something that turns a mapped grid (and its time channel, when the mapper keeps one) into a
/// cleaned grid of the same geometry.
pub trait MapCleaner {
    fn clean(&self, grid: &TrinaryGrid, time: Option<&ProbGrid>) -> TrinaryGrid;
}

/// A map snapshot and its time channel ([`ogm::LogOddsGrid::first_seen`]).
pub type Snapshot = (TrinaryGrid, Option<ProbGrid>);

/// Writes `OUT/map_clean.yaml` (+ `.pgm`) after every cleaned snapshot and `map_clean.png` once
/// at the end.
pub struct BackgroundCleaner {
    tx: mpsc::SyncSender<Option<Snapshot>>,
    handle: JoinHandle<Result<Option<TrinaryGrid>, CleaningError>>,
}

impl BackgroundCleaner {
    /// Start the thread and build the cleaner there with `load` (a model need not be `Send`),
    /// so a load error surfaces at [`BackgroundCleaner::finish`].
    pub fn spawn<C, F>(load: F, out: &Path) -> BackgroundCleaner
    where
        C: MapCleaner,
        F: FnOnce() -> Result<C, String> + Send + 'static,
    {
        let (tx, rx) = mpsc::sync_channel::<Option<Snapshot>>(1);
        let out = out.to_path_buf();
        let handle = std::thread::spawn(move || {
            let cleaner = load().map_err(CleaningError::Load)?;
            let mut last = None;
            while let Ok(Some((grid, time))) = rx.recv() {
                let clean = cleaner.clean(&grid, time.as_ref());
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

#[cfg(test)]
mod tests {
    use super::*;
    use ogm::{Cell, GridMeta, Pose2};

    /// Marks every cell occupied: a cleaner whose output cannot be mistaken for its input.
    struct AllWalls;

    impl MapCleaner for AllWalls {
        fn clean(&self, grid: &TrinaryGrid, _: Option<&ProbGrid>) -> TrinaryGrid {
            let mut g = grid.clone();
            g.data_mut().fill(Cell::Occupied);
            g
        }
    }

    fn grid() -> TrinaryGrid {
        TrinaryGrid::new(GridMeta::new(8, 6, 0.05, Pose2::default()), Cell::Free)
    }

    #[test]
    fn the_final_snapshot_is_cleaned_and_written() {
        let dir = tempfile::tempdir().unwrap();
        let bg = BackgroundCleaner::spawn(|| Ok(AllWalls), dir.path());
        bg.offer((grid(), None));
        let clean = bg.finish((grid(), None)).unwrap().unwrap();
        assert!(clean.data().iter().all(|&c| c == Cell::Occupied));
        let written = ogm::io::load_map(dir.path().join("map_clean.yaml"))
            .unwrap()
            .to_trinary();
        assert_eq!((written.width(), written.height()), (8, 6));
        assert!(written.data().iter().all(|&c| c == Cell::Occupied));
        assert!(dir.path().join("map_clean.png").is_file());
    }

    #[test]
    fn a_load_error_surfaces_at_finish() {
        let dir = tempfile::tempdir().unwrap();
        let bg = BackgroundCleaner::spawn(
            || Err::<AllWalls, _>("models/x.bpk: no such file".into()),
            dir.path(),
        );
        let e = bg.finish((grid(), None)).unwrap_err().to_string();
        assert!(e.contains("models/x.bpk"), "{e}");
        assert!(!dir.path().join("map_clean.yaml").exists());
    }
}
