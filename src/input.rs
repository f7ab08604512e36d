//! Reading input files (vehicle TOML, cycle and loss-map CSV, fault TOML, problem JSON): one
//! size limit and one UTF-8 check for all of them, each error naming the file (and the line
//! of an invalid byte).

use crate::error::{Error, Result};
use std::io::Read;
use std::path::Path;

/// Largest input file read, bytes (64 MiB: a week-long 1 Hz cycle is about 10 MiB). Reading
/// stops there, so `/dev/zero` or a mistaken multi-gigabyte file is an error, not a hang.
pub const MAX_INPUT_BYTES: u64 = 64 << 20;

/// The text of `path`, at most [`MAX_INPUT_BYTES`], valid UTF-8.
pub fn read_text(path: &Path) -> Result<String> {
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut bytes = Vec::new();
    f.take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(Error::Parse {
            file: path.display().to_string(),
            message: format!(
                "larger than {} MiB: not an input file brakeblend reads",
                MAX_INPUT_BYTES >> 20
            ),
        });
    }
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        Error::Parse {
            file: path.display().to_string(),
            message: format!("line {line}: not UTF-8 text (invalid byte at offset {at})"),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn invalid_utf8_names_the_line_and_a_huge_file_is_refused() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("c.csv");
        std::fs::write(&p, b"time_s,speed_kmh\n0,0\n1,\xff\n").unwrap();
        let e = read_text(&p).unwrap_err().to_string();
        assert!(
            e.contains("c.csv") && e.contains("line 3") && e.contains("UTF-8"),
            "{e}"
        );
        std::fs::write(&p, "ok\n").unwrap();
        assert_eq!(read_text(&p).unwrap(), "ok\n");
        if Path::new("/dev/zero").exists() {
            let e = read_text(Path::new("/dev/zero")).unwrap_err().to_string();
            assert!(e.contains("/dev/zero") && e.contains("64 MiB"), "{e}");
        }
    }
}
