//! Child processes of the demo (slave-site, linkem): found next to the running executable,
//! started with their output handled, and stopped cleanly — SIGINT, a bounded wait, then a
//! kill — also when the demo fails half-way (the guard's `Drop`).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};

/// A program next to the running executable, or an error telling how to build it.
pub fn sibling_binary(name: &str, build_hint: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the running executable")?;
    let path = exe.with_file_name(name);
    if path.is_file() {
        Ok(path)
    } else {
        bail!(
            "{} not found next to {} — build it first: {build_hint}",
            path.display(),
            exe.display()
        )
    }
}

/// A running child; stopped (and reaped) on [`Running::stop`] or on drop.
#[derive(Debug)]
pub struct Running {
    name: String,
    child: Option<Child>,
    stdout: Option<JoinHandle<String>>,
}

/// How a child ended.
#[derive(Debug)]
pub struct Stopped {
    /// Its exit status.
    pub status: ExitStatus,
    /// Whether it had to be killed after not stopping on SIGINT in time.
    pub killed: bool,
    /// Its standard output (the slave's JSON summary).
    pub stdout: String,
}

impl Running {
    /// Starts `program args…`; stdout is captured, stderr passed through.
    pub fn spawn(name: &str, program: &Path, args: &[String]) -> Result<Self> {
        let mut child = Command::new(program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| format!("starting {name} ({})", program.display()))?;
        let stdout = child.stdout.take().map(|mut out| {
            std::thread::spawn(move || {
                let mut s = String::new();
                let _ = out.read_to_string(&mut s); // what was read before an error is kept
                s
            })
        });
        Ok(Self {
            name: name.to_owned(),
            child: Some(child),
            stdout,
        })
    }

    /// The process id.
    pub fn id(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    /// Whether it has exited already (and with what).
    pub fn exited(&mut self) -> Option<ExitStatus> {
        self.child
            .as_mut()
            .and_then(|c| c.try_wait().ok().flatten())
    }

    /// SIGINT, then up to `grace` for it to exit, then SIGKILL.
    pub fn stop(mut self, grace: Duration) -> Result<Stopped> {
        let Some(mut child) = self.child.take() else {
            bail!("{} was already stopped", self.name);
        };
        let (status, killed) =
            stop_child(&mut child, grace).with_context(|| format!("stopping {}", self.name))?;
        let stdout = self
            .stdout
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        Ok(Stopped {
            status,
            killed,
            stdout,
        })
    }
}

fn stop_child(child: &mut Child, grace: Duration) -> Result<(ExitStatus, bool)> {
    if let Some(status) = child.try_wait()? {
        return Ok((status, false));
    }
    let pid = rustix::process::Pid::from_child(child);
    // ESRCH (already gone) is fine: the wait below reaps it.
    let _ = rustix::process::kill_process(pid, rustix::process::Signal::INT);
    let deadline = Instant::now() + grace;
    while Instant::now() < deadline {
        if let Some(status) = child.try_wait()? {
            return Ok((status, false));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill()?;
    Ok((child.wait()?, true))
}

impl Drop for Running {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = stop_child(&mut child, Duration::from_secs(2)); // dropping: the error path already reported
        }
    }
}

/// A free TCP port on the loopback interface (bound, read, released: another process could
/// take it in between, which the demo reports as an endpoint error).
pub fn free_port() -> Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").context("finding a free port")?;
    Ok(l.local_addr()?.port())
}
