//! The hostile payloads of `teleop-flood`, one [`Category`] per way a command can be wrong,
//! each with the rejection reason slave-site must count it under (`slave-site`'s
//! `validate.rs`). Every payload is checked here with the protocol crate's own decoder before
//! it is sent, so a category never carries a message the slave could accept (random bytes
//! that happen to decode are drawn again).

use rand::rngs::StdRng;
use rand::{Rng, RngCore};
use teleop_protocol::{Axes, CdrMessage, CommandMode, Result, SessionName, SlaveCommand};

/// A kind of hostile payload.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Category {
    /// Random bytes of random length (0 to 200).
    Random,
    /// A valid command cut short at a random length.
    Truncated,
    /// A valid command followed by junk up to the oversize length.
    Oversized,
    /// NaN or ±infinity in `f_sa`, otherwise valid.
    NonFinite,
    /// A valid command of another session, sent on the target session's key.
    WrongSession,
    /// Another number of axes than the slave's.
    WrongAxes,
    /// A force far beyond any limit (1 MN).
    OverLimit,
    /// A replayed old sequence number (1 to 100), otherwise valid.
    Replay,
}

impl Category {
    /// Every category, in the order the flood cycles through them.
    pub const ALL: [Category; 8] = [
        Category::Random,
        Category::Truncated,
        Category::Oversized,
        Category::NonFinite,
        Category::WrongSession,
        Category::WrongAxes,
        Category::OverLimit,
        Category::Replay,
    ];

    /// Name in the report and on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            Category::Random => "random",
            Category::Truncated => "truncated",
            Category::Oversized => "oversized",
            Category::NonFinite => "non_finite",
            Category::WrongSession => "wrong_session",
            Category::WrongAxes => "wrong_axes",
            Category::OverLimit => "over_limit",
            Category::Replay => "replay",
        }
    }

    /// The category named `name`.
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }

    /// The reason slave-site counts it under (its `Rejection::name`).
    pub const fn rejection(self) -> &'static str {
        match self {
            Category::Random | Category::Truncated | Category::Oversized => "decode",
            Category::NonFinite => "non_finite",
            Category::WrongSession => "wrong_session",
            Category::WrongAxes => "axis_count",
            Category::OverLimit => "force_limit",
            Category::Replay => "stale_sequence",
        }
    }
}

/// What the generator needs to know about its target.
#[derive(Clone, Copy, Debug)]
pub struct Target {
    /// The slave's session (the key the flood publishes on, and the session valid-looking
    /// payloads name).
    pub session: SessionName,
    /// The slave's number of axes.
    pub axes: usize,
    /// The session wrong-session payloads name instead.
    pub other_session: SessionName,
    /// Total length of oversized payloads, bytes.
    pub oversized_bytes: usize,
}

/// Makes payloads of each category.
#[derive(Debug)]
pub struct Generator {
    target: Target,
    rng: StdRng,
    fresh_seq: u64,
}

impl Generator {
    /// A generator drawing from `rng`.
    pub fn new(target: Target, rng: StdRng) -> Self {
        Self {
            target,
            rng,
            // Far above what a master reaches in a test, far below a baseline (see `flood`).
            fresh_seq: 1 << 40,
        }
    }

    fn command(&mut self, f_sa: &[f64], session: SessionName) -> Result<SlaveCommand> {
        self.fresh_seq += 1;
        Ok(SlaveCommand {
            passivity: teleop_protocol::Passivity::Observe,
            energy: teleop_protocol::PortEnergy::default(),
            session,
            seq: self.fresh_seq,
            send_time_ns: teleop_site::clock::now_ns(),
            mode: CommandMode::Engage,
            f_sa: Axes::from_slice(f_sa)?,
        })
    }

    fn forces(&mut self, value: f64) -> Vec<f64> {
        let mut f = vec![0.0; self.target.axes];
        let axis = self.rng.gen_range(0..f.len());
        f[axis] = value;
        f
    }

    /// A payload of `category` (an error only for a target with 0 or more than 6 axes).
    pub fn make(&mut self, category: Category) -> Result<Vec<u8>> {
        let t = self.target;
        Ok(match category {
            Category::Random => loop {
                let mut b = vec![0u8; self.rng.gen_range(0..=200)];
                self.rng.fill_bytes(&mut b);
                if undecodable(&b) {
                    break b;
                }
            },
            Category::Truncated => loop {
                let f = self.forces(1.0);
                let mut b = self.command(&f, t.session)?.encode();
                b.truncate(self.rng.gen_range(0..b.len()));
                if undecodable(&b) {
                    break b;
                }
            },
            Category::Oversized => {
                let f = self.forces(1.0);
                let mut b = self.command(&f, t.session)?.encode();
                let junk = t.oversized_bytes.max(b.len() + 8) - b.len();
                b.extend((0..junk).map(|_| self.rng.gen::<u8>() | 1));
                b
            }
            Category::NonFinite => {
                let v = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][self.rng.gen_range(0..3)];
                let f = self.forces(v);
                self.command(&f, t.session)?.encode()
            }
            Category::WrongSession => {
                let f = self.forces(1.0);
                self.command(&f, t.other_session)?.encode()
            }
            Category::WrongAxes => {
                let n = if t.axes == 1 { 2 } else { t.axes - 1 };
                let f = vec![1.0; n];
                self.command(&f, t.session)?.encode()
            }
            Category::OverLimit => {
                let sign = if self.rng.gen::<bool>() { 1.0 } else { -1.0 };
                let f = self.forces(sign * 1e6);
                self.command(&f, t.session)?.encode()
            }
            Category::Replay => {
                let f = self.forces(1.0);
                let mut c = self.command(&f, t.session)?;
                c.seq = self.rng.gen_range(1..=100);
                c.encode()
            }
        })
    }
}

/// Whether slave-site's first check (`decode_allow_non_finite`) refuses `bytes`.
fn undecodable(bytes: &[u8]) -> bool {
    SlaveCommand::decode_allow_non_finite(bytes).is_err()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn generator(axes: usize) -> Generator {
        Generator::new(
            Target {
                session: SessionName::new("victim").unwrap(),
                axes,
                other_session: SessionName::new("intruder").unwrap(),
                oversized_bytes: 4096,
            },
            StdRng::seed_from_u64(1),
        )
    }

    #[test]
    fn every_category_fails_the_check_it_is_named_for() {
        for axes in [1, 3] {
            let mut g = generator(axes);
            for c in Category::ALL {
                for _ in 0..200 {
                    let b = g.make(c).unwrap();
                    let decoded = SlaveCommand::decode_allow_non_finite(&b);
                    match c.rejection() {
                        "decode" => assert!(decoded.is_err(), "{c:?} decoded"),
                        _ => {
                            let cmd = decoded.unwrap();
                            let right_session = cmd.session.as_str() == "victim";
                            let right_axes = cmd.f_sa.len() == axes;
                            let finite = cmd.f_sa.first_non_finite().is_none();
                            let big = cmd.f_sa.as_slice().iter().any(|f| f.abs() > 1e5);
                            let got = match (right_session, right_axes, finite, big) {
                                (false, ..) => "wrong_session",
                                (true, false, ..) => "axis_count",
                                (true, true, false, _) => "non_finite",
                                (true, true, true, true) => "force_limit",
                                (true, true, true, false) if cmd.seq <= 100 => "stale_sequence",
                                _ => "accepted",
                            };
                            assert_eq!(got, c.rejection(), "{c:?}: {cmd:?}");
                        }
                    }
                }
            }
        }
        let mut g = generator(1);
        assert_eq!(g.make(Category::Oversized).unwrap().len(), 4096);
        assert_eq!(Category::parse("replay"), Some(Category::Replay));
    }
}
