//! The two releasers of a queue: a primary that wakes at each deadline (hybrid sleep), and a
//! backup on another CPU that wakes [`BACKUP_SLACK`] after it and releases whatever the
//! primary has not. (UDP's directions; TCP's release in their reading threads, which back each
//! other up with the same slack: `tcp.rs`.)
//!
//! Why two: on this machine (a 2-vCPU VM, kernel without forced preemption, shared with
//! compilers) a CPU now and then stops running user threads for milliseconds — the vCPU is
//! descheduled or busy in non-preemptible kernel code — and a real-time priority cannot help
//! a thread whose CPU is stalled. Measured with two SCHED_FIFO threads pinned to the two CPUs
//! waking at the same 5000 deadlines (2 ms apart, load ≈ 12): each alone was > 0.5 ms late 5
//! to 28 times (max ≈ 7 ms), the earlier of the two at most once (max 0.96 ms). Sends happen
//! under the queue's send lock, so the pair never reorders.

use std::sync::Arc;
use std::time::{Duration, Instant};

use super::error::Result;
use super::link::{Dir, Shared};
use super::queue::{ReleaseQueue, Wake};

/// How long after a deadline the backup releaser steps in.
pub const BACKUP_SLACK: Duration = Duration::from_micros(150);

/// Sends one released item (deadline, item); `false` ends releasing (the callback then closes
/// the queue so that the other releaser ends too).
pub(crate) type SendFn<T> = Arc<dyn Fn(Instant, T) -> Result<bool> + Send + Sync>;
/// The stop condition of a queue's releasers.
pub(crate) type StopFn = Arc<dyn Fn() -> bool + Send + Sync>;

/// What a releaser pair works on.
pub(crate) struct Releasers<T> {
    /// Thread name stem.
    pub name: String,
    /// The direction (for its counters); also spreads pairs over the CPUs: the primary of
    /// `a_to_b` runs on the first allowed CPU and its backup on the second, `b_to_a` the other
    /// way round.
    pub dir: Dir,
    /// The queue.
    pub queue: Arc<ReleaseQueue<T>>,
    /// When to stop.
    pub stop: StopFn,
    /// How to send.
    pub send: SendFn<T>,
}

/// Starts the primary and (with two or more CPUs) the backup releaser.
pub(crate) fn spawn<T: Send + 'static>(shared: &Arc<Shared>, r: Releasers<T>) -> Result<()> {
    let cpus = shared.cpus();
    let slot = r.dir as usize;
    let roles = [
        (
            Wake::Spin(shared.spin),
            "primary",
            cpus.get(slot % cpus.len().max(1)).copied(),
        ),
        (
            Wake::After(BACKUP_SLACK),
            "backup",
            cpus.get((slot + 1) % cpus.len().max(1)).copied(),
        ),
    ];
    let count = if cpus.len() >= 2 { 2 } else { 1 };
    for (wake, role, cpu) in roles.into_iter().take(count) {
        let s = Arc::clone(shared);
        let (queue, stop, send) = (
            Arc::clone(&r.queue),
            Arc::clone(&r.stop),
            Arc::clone(&r.send),
        );
        let dir = r.dir;
        shared.spawn(format!("{} {role}", r.name), move || {
            run(&s, dir, wake, cpu, &queue, &*stop, &*send)
        })?;
    }
    Ok(())
}

/// The CPU a direction's primary runs on (its backup takes the next), if any is allowed.
pub(crate) fn primary_cpu(shared: &Shared, dir: Dir) -> Option<usize> {
    let cpus = shared.cpus();
    cpus.get(dir as usize % cpus.len().max(1)).copied()
}

fn run<T>(
    shared: &Shared,
    dir: Dir,
    wake: Wake,
    cpu: Option<usize>,
    queue: &ReleaseQueue<T>,
    stop: &(dyn Fn() -> bool + Send + Sync),
    send: &(dyn Fn(Instant, T) -> Result<bool> + Send + Sync),
) -> Result<()> {
    shared.promote();
    if let Some(cpu) = cpu {
        shared.pin(cpu);
    }
    let stats = &shared.direction(dir).stats;
    let mut handout = |at, item| send(at, item);
    while queue.wait_due(wake, stop)? {
        let released = queue.drain_due(&mut handout)?;
        if matches!(wake, Wake::After(_)) && released > 0 {
            stats.backup_released(released);
        }
    }
    Ok(())
}
