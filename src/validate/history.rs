//! `--history FILE`: one CSV row per validation run (date, commit, engine,
//! adapter, then every metric as `case/metric`), so the report can plot each
//! metric's trend. A file whose header names other metrics is refused rather
//! than silently misaligned.

use std::io::Write;
use std::path::Path;

use super::Summary;
use crate::error::{Error, InputError, Location, Result};

const FIXED: [&str; 4] = ["date", "commit", "engine", "adapter"];

fn header(summary: &Summary) -> Vec<String> {
    FIXED
        .iter()
        .map(|s| s.to_string())
        .chain(
            summary
                .results
                .iter()
                .map(|r| format!("{}/{}", r.case, r.metric)),
        )
        .collect()
}

/// Appends the run; creates the file with its header when absent.
pub fn append(file: &Path, summary: &Summary) -> Result<()> {
    let header = header(summary);
    let exists = file.exists();
    if exists {
        let previous = read(file)?;
        if previous.header != header {
            return Err(Error::Input(InputError::new(
                file,
                Location::Line(1),
                "its columns are not this run's metrics (another suite, or thresholds.toml changed)",
                "give a new --history file for this set of metrics",
            )));
        }
    }
    let mut row: Vec<String> = vec![
        summary.date.clone(),
        summary.commit.clone(),
        summary.engine.clone(),
        summary.device.replace(',', ";"),
    ];
    row.extend(
        summary
            .results
            .iter()
            .map(|r| r.talus.map_or(String::new(), |v| v.to_string())),
    );
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(file)
        .map_err(|e| Error::io(file, e))?;
    let mut text = String::new();
    if !exists {
        text.push_str(&header.join(","));
        text.push('\n');
    }
    text.push_str(&row.join(","));
    text.push('\n');
    // One write of whole lines: an interrupted run leaves the rows before it.
    f.write_all(text.as_bytes()).map_err(|e| Error::io(file, e))
}

pub struct History {
    pub header: Vec<String>,
    /// Per row: the fixed columns, then the metric values (None if empty).
    pub rows: Vec<(Vec<String>, Vec<Option<f64>>)>,
}

impl History {
    /// The values of column `name` (`case/metric`) in row order.
    pub fn series(&self, name: &str) -> Vec<Option<f64>> {
        match self.header.iter().position(|h| h == name) {
            Some(k) if k >= FIXED.len() => {
                self.rows.iter().map(|(_, v)| v[k - FIXED.len()]).collect()
            }
            _ => Vec::new(),
        }
    }
}

pub fn read(file: &Path) -> Result<History> {
    let text = std::fs::read_to_string(file).map_err(|e| Error::io(file, e))?;
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap_or_default()
        .split(',')
        .map(String::from)
        .collect();
    if header.len() < FIXED.len() || header[..FIXED.len()] != FIXED.map(String::from) {
        return Err(Error::Input(InputError::line(
            file,
            1,
            "not a talus history file",
            "give a new --history file",
        )));
    }
    let mut rows = Vec::new();
    for (k, line) in lines.enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != header.len() {
            return Err(Error::Input(InputError::line(
                file,
                k as u64 + 2,
                format!("{} fields, the header has {}", fields.len(), header.len()),
                "repair or remove the line",
            )));
        }
        let values = fields[FIXED.len()..]
            .iter()
            .map(|f| f.parse().ok())
            .collect();
        rows.push((
            fields[..FIXED.len()]
                .iter()
                .map(|s| s.to_string())
                .collect(),
            values,
        ));
    }
    Ok(History { header, rows })
}
