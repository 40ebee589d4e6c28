//! Reading the server's MCAP recordings back as columns: one table per channel, one row per
//! message, one `f64` column per number (or boolean) and one text column per string in the JSON
//! message (nested names joined with `.`, array elements as `name[i]`), plus the file's metadata
//! records.
//!
//! A file whose writer died or is still writing (no DataEnd and summary; a provisional footer, or
//! cut anywhere) is read up to its last complete chunk and marked [`Log::truncated`].

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use thiserror::Error;

/// Why a log could not be read.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum LogError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not MCAP.
    #[error("{path} is not an MCAP file: {reason}")]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        reason: String,
    },
    /// A message is not the JSON this server writes.
    #[error("{path}: a message on `{topic}` is not JSON: {reason}")]
    BadMessage {
        /// The file.
        path: PathBuf,
        /// The channel.
        topic: String,
        /// What the parser said.
        reason: String,
    },
}

/// One channel as a table.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChannelTable {
    /// Log time of every message, ns.
    pub log_time: Vec<u64>,
    /// Columns in order of first appearance; each as long as `log_time` (NaN where a message
    /// lacks the field).
    pub columns: Vec<(String, Vec<f64>)>,
    /// Text columns (JSON strings: mode and status names, frame ids, joint names), named the
    /// same way; `None` where a message lacks the field.
    pub text: Vec<(String, Vec<Option<String>>)>,
    index: HashMap<String, usize>,
    text_index: HashMap<String, usize>,
}

impl ChannelTable {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.log_time.len()
    }

    /// Whether the channel has no messages.
    pub fn is_empty(&self) -> bool {
        self.log_time.is_empty()
    }

    /// The column called `name`.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.index.get(name).map(|&i| self.columns[i].1.as_slice())
    }

    /// The text column called `name`.
    pub fn text_column(&self, name: &str) -> Option<&[Option<String>]> {
        self.text_index
            .get(name)
            .map(|&i| self.text[i].1.as_slice())
    }

    fn push(&mut self, log_time: u64, value: &serde_json::Value) {
        let row = self.log_time.len();
        self.log_time.push(log_time);
        let mut fields = Vec::new();
        let mut texts = Vec::new();
        flatten("", value, &mut fields, &mut texts);
        for (name, v) in texts {
            let i = match self.text_index.get(&name) {
                Some(&i) => i,
                None => {
                    self.text.push((name.clone(), vec![None; row]));
                    self.text_index.insert(name, self.text.len() - 1);
                    self.text.len() - 1
                }
            };
            let col = &mut self.text[i].1;
            if col.len() == row {
                col.push(Some(v));
            }
        }
        for (_, col) in &mut self.text {
            if col.len() == row {
                col.push(None);
            }
        }
        for (name, v) in fields {
            let i = match self.index.get(&name) {
                Some(&i) => i,
                None => {
                    self.columns.push((name.clone(), vec![f64::NAN; row]));
                    self.index.insert(name, self.columns.len() - 1);
                    self.columns.len() - 1
                }
            };
            let col = &mut self.columns[i].1;
            // A field repeated within one message keeps its first value.
            if col.len() == row {
                col.push(v);
            }
        }
        for (_, col) in &mut self.columns {
            if col.len() == row {
                col.push(f64::NAN);
            }
        }
    }
}

fn flatten(
    prefix: &str,
    value: &serde_json::Value,
    out: &mut Vec<(String, f64)>,
    texts: &mut Vec<(String, String)>,
) {
    use serde_json::Value;
    match value {
        Value::Number(n) => out.push((prefix.to_owned(), n.as_f64().unwrap_or(f64::NAN))),
        Value::Bool(b) => out.push((prefix.to_owned(), f64::from(u8::from(*b)))),
        Value::String(text) => texts.push((prefix.to_owned(), text.clone())),
        Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                flatten(&format!("{prefix}[{i}]"), item, out, texts);
            }
        }
        Value::Object(map) => {
            for (k, v) in map {
                let name = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&name, v, out, texts);
            }
        }
        Value::Null => {}
    }
}

/// A recording, read.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Log {
    /// Tables by topic (`/input`, `/state`, `/feedback`, `/tf`, `/robot_description`).
    pub channels: BTreeMap<String, ChannelTable>,
    /// Metadata records by name (`robot_description`, `selfmotion.session`, …).
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Whether the file ended early (the writer did not finish it).
    pub truncated: bool,
}

impl Log {
    /// The wall clock at session time 0, ns since the Unix epoch, from the
    /// [`RECORDING_METADATA`](super::writer::RECORDING_METADATA) record (0 for recordings whose
    /// log time is the session time).
    pub fn start_time_unix_ns(&self) -> u64 {
        self.metadata
            .get(super::writer::RECORDING_METADATA)
            .and_then(|m| m.get("start_time_unix_ns"))
            .and_then(|v| v.parse().ok())
            .unwrap_or(0)
    }

    /// Session time of a log time, s.
    pub fn session_time(&self, log_time: u64) -> f64 {
        log_time.saturating_sub(self.start_time_unix_ns()) as f64 * 1e-9
    }
}

/// Reads a recording; `topics` limits which channels are decoded (all when empty).
pub fn read_log(path: &Path, topics: &[&str]) -> Result<Log, LogError> {
    let buf = std::fs::read(path).map_err(|source| LogError::Io {
        path: path.to_owned(),
        source,
    })?;
    let not_mcap = |e: mcap::McapError| LogError::NotMcap {
        path: path.to_owned(),
        reason: e.to_string(),
    };
    if !buf.starts_with(mcap::MAGIC) {
        return Err(LogError::NotMcap {
            path: path.to_owned(),
            reason: "no MCAP magic at the start".into(),
        });
    }
    // A finished file has a DataEnd record before its summary and ends with the magic; one cut
    // short, or still being written (it ends with a provisional summary-less footer), has no
    // DataEnd, and one with anything after its end is damaged.
    let ends_well = buf.ends_with(mcap::MAGIC);
    let mut log = Log {
        truncated: true,
        ..Log::default()
    };
    let options = mcap::read::Options::IgnoreEndMagic.into();
    for record in mcap::read::LinearReader::new_with_options(&buf, options).map_err(not_mcap)? {
        match record {
            Ok(mcap::records::Record::Metadata(m)) => {
                log.metadata.insert(m.name, m.metadata);
            }
            Ok(mcap::records::Record::DataEnd(_)) => {
                log.truncated = !ends_well;
                break;
            }
            Ok(_) => {}
            Err(_) => {
                log.truncated = true;
                break;
            }
        }
    }
    for message in mcap::MessageStream::new_with_options(&buf, options).map_err(not_mcap)? {
        let message = match message {
            Ok(m) => m,
            Err(_) => {
                log.truncated = true;
                break;
            }
        };
        let topic = message.channel.topic.as_str();
        if !topics.is_empty() && !topics.contains(&topic) {
            continue;
        }
        let value: serde_json::Value =
            serde_json::from_slice(&message.data).map_err(|e| LogError::BadMessage {
                path: path.to_owned(),
                topic: topic.to_owned(),
                reason: e.to_string(),
            })?;
        log.channels
            .entry(topic.to_owned())
            .or_default()
            .push(message.log_time, &value);
    }
    Ok(log)
}
