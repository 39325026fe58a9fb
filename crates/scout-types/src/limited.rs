//! Reading input from outside (config, world, capture and log files, standard input) with a
//! bound, so that a file that never ends (`/dev/zero`, a FIFO fed forever) or a huge one is
//! refused with a message instead of filling the memory.
//!
//! Two ways in:
//! - whole files: [`read_limited`] / [`read_string_limited`] read at most `limit + 1` bytes
//!   (`Read::take`), so the size is checked on what was read, not on what the file system
//!   says (a FIFO or `/proc` file has no size);
//! - streams read line by line: [`LineLimited`] wraps any reader and fails as soon as one
//!   line grows past its limit, without reading the rest of it.
//!
//! [`open_file`] refuses a directory or a device by its name up front: on Linux opening a
//! directory succeeds and only the first read fails, with an `Is a directory` that names
//! nothing. FIFOs are allowed (`<(zcat log.gz)` is a FIFO); the limits bound them.

use std::fs::File;
use std::io::{self, Read};
use std::path::{Path, PathBuf};

/// Why outside input was refused. Every message names the file (or `standard input`).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum InputError {
    /// The path names something that is not a file.
    #[error("{what} {}: is {kind}, not a file", path.display())]
    NotAFile {
        what: &'static str,
        path: PathBuf,
        kind: &'static str,
    },
    /// The file holds more than its limit.
    #[error(
        "{what} {}: larger than {} (the limit for a {what}){}",
        path.display(), show_bytes(*limit), raise.map(|r| format!("; {r}")).unwrap_or_default()
    )]
    TooLarge {
        what: &'static str,
        path: PathBuf,
        limit: u64,
        /// How to raise the limit, when it can be raised.
        raise: Option<&'static str>,
    },
    /// One line is longer than the limit: not a file of lines, or corrupt.
    #[error(
        "{}:{line}: a line longer than {} without a newline; is this a text file of lines?",
        name, show_bytes(*limit)
    )]
    LineTooLong { name: String, line: u64, limit: u64 },
    /// A text file that is not UTF-8.
    #[error("{what} {}: not UTF-8 text (byte {offset})", path.display())]
    NotUtf8 {
        what: &'static str,
        path: PathBuf,
        offset: usize,
    },
    /// Opening or reading failed.
    #[error("cannot read {what} {}: {source}", path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: io::Error,
    },
}

/// `1 MiB`, `512 kiB`, `300 B`: limits are round powers of two, shown as such.
pub fn show_bytes(n: u64) -> String {
    const KIB: u64 = 1024;
    match n {
        n if n >= KIB * KIB && n % (KIB * KIB) == 0 => format!("{} MiB", n / (KIB * KIB)),
        n if n >= KIB && n % KIB == 0 => format!("{} kiB", n / KIB),
        n => format!("{n} bytes"),
    }
}

/// Opens `path` for reading, refusing a directory, a device or a socket by name. `what`
/// says what the file is for in messages ("config file", "world file").
pub fn open_file(path: &Path, what: &'static str) -> Result<File, InputError> {
    let io = |source| InputError::Io {
        what,
        path: path.to_owned(),
        source,
    };
    // `metadata` follows symlinks: a link to `/dev/zero` is a character device.
    let meta = std::fs::metadata(path).map_err(io)?;
    if let Some(kind) = not_a_file(&meta) {
        return Err(InputError::NotAFile {
            what,
            path: path.to_owned(),
            kind,
        });
    }
    File::open(path).map_err(io)
}

#[cfg(unix)]
fn not_a_file(meta: &std::fs::Metadata) -> Option<&'static str> {
    use std::os::unix::fs::FileTypeExt as _;
    let t = meta.file_type();
    if t.is_dir() {
        Some("a directory")
    } else if t.is_char_device() {
        Some("a character device")
    } else if t.is_block_device() {
        Some("a block device")
    } else if t.is_socket() {
        Some("a socket")
    } else {
        None
    }
}

#[cfg(not(unix))]
fn not_a_file(meta: &std::fs::Metadata) -> Option<&'static str> {
    meta.is_dir().then_some("a directory")
}

/// The bytes of `path`, at most `limit` of them (see the module documentation). `raise`
/// says how to allow more, where a user can.
pub fn read_limited(
    path: &Path,
    what: &'static str,
    limit: u64,
    raise: Option<&'static str>,
) -> Result<Vec<u8>, InputError> {
    let file = open_file(path, what)?;
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|source| InputError::Io {
            what,
            path: path.to_owned(),
            source,
        })?;
    if bytes.len() as u64 > limit {
        return Err(InputError::TooLarge {
            what,
            path: path.to_owned(),
            limit,
            raise,
        });
    }
    Ok(bytes)
}

/// [`read_limited`] for a text file.
pub fn read_string_limited(
    path: &Path,
    what: &'static str,
    limit: u64,
    raise: Option<&'static str>,
) -> Result<String, InputError> {
    let bytes = read_limited(path, what, limit, raise)?;
    String::from_utf8(bytes).map_err(|e| InputError::NotUtf8 {
        what,
        path: path.to_owned(),
        offset: e.utf8_error().valid_up_to(),
    })
}

/// A reader that fails with [`InputError::LineTooLong`] (inside an [`io::Error`] of kind
/// `InvalidData`) as soon as one line exceeds `limit` bytes, and names its input in every
/// read error. Put a `BufReader` around it to read lines.
#[derive(Debug)]
pub struct LineLimited<R> {
    inner: R,
    name: String,
    limit: u64,
    /// Bytes since the last newline.
    in_line: u64,
    /// 1-based number of the line being read.
    line: u64,
}

impl<R: Read> LineLimited<R> {
    /// `name` is the file's name (or `standard input`) as messages show it.
    pub fn new(inner: R, name: impl Into<String>, limit: u64) -> Self {
        Self {
            inner,
            name: name.into(),
            limit,
            in_line: 0,
            line: 1,
        }
    }

    /// The number of the line being read (1-based).
    pub fn line(&self) -> u64 {
        self.line
    }
}

impl<R: Read> Read for LineLimited<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = match self.inner.read(buf) {
            Ok(n) => n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => return Err(e),
            Err(e) => return Err(io::Error::new(e.kind(), format!("{}: {e}", self.name))),
        };
        for &b in &buf[..n] {
            if b == b'\n' {
                self.line += 1;
                self.in_line = 0;
            } else {
                self.in_line += 1;
                if self.in_line > self.limit {
                    return Err(io::Error::new(
                        io::ErrorKind::InvalidData,
                        InputError::LineTooLong {
                            name: self.name.clone(),
                            line: self.line,
                            limit: self.limit,
                        },
                    ));
                }
            }
        }
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{BufRead, BufReader};

    #[test]
    fn a_file_within_its_limit_is_read_whole() {
        let dir = tempdir();
        let p = dir.join("ok.txt");
        std::fs::write(&p, "12345").unwrap();
        assert_eq!(
            read_string_limited(&p, "test file", 5, None).unwrap(),
            "12345"
        );
    }

    #[test]
    fn one_byte_over_the_limit_is_refused_with_name_and_limit() {
        let dir = tempdir();
        let p = dir.join("big.txt");
        std::fs::write(&p, vec![b'x'; 2049]).unwrap();
        let e = read_limited(&p, "test file", 2048, Some("raise it with --max")).unwrap_err();
        let msg = e.to_string();
        assert!(
            matches!(e, InputError::TooLarge { limit: 2048, .. }),
            "{msg}"
        );
        assert!(msg.contains("big.txt") && msg.contains("2 kiB"), "{msg}");
        assert!(msg.ends_with("; raise it with --max"), "{msg}");
    }

    #[test]
    fn a_directory_is_refused_by_name() {
        let dir = tempdir();
        let e = read_limited(&dir, "config file", 10, None).unwrap_err();
        assert!(matches!(
            e,
            InputError::NotAFile {
                kind: "a directory",
                ..
            }
        ));
        assert!(e.to_string().contains(&dir.display().to_string()));
    }

    #[cfg(unix)]
    #[test]
    fn a_link_to_dev_zero_is_refused_without_reading() {
        let dir = tempdir();
        let p = dir.join("zero.toml");
        std::os::unix::fs::symlink("/dev/zero", &p).unwrap();
        let e = read_limited(&p, "config file", 1 << 20, None).unwrap_err();
        assert!(
            matches!(
                e,
                InputError::NotAFile {
                    kind: "a character device",
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn a_missing_file_names_itself() {
        let e = read_limited(Path::new("/nonexistent/x.toml"), "world file", 10, None).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("cannot read world file /nonexistent/x.toml")
        );
    }

    #[test]
    fn not_utf8_says_where() {
        let dir = tempdir();
        let p = dir.join("bin.txt");
        std::fs::write(&p, b"ab\xffcd").unwrap();
        let e = read_string_limited(&p, "test file", 100, None).unwrap_err();
        assert!(matches!(e, InputError::NotUtf8 { offset: 2, .. }), "{e}");
    }

    #[test]
    fn a_line_that_never_ends_is_refused_after_its_limit() {
        // An endless stream without newlines: refused after about `limit` bytes read.
        let endless = io::repeat(b'x');
        let mut r = BufReader::new(LineLimited::new(endless, "standard input", 1000));
        let mut line = Vec::new();
        let e = r.read_until(b'\n', &mut line).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidData);
        let inner = e.get_ref().and_then(|e| e.downcast_ref::<InputError>());
        assert!(
            matches!(
                inner,
                Some(InputError::LineTooLong {
                    line: 1,
                    limit: 1000,
                    ..
                })
            ),
            "{e}"
        );
        assert!(line.len() <= 1000 + 8192, "{} bytes held", line.len());
    }

    #[test]
    fn lines_within_the_limit_pass_and_are_counted() {
        let text = "abc\ndefg\n\nxyz";
        let mut r = BufReader::new(LineLimited::new(text.as_bytes(), "t", 4));
        let lines: Vec<String> = (&mut r).lines().map(Result::unwrap).collect();
        assert_eq!(lines, ["abc", "defg", "", "xyz"]);
        assert_eq!(r.get_ref().line(), 4);
        let mut r = BufReader::new(LineLimited::new("ab\nabcde\n".as_bytes(), "t", 4));
        let e = (&mut r).lines().find_map(Result::err).unwrap();
        assert!(
            e.to_string().starts_with("t:2: a line longer than 4 bytes"),
            "{e}"
        );
    }

    /// A fresh directory, removed when dropped.
    struct TempDir(PathBuf);

    impl std::ops::Deref for TempDir {
        type Target = Path;
        fn deref(&self) -> &Path {
            &self.0
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn tempdir() -> TempDir {
        use std::sync::atomic::{AtomicU32, Ordering};
        static N: AtomicU32 = AtomicU32::new(0);
        let d = std::env::temp_dir().join(format!(
            "scout-limited-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&d).unwrap();
        TempDir(d)
    }
}
