//! The DDS threads a node cannot live without.
//!
//! RustDDS runs a participant on two threads, its event loop and its discovery loop. If
//! either ever ends (an unrecoverable poll error, a panic), the process keeps running but
//! hears, sends or discovers nothing: a deaf node that looks alive, the worst state for a
//! robot's supervisor. The node therefore takes a census of these threads once the
//! participant is up and compares it every [`PERIOD`]; a thread that has gone is named,
//! and the node exits non-zero so a supervisor restarts it. Linux only (`/proc`).

use std::collections::BTreeMap;
use std::time::Duration;

/// How often the census is compared: a lost thread is noticed within this, well inside
/// the 1 s a supervisor is promised.
pub const PERIOD: Duration = Duration::from_millis(250);

/// The threads RustDDS names (the kernel keeps 15 bytes of a name).
const PREFIX: &str = "RustDDS";

/// The census taken when the participant was up: thread id → name.
#[derive(Debug, Clone)]
pub struct DdsWatch {
    threads: BTreeMap<u32, String>,
}

/// What a thread's truncated name stands for.
fn describe(name: &str) -> &'static str {
    if name.starts_with("RustDDS discove") {
        "the DDS discovery loop"
    } else if name.starts_with("RustDDS Partici") {
        "the DDS participant event loop"
    } else {
        "a DDS thread"
    }
}

/// This process's RustDDS threads now.
fn census() -> std::io::Result<BTreeMap<u32, String>> {
    let mut threads = BTreeMap::new();
    for task in std::fs::read_dir("/proc/self/task")? {
        let task = task?;
        let Some(tid) = task
            .file_name()
            .to_str()
            .and_then(|t| t.parse::<u32>().ok())
        else {
            continue;
        };
        // A thread that ended between the listing and the read is simply not counted.
        if let Ok(name) = std::fs::read_to_string(task.path().join("comm")) {
            let name = name.trim_end();
            if name.starts_with(PREFIX) {
                threads.insert(tid, name.to_owned());
            }
        }
    }
    Ok(threads)
}

impl DdsWatch {
    /// The census of the DDS threads running now; an error if there are none (nothing to
    /// watch means the participant never started its loops, or `/proc` is not there).
    pub fn new() -> Result<Self, String> {
        let threads = census().map_err(|e| format!("listing /proc/self/task: {e}"))?;
        if threads.is_empty() {
            return Err("no RustDDS threads to watch".to_owned());
        }
        Ok(Self { threads })
    }

    /// `Err` naming each watched thread that is gone (its task is not there, or holds
    /// another thread under a reused id). Reads only the watched threads' names, two small
    /// reads per check.
    pub fn check(&self) -> Result<(), String> {
        // Only a missing task is a loss: another error (no file descriptor free, say)
        // says nothing about the thread.
        let alive = |tid: u32, name: &str| match std::fs::read_to_string(format!(
            "/proc/self/task/{tid}/comm"
        )) {
            Ok(now) => now.trim_end() == name,
            Err(e) => e.kind() != std::io::ErrorKind::NotFound,
        };
        let lost: Vec<String> = self
            .threads
            .iter()
            .filter(|(tid, name)| !alive(**tid, name))
            .map(|(tid, name)| format!("{} (thread {tid}, \"{name}\")", describe(name)))
            .collect();
        if lost.is_empty() {
            Ok(())
        } else {
            Err(format!(
                "{} has stopped: the node can no longer receive, send or discover, and exits \
                 so that it is restarted",
                lost.join(" and ")
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc;

    /// A thread named as RustDDS names its discovery loop, ended when `stop` is sent.
    fn fake_loop(name: &str) -> (mpsc::Sender<()>, std::thread::JoinHandle<()>) {
        let (stop, stopped) = mpsc::channel::<()>();
        let (up, is_up) = mpsc::channel::<()>();
        let handle = std::thread::Builder::new()
            .name(name.to_owned())
            .spawn(move || {
                let _ = up.send(());
                let _ = stopped.recv();
            })
            .expect("thread");
        is_up.recv().expect("thread up");
        (stop, handle)
    }

    #[test]
    fn a_thread_that_ends_is_named() {
        let (stop, handle) = fake_loop("RustDDS discovery thread");
        let watch = DdsWatch::new().expect("one RustDDS thread");
        assert!(watch.threads.values().any(|n| n == "RustDDS discove"));
        assert_eq!(watch.check(), Ok(()));
        stop.send(()).expect("stop");
        handle.join().expect("join");
        let err = watch.check().expect_err("the loop has ended");
        assert!(err.contains("the DDS discovery loop"), "{err}");
        assert!(err.contains("RustDDS discove"), "{err}");
    }
}
