//! Round-trip time on the master's clock alone (DESIGN.md, "Runtime"): the master keeps the
//! send time of each command in a ring indexed by its sequence number; a slave state echoes the
//! sequence number of the command it applied, and the first state to echo a given number closes
//! that round trip at its local receipt time. The two hosts' clocks are never compared.
//!
//! The round trip includes the slave's wait for its next tick (up to one slave period) besides
//! the two network crossings: it is the delay the control loop actually sees.

/// Send times of the last [`RttRing::CAPACITY`] commands.
#[derive(Clone, Debug)]
pub struct RttRing {
    seqs: Vec<u64>,
    sent_ns: Vec<u64>,
    last_echo: u64,
}

impl Default for RttRing {
    fn default() -> Self {
        Self::new()
    }
}

impl RttRing {
    /// Commands remembered: 4 s at 1 kHz, far beyond any round trip the loop tolerates.
    pub const CAPACITY: usize = 4096;

    /// An empty ring (allocated once).
    pub fn new() -> Self {
        Self {
            seqs: vec![0; Self::CAPACITY],
            sent_ns: vec![0; Self::CAPACITY],
            last_echo: 0,
        }
    }

    /// Remember that command `seq` left at `sent_ns`.
    pub fn sent(&mut self, seq: u64, sent_ns: u64) {
        let i = (seq % Self::CAPACITY as u64) as usize;
        if let (Some(s), Some(t)) = (self.seqs.get_mut(i), self.sent_ns.get_mut(i)) {
            *s = seq;
            *t = sent_ns;
        }
    }

    /// A state echoing `applied_seq` arrived at `received_ns`: the round trip, if this is the
    /// first echo of a command still in the ring (0 means "no command applied yet").
    pub fn echoed(&mut self, applied_seq: u64, received_ns: u64) -> Option<u64> {
        if applied_seq == 0 || applied_seq <= self.last_echo {
            return None;
        }
        self.last_echo = applied_seq;
        let i = (applied_seq % Self::CAPACITY as u64) as usize;
        match (self.seqs.get(i), self.sent_ns.get(i)) {
            (Some(&s), Some(&t)) if s == applied_seq => Some(received_ns.saturating_sub(t)),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::RttRing;

    #[test]
    fn first_echo_closes_the_round_trip_once() {
        let mut r = RttRing::new();
        r.sent(1, 1000);
        r.sent(2, 2000);
        assert_eq!(r.echoed(0, 5000), None);
        assert_eq!(r.echoed(1, 5000), Some(4000));
        assert_eq!(r.echoed(1, 6000), None);
        assert_eq!(r.echoed(2, 6500), Some(4500));
        // Overwritten by a later command: unknown, not a wrong value.
        r.sent(3 + RttRing::CAPACITY as u64, 9000);
        assert_eq!(r.echoed(3, 9500), None);
    }
}
