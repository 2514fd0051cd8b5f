//! The ROS 2 robot's file (`slave-site --device ros2 --device-config FILE`, issue 11 §2): which
//! ROS graph, which topics, which joint is each teleop axis and how its units map.
//!
//! ```toml
//! domain_id = 0                                  # ROS_DOMAIN_ID of the robot (0 to 232)
//! node = "teleop_slave_robot"                    # the node teleop announces (ros2 node list)
//! joint_states = "/joint_states"                 # sensor_msgs/msg/JointState, subscribed
//! effort_command = "/effort_controller/commands" # std_msgs/msg/Float64MultiArray, published
//! command_joints = ["shoulder", "elbow", "wrist"]  # the controller's joints, in its order
//! wrench = "/ft_sensor/wrench"                   # optional geometry_msgs/msg/WrenchStamped
//! connect = ["tcp/127.0.0.1:7447"]               # optional: the robot's Zenoh router
//!
//! [[axis]]                 # teleop axis 0 (one table per --axes, in order)
//! joint = "elbow"          # its joint in the joint states and in command_joints
//! sign = 1                 # +1 or -1
//! position_scale = 0.3     # teleop m per joint unit (rad → m at the tool: the lever arm)
//! position_offset_m = 0.0
//! force_scale = 3.333      # N per effort unit (N·m → N at the tool: 1 / lever arm)
//! force_limit_n = 10.0     # |force| commanded is clamped here
//! workspace_m = [-0.2, 0.2]
//! wrench_force = "z"       # optional: f_e from the wrench's force component (x, y or z)
//! ```
//!
//! The mapping is the device TOML's ([`crate::device_map`]): `x = sign·position_scale·q +
//! position_offset_m`, `v = sign·position_scale·q̇`, a command of `f` N is the effort
//! `sign·clamp(f)/force_scale` on the axis's joint (zero on the controller's other joints).
//! The measured force `f_e` is `sign·force_scale·` the wrench's component when `wrench_force`
//! is set, else 0: a joint's `effort` is what its actuator does (teleop's own command among
//! it), not the environment's force.
//!
//! `connect`: rmw_zenoh's nodes meet at a Zenoh router (`ros2 run rmw_zenoh_cpp rmw_zenohd`,
//! tcp/7447 by default). With `connect` the robot side gets a Zenoh session of its own, a
//! peer that connects to those endpoints (as rmw_zenoh's nodes do), so the robot's graph and the teleop link stay apart; without it
//! the site's one session carries both (a deployment that routes ROS and teleop together).

use std::path::Path;

use serde::Deserialize;
use teleop_protocol::ros2::rmw_zenoh;
use teleop_protocol::ros2::robot::MAX_JOINTS;

use crate::device_map::{check_axis, load_with, AxisMap, AxisToml};
use crate::error::Result;

/// One teleop axis of the robot.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotAxis {
    /// The joint's name.
    pub joint: String,
    /// Its map; `index` is the joint's place in [`Ros2RobotConfig::command_joints`].
    pub map: AxisMap,
    /// The wrench's force component (0, 1, 2 for x, y, z) that is this axis's `f_e`.
    pub wrench_force: Option<usize>,
}

/// The checked file. See the module documentation.
#[derive(Clone, Debug, PartialEq)]
pub struct Ros2RobotConfig {
    /// ROS domain.
    pub domain_id: u32,
    /// The node teleop announces.
    pub node: String,
    /// The joint-state topic (fully qualified).
    pub joint_states: String,
    /// The effort-command topic.
    pub effort_command: String,
    /// The controller's joints in its order (the command's length).
    pub command_joints: Vec<String>,
    /// The wrench topic, if any.
    pub wrench: Option<String>,
    /// Endpoints of the robot's Zenoh router (empty: the site's session).
    pub connect: Vec<String>,
    /// One per teleop axis.
    pub axes: Vec<RobotAxis>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileToml {
    domain_id: Option<i64>,
    node: Option<String>,
    joint_states: Option<String>,
    effort_command: Option<String>,
    command_joints: Option<Vec<String>>,
    wrench: Option<String>,
    #[serde(default)]
    connect: Vec<String>,
    #[serde(default)]
    axis: Vec<AxisFileToml>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisFileToml {
    joint: String,
    wrench_force: Option<String>,
    sign: Option<i64>,
    position_scale: Option<f64>,
    position_offset_m: Option<f64>,
    force_scale: Option<f64>,
    force_limit_n: Option<f64>,
    workspace_m: Option<[f64; 2]>,
}

/// The highest domain id ROS 2 allows.
const MAX_DOMAIN: i64 = 232;

impl Ros2RobotConfig {
    /// Reads `path` for a site of `axes` axes; errors name the file and the field.
    pub fn load(path: &Path, axes: usize) -> Result<Self> {
        load_with(path, |text| Self::from_toml_str(text, axes))
    }

    /// Parses and checks the file's text; the error starts with the field (`axis[0].joint: …`).
    pub fn from_toml_str(text: &str, axes: usize) -> std::result::Result<Self, String> {
        let f: FileToml = toml::from_str(text).map_err(|e| e.message().to_owned())?;
        let domain_id = f.domain_id.unwrap_or(0);
        if !(0..=MAX_DOMAIN).contains(&domain_id) {
            return Err(format!(
                "domain_id: ROS 2 domains are 0 to {MAX_DOMAIN}, got {domain_id}"
            ));
        }
        let topic = |field: &str, v: Option<String>, default: &str| {
            let t = v.unwrap_or_else(|| default.to_owned());
            rmw_zenoh::ros_name("topic", &t).map_err(|e| format!("{field}: {e}"))
        };
        let joint_states = topic("joint_states", f.joint_states, "/joint_states")?;
        let effort_command = topic(
            "effort_command",
            f.effort_command,
            "/effort_controller/commands",
        )?;
        let wrench = match f.wrench {
            None => None,
            Some(w) => Some(topic("wrench", Some(w), "")?),
        };
        let node = f.node.unwrap_or_else(|| "teleop_slave_robot".to_owned());
        if node.contains('/') {
            return Err(format!(
                "node: {node:?}: a node name is one token, without '/'"
            ));
        }
        rmw_zenoh::ros_name("node", &format!("/{node}")).map_err(|e| format!("node: {e}"))?;
        if f.axis.len() != axes {
            return Err(format!(
                "axis: {} [[axis]] table(s) for a site of {axes} axes (--axes): one per teleop \
                 axis, in order",
                f.axis.len()
            ));
        }
        let command_joints = f
            .command_joints
            .unwrap_or_else(|| f.axis.iter().map(|a| a.joint.clone()).collect());
        check_joints(&command_joints)?;
        let axes = check_axes(&f.axis, &command_joints, wrench.is_some())?;
        Ok(Self {
            domain_id: domain_id as u32,
            node,
            joint_states,
            effort_command,
            command_joints,
            wrench,
            connect: f.connect,
            axes,
        })
    }

    /// The joints of the teleop axes, in axis order.
    pub fn axis_joints(&self) -> Vec<&str> {
        self.axes.iter().map(|a| a.joint.as_str()).collect()
    }
}

fn check_joints(joints: &[String]) -> std::result::Result<(), String> {
    if joints.is_empty() || joints.len() > MAX_JOINTS {
        return Err(format!(
            "command_joints: 1 to {MAX_JOINTS} joints, got {}",
            joints.len()
        ));
    }
    for (i, j) in joints.iter().enumerate() {
        if j.is_empty() {
            return Err(format!("command_joints[{i}]: an empty joint name"));
        }
        if joints[..i].contains(j) {
            return Err(format!("command_joints[{i}]: {j:?} is named twice"));
        }
    }
    Ok(())
}

fn check_axes(
    tables: &[AxisFileToml],
    command_joints: &[String],
    has_wrench: bool,
) -> std::result::Result<Vec<RobotAxis>, String> {
    let mut out: Vec<RobotAxis> = Vec::with_capacity(tables.len());
    for (i, a) in tables.iter().enumerate() {
        let index = command_joints
            .iter()
            .position(|j| *j == a.joint)
            .ok_or_else(|| {
                format!(
                    "axis[{i}].joint: {:?} is not among command_joints {command_joints:?}",
                    a.joint
                )
            })?;
        if out.iter().any(|o| o.joint == a.joint) {
            return Err(format!(
                "axis[{i}].joint: {:?} is already another axis's",
                a.joint
            ));
        }
        let wrench_force = match a.wrench_force.as_deref() {
            None => None,
            Some(_) if !has_wrench => {
                return Err(format!(
                    "axis[{i}].wrench_force: needs the wrench topic (`wrench = \"/…\"`)"
                ))
            }
            Some("x") => Some(0),
            Some("y") => Some(1),
            Some("z") => Some(2),
            Some(other) => return Err(format!("axis[{i}].wrench_force: x, y or z, got {other:?}")),
        };
        let table = AxisToml {
            index: index as i64,
            sign: a.sign,
            position_scale: a.position_scale,
            position_offset_m: a.position_offset_m,
            force_scale: a.force_scale,
            force_limit_n: a.force_limit_n,
            workspace_m: a.workspace_m,
        };
        let map = check_axis(&table, command_joints.len()).map_err(|e| format!("axis[{i}].{e}"))?;
        out.push(RobotAxis {
            joint: a.joint.clone(),
            map,
            wrench_force,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    const ARM: &str = r#"
        domain_id = 3
        joint_states = "/arm/joint_states"
        effort_command = "/arm/effort_controller/commands"
        command_joints = ["shoulder", "elbow", "wrist"]
        wrench = "/arm/ft"
        [[axis]]
        joint = "elbow"
        sign = -1
        position_scale = 0.3
        force_scale = 2.0
        force_limit_n = 5.0
        wrench_force = "z"
    "#;

    #[test]
    fn reads_the_topics_the_joint_and_its_map() {
        let c = Ros2RobotConfig::from_toml_str(ARM, 1).unwrap();
        assert_eq!(c.domain_id, 3);
        assert_eq!(c.node, "teleop_slave_robot");
        assert_eq!(c.joint_states, "/arm/joint_states");
        assert_eq!(c.wrench.as_deref(), Some("/arm/ft"));
        assert_eq!(c.axis_joints(), ["elbow"]);
        let a = &c.axes[0];
        assert_eq!(
            (a.map.index, a.map.sign, a.wrench_force),
            (1, -1.0, Some(2))
        );
        assert_eq!((a.map.position_scale, a.map.force_limit_n), (0.3, 5.0));
    }

    #[test]
    fn defaults_name_the_usual_topics_and_the_axes_joints() {
        let c = Ros2RobotConfig::from_toml_str("[[axis]]\njoint = \"j1\"\n", 1).unwrap();
        assert_eq!(
            (
                c.domain_id,
                c.joint_states.as_str(),
                c.effort_command.as_str()
            ),
            (0, "/joint_states", "/effort_controller/commands")
        );
        assert_eq!(c.command_joints, ["j1"]);
        assert!(c.connect.is_empty() && c.wrench.is_none());
    }

    /// The example the README points to parses, and says what it says.
    #[test]
    fn the_deployed_example_is_a_valid_file() {
        let c = Ros2RobotConfig::from_toml_str(include_str!("../../deploy/ros2/robot.toml"), 1)
            .unwrap();
        assert_eq!(c.axis_joints(), ["elbow_joint"]);
        assert_eq!(c.command_joints.len(), 3);
        assert_eq!(c.connect, ["tcp/127.0.0.1:7447"]);
        assert_eq!(c.axes[0].map.index, 2);
    }

    #[test]
    fn errors_name_the_field() {
        let cases = [
            ("domain_id = 300\n[[axis]]\njoint = \"a\"", "domain_id"),
            (
                "joint_states = \"/1bad\"\n[[axis]]\njoint = \"a\"",
                "joint_states",
            ),
            (
                "command_joints = [\"b\"]\n[[axis]]\njoint = \"a\"",
                "axis[0].joint",
            ),
            (
                "[[axis]]\njoint = \"a\"\nwrench_force = \"z\"",
                "axis[0].wrench_force",
            ),
            (
                "wrench = \"/w\"\n[[axis]]\njoint = \"a\"\nwrench_force = \"q\"",
                "axis[0].wrench_force",
            ),
            ("[[axis]]\njoint = \"a\"\nsign = 2", "axis[0].sign"),
            (
                "command_joints = [\"a\", \"a\"]\n[[axis]]\njoint = \"a\"",
                "command_joints[1]",
            ),
            ("", "axis:"),
            ("node = \"a/b\"\n[[axis]]\njoint = \"a\"", "node"),
            ("[[axis]]\njoint = \"a\"\nspeed = 1", "unknown field"),
        ];
        for (text, field) in cases {
            let e = Ros2RobotConfig::from_toml_str(text, 1).unwrap_err();
            assert!(e.contains(field), "{text:?}: {e}");
        }
    }
}
