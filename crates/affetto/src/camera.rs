//! Camera sources for the end-effector pixel: a UDP stream of `x y r [depth_mm]` lines from a
//! tracking program, or a text file a tracker appends such lines to (comma or whitespace
//! separated). The newest detection younger than `max_age_ms` is the current one.

use std::io::{Read as _, Seek as _, SeekFrom};
use std::net::UdpSocket;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use purkinje_core::Pixel;

use crate::config::{CameraConfig, CameraKind, ConfigError};
use crate::receiver::{bind_udp, catch_panic, lock};

/// One detection from a tracker line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// Ball centre, px (`None`: the tracker reported the ball as not seen).
    pub pixel: Option<Pixel>,
    /// Depth, mm, when the line carried one.
    pub depth_mm: Option<f64>,
}

/// Parses one tracker line `x y [r [depth_mm]]` (comma or whitespace separated). `None` when
/// the line is not numeric (e.g. a CSV header). A line with `r ≤ 0` or a non-finite
/// coordinate is a "not seen" detection.
pub fn parse_camera_line(line: &str) -> Option<Detection> {
    let fields: Vec<f64> = line
        .split(|c: char| c == ',' || c.is_ascii_whitespace())
        .filter(|f| !f.is_empty())
        .map(str::parse::<f64>)
        .collect::<Result<_, _>>()
        .ok()?;
    if fields.len() < 2 || fields.len() > 4 {
        return None;
    }
    let (x, y) = (fields[0], fields[1]);
    let r = fields.get(2).copied().unwrap_or(1.0);
    let depth_mm = fields.get(3).copied().filter(|d| d.is_finite() && *d > 0.0);
    let seen = x.is_finite() && y.is_finite() && x.abs() < 1e6 && y.abs() < 1e6 && r > 0.0;
    Some(Detection { pixel: seen.then_some(Pixel::new(x, y)), depth_mm: depth_mm.filter(|_| seen) })
}

/// A running camera source.
#[derive(Debug)]
pub(crate) struct CameraFeed {
    latest: Arc<Mutex<Option<(Detection, Instant)>>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    max_age: Duration,
    /// The camera thread's panic message, if it panicked (a bug).
    panic: Arc<Mutex<Option<String>>>,
}

impl CameraFeed {
    /// Starts the configured source (`None` for no camera). Binds/open errors are returned.
    pub fn start(config: &CameraConfig) -> Result<Option<Self>, ConfigError> {
        let latest = Arc::new(Mutex::new(None));
        let stop = Arc::new(AtomicBool::new(false));
        let panic = Arc::new(Mutex::new(None));
        let guarded = |body: Box<dyn FnOnce() + Send>| {
            let panic = Arc::clone(&panic);
            move || {
                if let Some(message) = catch_panic(body) {
                    *lock(&panic) = Some(message);
                }
            }
        };
        let thread = match (config.kind, &config.listen, &config.path) {
            (CameraKind::None, ..) => return Ok(None),
            (CameraKind::Udp, None, _) => {
                return Err(ConfigError::Missing { field: "camera.listen", kind: "udp" });
            }
            (CameraKind::Csv, _, None) => {
                return Err(ConfigError::Missing { field: "camera.path", kind: "csv" });
            }
            (CameraKind::Udp, Some(listen), _) => {
                let addr = crate::config::resolve_addr("camera.listen", listen)?;
                let socket = bind_udp("the camera socket", addr)?;
                let (latest, stop) = (Arc::clone(&latest), Arc::clone(&stop));
                std::thread::Builder::new()
                    .name("affetto-camera".into())
                    .spawn(guarded(Box::new(move || udp_loop(&socket, &latest, &stop))))
            }
            (CameraKind::Csv, _, Some(path)) => {
                let (latest, stop, path) = (Arc::clone(&latest), Arc::clone(&stop), path.clone());
                std::thread::Builder::new()
                    .name("affetto-camera".into())
                    .spawn(guarded(Box::new(move || file_loop(&path, &latest, &stop))))
            }
        };
        let thread = thread.map_err(|source| ConfigError::Thread { what: "camera", source })?;
        Ok(Some(Self {
            latest,
            stop,
            thread: Some(thread),
            max_age: Duration::from_millis(config.max_age_ms),
            panic,
        }))
    }

    /// The camera thread's panic message, once it panicked.
    pub fn panicked(&self) -> Option<String> {
        lock(&self.panic).clone()
    }

    /// The newest detection if younger than `max_age_ms`.
    pub fn current(&self) -> Option<Detection> {
        let l = lock(&self.latest);
        l.as_ref().filter(|(_, t)| t.elapsed() <= self.max_age).map(|(d, _)| *d)
    }
}

impl Drop for CameraFeed {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn udp_loop(socket: &UdpSocket, latest: &Mutex<Option<(Detection, Instant)>>, stop: &AtomicBool) {
    let _ = socket.set_read_timeout(Some(Duration::from_millis(20)));
    let mut buf = vec![0u8; 2048];
    while !stop.load(Ordering::Relaxed) {
        let Ok((n, _)) = socket.recv_from(&mut buf) else { continue };
        let Ok(text) = std::str::from_utf8(&buf[..n]) else { continue };
        if let Some(d) = text.lines().rev().find_map(parse_camera_line) {
            *lock(latest) = Some((d, Instant::now()));
        }
    }
}

fn file_loop(path: &PathBuf, latest: &Mutex<Option<(Detection, Instant)>>, stop: &AtomicBool) {
    let mut offset: u64 = 0;
    let mut partial = String::new();
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(5));
        let Ok(mut f) = std::fs::File::open(path) else { continue };
        let Ok(len) = f.metadata().map(|m| m.len()) else { continue };
        if len < offset {
            // truncated / rotated: start over
            offset = 0;
            partial.clear();
        }
        if len == offset || f.seek(SeekFrom::Start(offset)).is_err() {
            continue;
        }
        let mut bytes = Vec::new();
        if f.read_to_end(&mut bytes).is_err() {
            continue;
        }
        offset += bytes.len() as u64;
        partial.push_str(&String::from_utf8_lossy(&bytes));
        let Some(end) = partial.rfind('\n') else { continue };
        let complete: String = partial.drain(..=end).collect();
        if let Some(d) = complete.lines().rev().find_map(parse_camera_line) {
            *lock(latest) = Some((d, Instant::now()));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_lines_parse() {
        let d = parse_camera_line("320.5 240 12").unwrap();
        assert_eq!(d.pixel, Some(Pixel::new(320.5, 240.0)));
        let d = parse_camera_line("1,2,3,1500").unwrap();
        assert_eq!(d.depth_mm, Some(1500.0));
        assert_eq!(parse_camera_line("nan nan 0").unwrap().pixel, None);
        assert_eq!(parse_camera_line("10 10 0").unwrap().pixel, None);
        assert!(parse_camera_line("x,y,r").is_none());
        assert!(parse_camera_line("").is_none());
        assert!(parse_camera_line("1").is_none());
    }

    #[test]
    fn appended_file_gives_the_newest_complete_line() {
        use std::io::Write as _;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("track.csv");
        std::fs::write(&path, "x,y,r\n").unwrap();
        let feed =
            CameraFeed::start(&CameraConfig { max_age_ms: 5000, ..CameraConfig::csv(&path) })
                .unwrap()
                .unwrap();
        let mut f = std::fs::OpenOptions::new().append(true).open(&path).unwrap();
        writeln!(f, "10,20,5").unwrap();
        write!(f, "30,40,5\n50,").unwrap(); // last line incomplete
        f.flush().unwrap();
        let start = Instant::now();
        while feed.current().and_then(|d| d.pixel) != Some(Pixel::new(30.0, 40.0)) {
            assert!(start.elapsed() < Duration::from_secs(2), "{:?}", feed.current());
            std::thread::sleep(Duration::from_millis(5));
        }
        writeln!(f, "60,5").unwrap();
        f.flush().unwrap();
        while feed.current().and_then(|d| d.pixel) != Some(Pixel::new(50.0, 60.0)) {
            assert!(start.elapsed() < Duration::from_secs(2), "{:?}", feed.current());
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}
