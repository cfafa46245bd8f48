//! Where a recording's bytes come from: a file named by its path (read again when more
//! of its columns are wanted), standard input (read once), or bytes already in memory
//! with the file name they came under (a page's dropped file, a Python buffer).
//!
//! Every reader of [`crate::input`] takes a [`Source`], so a caller holding bytes gets
//! what a caller holding a path gets: every column, every magnetometer, a flight log
//! unwrapped.

use crate::Error;
use std::io::Read;
use std::sync::Arc;

/// The origin of a recording's bytes.
#[derive(Debug, Clone)]
pub enum Source {
    /// A file, by its path.
    File(String),
    /// Standard input: read once, so nothing more can be taken from it afterwards.
    Stdin,
    /// Bytes held in memory; `name` is what messages call them, and its extension is
    /// not needed (flight logs are told by their first bytes).
    Bytes { name: String, bytes: Arc<[u8]> },
}

impl Source {
    /// The source a command-line argument names: `-` is standard input.
    pub fn from_arg(path: &str) -> Source {
        match path {
            "-" => Source::Stdin,
            p => Source::File(p.to_string()),
        }
    }

    /// Bytes under a name.
    pub fn bytes(name: &str, bytes: impl Into<Arc<[u8]>>) -> Source {
        Source::Bytes { name: name.to_string(), bytes: bytes.into() }
    }

    /// What messages call it: the path, `<stdin>`, or the bytes' name.
    pub fn name(&self) -> String {
        match self {
            Source::File(p) => p.clone(),
            Source::Stdin => "<stdin>".to_string(),
            Source::Bytes { name, .. } => name.clone(),
        }
    }

    /// Standard input, which cannot be read a second time.
    pub fn is_stdin(&self) -> bool {
        matches!(self, Source::Stdin)
    }

    /// The whole text, a flight log's table when the bytes are a flight log
    /// ([`crate::logs`]); for the commands that write rows back and for reading more
    /// columns.
    pub fn text(&self) -> Result<Vec<u8>, Error> {
        let source = self.name();
        let mut owned = Vec::new();
        let bytes: &[u8] = match self {
            Source::Bytes { bytes, .. } => bytes,
            Source::File(p) => {
                std::fs::File::open(p)
                    .and_then(|mut f| f.read_to_end(&mut owned))
                    .map_err(|e| Error::input(&source, None, io_reason(&e)))?;
                &owned
            }
            Source::Stdin => {
                std::io::stdin()
                    .lock()
                    .read_to_end(&mut owned)
                    .map_err(|e| Error::input(&source, None, io_reason(&e)))?;
                &owned
            }
        };
        match crate::logs::kind(bytes) {
            Some(kind) => Ok(crate::logs::table(bytes, kind, &source)?.text.into_bytes()),
            None if owned.is_empty() => Ok(bytes.to_vec()),
            None => Ok(owned),
        }
    }
}

/// An I/O error in a user's words.
pub(crate) fn io_reason(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "no such file".to_string(),
        std::io::ErrorKind::PermissionDenied => "permission denied".to_string(),
        _ => e.to_string(),
    }
}
