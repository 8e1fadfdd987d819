//! The files `evshutter bench` leaves in its output folder: the plot, every row as CSV, the
//! summary as JSON, and the simulated sequences. One place names them, so the command that
//! writes them and the scripts that read them agree.
use std::path::{Path, PathBuf};

use super::{csv, plot, BenchRow, BenchSummary, SuiteError};
use crate::image::io::save_png;
use crate::image::Transfer;

/// A benchmark's output folder.
#[derive(Clone, Debug)]
pub struct BenchFolder {
    dir: PathBuf,
}

impl BenchFolder {
    /// Creates `dir` (and its parents) if it is not there.
    pub fn create(dir: &Path) -> Result<Self, SuiteError> {
        std::fs::create_dir_all(dir).map_err(crate::file_io::FileIoError::at("creating", dir))?;
        Ok(Self {
            dir: dir.to_path_buf(),
        })
    }

    /// Where [`super::run`] simulates the scenes (one sequence folder each).
    pub fn sequences(&self) -> PathBuf {
        self.dir.join("sequences")
    }

    /// The run-time-against-PSNR plot.
    pub fn plot(&self) -> PathBuf {
        self.dir.join("runtime_psnr.png")
    }

    /// Every row ([`csv`]).
    pub fn rows(&self) -> PathBuf {
        self.dir.join("bench.csv")
    }

    /// The means over scenes as JSON.
    pub fn summary(&self) -> PathBuf {
        self.dir.join("summary.json")
    }

    /// Writes the plot, the rows and the summary.
    pub fn write(&self, rows: &[BenchRow], summary: &[BenchSummary]) -> Result<(), SuiteError> {
        let figure = plot::runtime_psnr(summary).map_err(SuiteError::Plot)?;
        save_png(&self.plot(), &figure, 8, Transfer::Linear)?;
        write(&self.rows(), csv(rows))?;
        let json = serde_json::to_string_pretty(summary).map_err(SuiteError::Json)?;
        write(&self.summary(), json)
    }
}

fn write(path: &Path, text: String) -> Result<(), SuiteError> {
    std::fs::write(path, text).map_err(crate::file_io::FileIoError::at("writing", path))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::suite::{settings, summarise, Events};

    #[test]
    fn the_plot_rows_and_summary_are_written() {
        let dir = tempfile::tempdir().unwrap();
        let folder = BenchFolder::create(&dir.path().join("out")).unwrap();
        let rows: Vec<BenchRow> = settings(true)
            .into_iter()
            .enumerate()
            .map(|(i, setting)| BenchRow {
                scene: "demo".into(),
                events: Events::Noisy,
                setting,
                label: setting.label(),
                psnr_db: 20.0 + i as f64,
                ssim: 0.8,
                gain_db: i as f64,
                runtime_ms: 1.0 + i as f64,
                cpu_ms: 2.0,
                tiles_skipped: 0,
                tiles_fallback: 0,
                tiles: 4,
                seed: Some(1),
            })
            .collect();
        let summary = summarise(&rows);
        folder.write(&rows, &summary).unwrap();
        let csv = std::fs::read_to_string(folder.rows()).unwrap();
        assert_eq!(csv.lines().count(), rows.len() + 1);
        assert!(csv.starts_with("scene,events,input,method,"), "{csv}");
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(folder.summary()).unwrap()).unwrap();
        assert_eq!(json.as_array().map(Vec::len), Some(summary.len()));
        assert!(std::fs::metadata(folder.plot()).unwrap().len() > 1000);
        assert_eq!(folder.sequences(), dir.path().join("out/sequences"));
    }
}
