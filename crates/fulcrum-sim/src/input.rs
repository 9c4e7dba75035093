//! Reading an input file whole, bounded by what is asked: at most a cap of bytes, counted as they
//! are read (a device such as `/dev/zero` reports a size of 0 and never ends), and a pipe that
//! nobody writes to waited for [`PIPE_WAIT`], never for ever. Every file a command reads whole —
//! a scene, a URDF, a replayed hand, a sweep's values, a baseline, a table to plot — goes through
//! [`read_bytes`] or [`read_text`]; the messages name no path (the caller's error names the file
//! and the field).

use std::io::Read;
use std::path::Path;
use std::time::{Duration, Instant};

/// How long a pipe (a FIFO, `<(…)` in a shell) may keep the reader waiting for its next bytes.
pub const PIPE_WAIT: Duration = Duration::from_secs(10);

/// The cap of a text input (a scene, a URDF, a sweep's values file, a baseline), bytes.
pub const TEXT_CAP: u64 = 16 << 20;

/// The cap of a table (a hand's recording, a CSV to plot), bytes: a million rows of a wide table.
pub const TABLE_CAP: u64 = 256 << 20;

/// The file's bytes, at most `cap` of them: a folder, a socket, a file larger than the cap or a
/// pipe silent for [`PIPE_WAIT`] is refused, saying which.
pub fn read_bytes(path: &Path, cap: u64) -> Result<Vec<u8>, String> {
    let meta = std::fs::metadata(path).map_err(|e| e.to_string())?;
    let kind = meta.file_type();
    if kind.is_dir() {
        return Err("is a folder, not a file".into());
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt as _;
        if kind.is_socket() {
            return Err("is a socket, not a file".into());
        }
        if kind.is_fifo() {
            return read_pipe(path, cap, PIPE_WAIT);
        }
    }
    let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let mut bytes = Vec::with_capacity(meta.len().min(cap) as usize);
    file.take(cap + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| format!("cannot be read: {e}"))?;
    within(bytes, cap)
}

/// [`read_bytes`] as UTF-8 text.
pub fn read_text(path: &Path, cap: u64) -> Result<String, String> {
    String::from_utf8(read_bytes(path, cap)?)
        .map_err(|e| format!("is not UTF-8 text (byte {})", e.utf8_error().valid_up_to()))
}

fn within(bytes: Vec<u8>, cap: u64) -> Result<Vec<u8>, String> {
    if bytes.len() as u64 > cap {
        let size = if cap >= 1 << 20 && cap.is_multiple_of(1 << 20) {
            format!("{} MiB", cap >> 20)
        } else {
            format!("{cap} bytes")
        };
        Err(format!(
            "is over {size}: at most that much is read (is it a device, or a stream that never ends?)"
        ))
    } else {
        Ok(bytes)
    }
}

/// A pipe, read without blocking: each wait for more bytes (or for a writer at all) is at most
/// `wait`; the end is its writer closing it.
#[cfg(unix)]
fn read_pipe(path: &Path, cap: u64, wait: Duration) -> Result<Vec<u8>, String> {
    use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
    use std::os::fd::AsFd as _;
    use std::os::unix::fs::OpenOptionsExt as _;
    // Opening a FIFO for reading blocks until a writer opens it, unless non-blocking.
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(nix::fcntl::OFlag::O_NONBLOCK.bits())
        .open(path)
        .map_err(|e| e.to_string())?;
    let mut bytes = Vec::new();
    let mut chunk = [0u8; 64 * 1024];
    // Until a writer has written once, a read of a FIFO that never had one says "end" at once.
    let mut heard = false;
    let silent = |heard: bool| {
        format!(
            "is a pipe that nobody {} for {} s",
            if heard { "wrote more to" } else { "wrote to" },
            wait.as_secs_f64()
        )
    };
    let mut deadline = Instant::now() + wait;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(silent(heard));
        }
        let mut fds = [PollFd::new(file.as_fd(), PollFlags::POLLIN)];
        let ready = poll(
            &mut fds,
            PollTimeout::try_from(left).unwrap_or(PollTimeout::MAX),
        )
        .map_err(|e| format!("cannot be read: {e}"))?;
        if ready == 0 {
            return Err(silent(heard));
        }
        match file.read(&mut chunk) {
            Ok(0) if heard => return within(bytes, cap),
            // No writer yet (a hang-up before any data): wait out what is left of the time.
            Ok(0) => std::thread::sleep(left.min(Duration::from_millis(20))),
            Ok(n) => {
                heard = true;
                deadline = Instant::now() + wait;
                bytes.extend_from_slice(&chunk[..n]);
                if bytes.len() as u64 > cap {
                    return within(bytes, cap);
                }
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::Interrupted
                ) => {}
            Err(e) => return Err(format!("cannot be read: {e}")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_is_read_whole_within_its_cap_and_refused_beyond_it() {
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("a.csv");
        std::fs::write(&p, "x,y\n1,2\n").expect("writes");
        assert_eq!(read_text(&p, 64).expect("reads"), "x,y\n1,2\n");
        let e = read_text(&p, 4).expect_err("over the cap");
        assert!(e.contains("over 4 bytes"), "{e}");
        let e = read_text(dir.path(), 64).expect_err("a folder");
        assert!(e.contains("folder"), "{e}");
    }

    #[cfg(unix)]
    #[test]
    fn a_device_that_never_ends_is_cut_at_the_cap() {
        // A character device of this test's own: a FIFO would be a pipe; /dev/zero is read
        // only (never written), as the tool reads a user's input.
        let e = read_bytes(Path::new("/dev/zero"), 1 << 20).expect_err("capped");
        assert!(e.contains("over 1 MiB"), "{e}");
    }

    #[cfg(unix)]
    #[test]
    fn a_pipe_is_read_to_its_writers_end() {
        let dir = tempfile::tempdir().expect("tmp");
        let fifo = dir.path().join("in.fifo");
        nix::unistd::mkfifo(&fifo, nix::sys::stat::Mode::S_IRWXU).expect("mkfifo");
        let writer = {
            let fifo = fifo.clone();
            std::thread::spawn(move || {
                std::thread::sleep(Duration::from_millis(50));
                std::fs::write(&fifo, "t,x\n0,1\n").expect("writes");
            })
        };
        assert_eq!(read_text(&fifo, 1024).expect("reads"), "t,x\n0,1\n");
        writer.join().expect("joins");
        // Nobody writing: refused after the wait, not a hang.
        let e = read_pipe(&fifo, 1024, Duration::from_millis(200)).expect_err("no writer");
        assert!(e.contains("nobody wrote to"), "{e}");
    }
}
