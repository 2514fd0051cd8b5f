//! The three standard messages a ros2_control robot speaks with the slave site (issue 11 §2),
//! in CDR as rmw_zenoh carries them: `sensor_msgs/msg/JointState` (read: the joints the site
//! maps, picked by name), `geometry_msgs/msg/WrenchStamped` (read: a force/torque sensor) and
//! `std_msgs/msg/Float64MultiArray` (written: the effort command of ros2_control's
//! `forward_command_controller` / `effort_controllers/JointGroupEffortController`, one value per
//! joint of the controller, in the controller's joint order, with an empty layout).
//!
//! Layouts follow the `.msg` files in `msg/` (ROS 2 Jazzy's, whose RIHS01 hashes are the test
//! vectors of `tests/ros2_type_hash.rs`) and the CDR rules of [`crate::cdr`]. Decoding checks
//! every length before use and allocates nothing on success; an error names the field and why.

use crate::cdr::{Reader, Writer};
use crate::error::{ProtocolError, Result};
use crate::messages::MAX_AXES;

/// `sensor_msgs/msg/JointState`.
pub const JOINT_STATE: &str = "sensor_msgs/msg/JointState";
/// `geometry_msgs/msg/WrenchStamped`.
pub const WRENCH_STAMPED: &str = "geometry_msgs/msg/WrenchStamped";
/// `std_msgs/msg/Float64MultiArray`.
pub const FLOAT64_MULTI_ARRAY: &str = "std_msgs/msg/Float64MultiArray";

/// Joints a command or a pick may name (a robot arm with a gripper has 7 to 9).
pub const MAX_JOINTS: usize = 32;

/// The wanted joints of one `JointState`, in the order asked for.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointPick {
    /// `header.stamp`, ns since the epoch of the publisher's clock (0 when unset).
    pub stamp_ns: i64,
    /// Position per wanted joint (rad or m, as the robot publishes).
    pub position: [f64; MAX_AXES],
    /// Velocity per wanted joint; `None` when the message has no velocities.
    pub velocity: Option<[f64; MAX_AXES]>,
    /// Effort per wanted joint; `None` when the message has no efforts.
    pub effort: Option<[f64; MAX_AXES]>,
}

/// A `WrenchStamped`'s stamp and wrench.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WrenchSample {
    /// `header.stamp`, ns.
    pub stamp_ns: i64,
    /// Force x, y, z, N.
    pub force: [f64; 3],
    /// Torque x, y, z, N·m.
    pub torque: [f64; 3],
}

fn bad(message: &'static str, field: &'static str, reason: String) -> ProtocolError {
    ProtocolError::Ros2Sample {
        message,
        field,
        reason,
    }
}

fn stamp_ns(r: &mut Reader<'_>) -> Result<i64> {
    let sec = r.u32("header.stamp.sec")? as i32;
    let nanosec = r.u32("header.stamp.nanosec")?;
    Ok(i64::from(sec) * 1_000_000_000 + i64::from(nanosec))
}

fn header(r: &mut Reader<'_>) -> Result<i64> {
    let t = stamp_ns(r)?;
    r.str("header.frame_id")?;
    Ok(t)
}

fn f64_at(r: &mut Reader<'_>, field: &'static str) -> Result<f64> {
    r.u64(field).map(f64::from_bits)
}

/// Reads a `float64[]` of `names` elements (or none), keeping those at `index[axis]`.
fn pick_array(
    r: &mut Reader<'_>,
    field: &'static str,
    names: usize,
    index: &[usize],
) -> Result<Option<[f64; MAX_AXES]>> {
    let n = r.u32(field)? as usize;
    if n == 0 {
        return Ok(None);
    }
    if n != names {
        return Err(bad(
            JOINT_STATE,
            field,
            format!("{n} values for {names} names (ROS: as many as names, or none)"),
        ));
    }
    let mut all = [0.0; MAX_AXES];
    // The array's bytes once; each wanted index read from them.
    r.align(8, field)?;
    let raw = r.take(n * 8, field)?;
    for (axis, &i) in index.iter().enumerate() {
        let mut b = [0u8; 8];
        b.copy_from_slice(&raw[i * 8..i * 8 + 8]);
        all[axis] = f64::from_le_bytes(b);
        if !all[axis].is_finite() {
            return Err(bad(
                JOINT_STATE,
                field,
                format!("element {i} is not finite"),
            ));
        }
    }
    Ok(Some(all))
}

/// Picks `joints` (at most [`MAX_AXES`]) by name from a `JointState`. Errors: a malformed
/// message, a wanted joint the message does not name, positions missing, arrays whose length
/// is neither the names' nor zero, a non-finite value of a wanted joint.
pub fn pick_joints<S: AsRef<str>>(bytes: &[u8], joints: &[S]) -> Result<JointPick> {
    let joints = &joints[..joints.len().min(MAX_AXES)];
    let mut r = Reader::new(bytes)?;
    let stamp_ns = header(&mut r)?;
    let names = r.u32("name")? as usize;
    let mut index = [usize::MAX; MAX_AXES];
    for i in 0..names {
        let name = r.str("name")?;
        if let Some(axis) = joints.iter().position(|j| j.as_ref() == name) {
            index[axis] = i;
        }
    }
    if let Some(axis) = index[..joints.len()].iter().position(|&i| i == usize::MAX) {
        return Err(bad(
            JOINT_STATE,
            "name",
            format!(
                "no joint {:?} among its {names} names",
                joints[axis].as_ref()
            ),
        ));
    }
    let index = &index[..joints.len()];
    let position = pick_array(&mut r, "position", names, index)?
        .ok_or_else(|| bad(JOINT_STATE, "position", "empty: no positions".into()))?;
    let velocity = pick_array(&mut r, "velocity", names, index)?;
    let effort = pick_array(&mut r, "effort", names, index)?;
    r.finish()?;
    Ok(JointPick {
        stamp_ns,
        position,
        velocity,
        effort,
    })
}

/// Decodes a `WrenchStamped`; errors name a malformed field or a non-finite component.
pub fn wrench(bytes: &[u8]) -> Result<WrenchSample> {
    const FIELDS: [&str; 6] = [
        "wrench.force.x",
        "wrench.force.y",
        "wrench.force.z",
        "wrench.torque.x",
        "wrench.torque.y",
        "wrench.torque.z",
    ];
    let mut r = Reader::new(bytes)?;
    let stamp_ns = header(&mut r)?;
    let mut v = [0.0; 6];
    for (x, field) in v.iter_mut().zip(FIELDS) {
        *x = f64_at(&mut r, field)?;
        if !x.is_finite() {
            return Err(bad(WRENCH_STAMPED, field, "not finite".into()));
        }
    }
    r.finish()?;
    Ok(WrenchSample {
        stamp_ns,
        force: [v[0], v[1], v[2]],
        torque: [v[3], v[4], v[5]],
    })
}

/// Encodes a `Float64MultiArray` of `data` with an empty layout (no dimensions, offset 0: what
/// ros2_control's command controllers expect) into `buf` (cleared first; a buffer of 64 + 8 ×
/// [`MAX_JOINTS`] bytes never reallocates).
pub fn encode_effort(data: &[f64], buf: &mut Vec<u8>) {
    let mut w = Writer::new(buf);
    w.u32(0); // layout.dim: no dimensions
    w.u32(0); // layout.data_offset
    w.f64s(data);
}

/// The capacity [`encode_effort`] needs for [`MAX_JOINTS`] values.
pub const EFFORT_CAPACITY: usize = 64 + 8 * MAX_JOINTS;

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// A JointState written out by hand from the CDR rules (offsets after the 4-byte header).
    fn joint_state(names: &[&str], pos: &[f64], vel: &[f64], eff: &[f64]) -> Vec<u8> {
        let mut b = vec![0x00, 0x01, 0x00, 0x00];
        let pad = |b: &mut Vec<u8>, n: usize| {
            while !(b.len() - 4).is_multiple_of(n) {
                b.push(0);
            }
        };
        b.extend_from_slice(&7i32.to_le_bytes()); // sec
        b.extend_from_slice(&500u32.to_le_bytes()); // nanosec
        b.extend_from_slice(&5u32.to_le_bytes());
        b.extend_from_slice(b"base\0");
        pad(&mut b, 4);
        b.extend_from_slice(&(names.len() as u32).to_le_bytes());
        for n in names {
            pad(&mut b, 4);
            b.extend_from_slice(&(n.len() as u32 + 1).to_le_bytes());
            b.extend_from_slice(n.as_bytes());
            b.push(0);
        }
        for arr in [pos, vel, eff] {
            pad(&mut b, 4);
            b.extend_from_slice(&(arr.len() as u32).to_le_bytes());
            for x in arr {
                pad(&mut b, 8);
                b.extend_from_slice(&x.to_le_bytes());
            }
        }
        b
    }

    #[test]
    fn picks_joints_by_name_in_the_order_asked() {
        let b = joint_state(
            &["a", "elbow", "c"],
            &[1.0, 2.0, 3.0],
            &[],
            &[0.1, 0.2, 0.3],
        );
        let p = pick_joints(&b, &["c", "elbow"]).unwrap();
        assert_eq!(p.stamp_ns, 7_000_000_500);
        assert_eq!(&p.position[..2], &[3.0, 2.0]);
        assert_eq!(p.velocity, None);
        assert_eq!(&p.effort.unwrap()[..2], &[0.3, 0.2]);
    }

    #[test]
    fn says_what_is_wrong_with_a_joint_state() {
        let b = joint_state(&["a"], &[1.0], &[], &[]);
        let e = pick_joints(&b, &["wrist"]).unwrap_err().to_string();
        assert!(e.contains("no joint \"wrist\""), "{e}");
        let b = joint_state(&["a", "b"], &[1.0], &[], &[]);
        let e = pick_joints(&b, &["a"]).unwrap_err().to_string();
        assert!(
            e.contains("position") && e.contains("1 values for 2 names"),
            "{e}"
        );
        let b = joint_state(&["a"], &[], &[], &[]);
        assert!(pick_joints(&b, &["a"]).is_err());
        let b = joint_state(&["a"], &[f64::NAN], &[], &[]);
        assert!(pick_joints(&b, &["a"])
            .unwrap_err()
            .to_string()
            .contains("finite"));
        for cut in 0..b.len() {
            assert!(pick_joints(&b[..cut], &["a"]).is_err(), "cut at {cut}");
        }
    }

    #[test]
    fn an_effort_command_has_an_empty_layout_then_the_data() {
        let mut buf = Vec::with_capacity(EFFORT_CAPACITY);
        encode_effort(&[1.5, -2.0], &mut buf);
        let mut want = vec![0x00, 0x01, 0x00, 0x00, 0, 0, 0, 0, 0, 0, 0, 0, 2, 0, 0, 0];
        want.extend_from_slice(&[0; 4]); // align the first double to 8
        want.extend_from_slice(&1.5f64.to_le_bytes());
        want.extend_from_slice(&(-2.0f64).to_le_bytes());
        assert_eq!(buf, want);
    }
}
