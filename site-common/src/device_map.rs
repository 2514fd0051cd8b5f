//! The device TOML (`--device-config FILE`, issue 10): how the axes of a device on the teleop
//! device link map to the site's teleop axes, in what units, and the limits the site applies
//! before anything is sent. Without a file every axis maps to itself in SI units, unlimited
//! (the link's own contract, `docs/device-link.md`).
//!
//! ```toml
//! device_axes = 3          # axes the device sends (its readings' `axes`); default: --axes
//!
//! [[axis]]                 # teleop axis 0 (one table per --axes, in order)
//! index = 2                # the device's axis (0-based)
//! sign = -1                # +1 or -1: the device's direction against teleop's
//! position_scale = 0.001   # m per device unit (a device reporting mm: 0.001)
//! position_offset_m = 0.0  # teleop position at the device's zero, m
//! force_scale = 1.0        # N per device unit, for the measured force and the command
//! force_limit_n = 8.0      # |actuator force| sent is clamped here (default: no clamp)
//! workspace_m = [-0.05, 0.05]  # a position outside (teleop m) is a device fault
//! ```
//!
//! In teleop units, per axis: `x = sign·position_scale·raw_x + position_offset_m`,
//! `v = sign·position_scale·raw_v`, `f = sign·force_scale·raw_f`, and a command of `f` N is
//! sent as `raw = sign·clamp(f, ±force_limit_n) / force_scale` on the device's axis (0 on the
//! device's unmapped axes).
//!
//! **Why the workspace is a fault, not a wall:** a device outside the travel its user declared
//! is a device in a state nobody designed the loop for (an encoder that slipped, a robot that
//! was moved by hand, a wrong offset). The slave then goes to safe mode and ramps its force to
//! zero, the master fades and disengages the slave — the same path as a stale or faulted
//! device — rather than the site inventing a virtual wall whose stiffness no design accounted
//! for. Back inside, the site re-engages as after any fault.

use std::path::Path;

use serde::Deserialize;
use teleop_protocol::device_link::{DeviceReading, LINK_AXES};

use crate::error::{Result, SiteError};

/// One teleop axis's map (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisMap {
    /// The device's axis, 0-based.
    pub index: usize,
    /// +1 or −1.
    pub sign: f64,
    /// m per device unit of position (and of velocity per s).
    pub position_scale: f64,
    /// Teleop position at the device's zero, m.
    pub position_offset_m: f64,
    /// N per device unit of force.
    pub force_scale: f64,
    /// Largest |actuator force| sent, N (∞: none).
    pub force_limit_n: f64,
    /// The positions allowed, teleop m.
    pub workspace_m: [f64; 2],
}

impl AxisMap {
    /// Axis `index` as it is: SI units, same direction, no limits.
    pub const fn identity(index: usize) -> Self {
        Self {
            index,
            sign: 1.0,
            position_scale: 1.0,
            position_offset_m: 0.0,
            force_scale: 1.0,
            force_limit_n: f64::INFINITY,
            workspace_m: [f64::NEG_INFINITY, f64::INFINITY],
        }
    }

    /// A device position (or its unit of travel) in teleop m.
    pub fn position_m(&self, raw: f64) -> f64 {
        self.sign * self.position_scale * raw + self.position_offset_m
    }

    /// A device velocity in teleop m/s.
    pub fn velocity_m_per_s(&self, raw: f64) -> f64 {
        self.sign * self.position_scale * raw
    }

    /// A device force (or effort) in teleop N.
    pub fn force_n(&self, raw: f64) -> f64 {
        self.sign * self.force_scale * raw
    }

    /// A teleop force as it will be sent, N: clamped to `force_limit_n`, and 0 when not finite.
    pub fn limit_n(&self, f_n: f64) -> f64 {
        if f_n.is_finite() {
            f_n.clamp(-self.force_limit_n, self.force_limit_n)
        } else {
            0.0
        }
    }

    /// A teleop force, limited ([`Self::limit_n`]), in the device's units.
    pub fn device_force(&self, f_n: f64) -> f64 {
        self.sign * self.limit_n(f_n) / self.force_scale
    }

    /// Whether teleop position `x_m` is inside the workspace.
    pub fn inside(&self, x_m: f64) -> bool {
        let [lo, hi] = self.workspace_m;
        (lo..=hi).contains(&x_m)
    }
}

/// One axis of a reading in teleop units.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SiteAxis {
    /// Position, m.
    pub x_m: f64,
    /// Velocity, m/s.
    pub v_m_per_s: f64,
    /// Measured force, N.
    pub f_n: f64,
}

/// The whole device map: the device's axis count and one [`AxisMap`] per teleop axis.
#[derive(Clone, Debug, PartialEq)]
pub struct DeviceMap {
    device_axes: u8,
    axes: Vec<AxisMap>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileToml {
    device_axes: Option<i64>,
    #[serde(default)]
    axis: Vec<AxisToml>,
}

/// One `[[axis]]` table as written (the ROS 2 robot's file has the same fields, with a joint
/// name for the index: `crate::ros2_robot_config`).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct AxisToml {
    pub index: i64,
    pub sign: Option<i64>,
    pub position_scale: Option<f64>,
    pub position_offset_m: Option<f64>,
    pub force_scale: Option<f64>,
    pub force_limit_n: Option<f64>,
    pub workspace_m: Option<[f64; 2]>,
}

/// The site's flag for errors.
const FLAG: &str = "--device-config";

impl DeviceMap {
    /// Every one of `axes` teleop axes is the device's axis of the same index, as it is.
    pub fn identity(axes: usize) -> Self {
        Self {
            device_axes: u8::try_from(axes).unwrap_or(u8::MAX),
            axes: (0..axes).map(AxisMap::identity).collect(),
        }
    }

    /// Reads `path` for a site of `axes` axes; errors name the file and the field.
    pub fn load(path: &Path, axes: usize) -> Result<Self> {
        load_with(path, |text| Self::from_toml_str(text, axes))
    }

    /// Parses and checks a device TOML for a site of `axes` axes; the error names the field
    /// (`axis[1].sign: …`).
    pub fn from_toml_str(text: &str, axes: usize) -> std::result::Result<Self, String> {
        let file: FileToml = toml::from_str(text).map_err(|e| e.message().to_owned())?;
        let device_axes = match file.device_axes {
            None => axes as i64,
            Some(n) => n,
        };
        if !(1..=LINK_AXES as i64).contains(&device_axes) {
            return Err(format!(
                "device_axes: the link carries 1 to {LINK_AXES} axes, got {device_axes}"
            ));
        }
        if file.axis.len() != axes {
            return Err(format!(
                "axis: {} [[axis]] table(s) for a site of {axes} axes (--axes): one per teleop \
                 axis, in order",
                file.axis.len()
            ));
        }
        let mut out = Vec::with_capacity(axes);
        for (i, a) in file.axis.iter().enumerate() {
            let m = check_axis(a, device_axes as usize).map_err(|e| format!("axis[{i}].{e}"))?;
            if let Some(j) = out.iter().position(|o: &AxisMap| o.index == m.index) {
                return Err(format!(
                    "axis[{i}].index: device axis {} is already teleop axis {j}",
                    m.index
                ));
            }
            out.push(m);
        }
        Ok(Self {
            device_axes: device_axes as u8,
            axes: out,
        })
    }

    /// The device's axis count (what its readings must carry).
    pub fn device_axes(&self) -> u8 {
        self.device_axes
    }

    /// Teleop axes.
    pub fn axes(&self) -> usize {
        self.axes.len()
    }

    /// The maps, one per teleop axis.
    pub fn axis_maps(&self) -> &[AxisMap] {
        &self.axes
    }

    /// Teleop axis `i` of `r`, in teleop units (0 for an axis this map does not have).
    pub fn site_axis(&self, i: usize, r: &DeviceReading) -> SiteAxis {
        let Some(m) = self.axes.get(i) else {
            return SiteAxis::default();
        };
        let at = |v: &[f64; LINK_AXES]| v.get(m.index).copied().unwrap_or(0.0);
        SiteAxis {
            x_m: m.position_m(at(&r.position_m)),
            v_m_per_s: m.velocity_m_per_s(at(&r.velocity_m_per_s)),
            f_n: m.force_n(at(&r.force_n)),
        }
    }

    /// The first teleop axis of `r` outside its workspace, if any.
    pub fn outside_workspace(&self, r: &DeviceReading) -> Option<usize> {
        (0..self.axes.len()).find(|&i| !self.axes[i].inside(self.site_axis(i, r).x_m))
    }

    /// The device's forces for teleop forces `f_n` (one per teleop axis): clamped to each
    /// axis's `force_limit_n`, converted, on the device's axes; and whether a clamp cut one.
    /// A non-finite force is sent as 0 (never a NaN to an actuator).
    pub fn device_forces(&self, f_n: &[f64]) -> ([f64; LINK_AXES], bool) {
        let mut out = [0.0; LINK_AXES];
        let mut clamped = false;
        for (m, f) in self.axes.iter().zip(f_n) {
            clamped |= m.limit_n(*f) != *f && f.is_finite();
            if let Some(dst) = out.get_mut(m.index) {
                *dst = m.device_force(*f);
            }
        }
        (out, clamped)
    }

    /// Teleop axis `i`'s force `f_n` as it will be sent, N: clamped to `force_limit_n`, and 0
    /// when not finite (what a site records as commanded).
    pub fn limit_n(&self, i: usize, f_n: f64) -> f64 {
        self.axes.get(i).map_or(0.0, |m| m.limit_n(f_n))
    }
}

/// Reads the `--device-config` file `path` and parses it with `parse`; errors name the flag,
/// the file and (from `parse`) the field.
pub(crate) fn load_with<T>(
    path: &Path,
    parse: impl FnOnce(&str) -> std::result::Result<T, String>,
) -> Result<T> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| SiteError::config(FLAG, format!("cannot read {}: {e}", path.display())))?;
    parse(&text).map_err(|e| SiteError::config(FLAG, format!("{}: {e}", path.display())))
}

fn positive_finite(field: &str, v: f64) -> std::result::Result<f64, String> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{field}: must be finite and > 0, got {v}"))
    }
}

/// One `[[axis]]` table checked; the error starts with the field's name.
pub(crate) fn check_axis(a: &AxisToml, device_axes: usize) -> std::result::Result<AxisMap, String> {
    let index = usize::try_from(a.index)
        .ok()
        .filter(|i| *i < device_axes)
        .ok_or_else(|| {
            format!(
                "index: the device has axes 0 to {} (device_axes = {device_axes}), got {}",
                device_axes - 1,
                a.index
            )
        })?;
    let sign = match a.sign.unwrap_or(1) {
        1 => 1.0,
        -1 => -1.0,
        s => return Err(format!("sign: must be 1 or -1, got {s}")),
    };
    let offset = a.position_offset_m.unwrap_or(0.0);
    if !offset.is_finite() {
        return Err(format!("position_offset_m: must be finite, got {offset}"));
    }
    let force_limit_n = match a.force_limit_n {
        None => f64::INFINITY,
        Some(l) => positive_finite("force_limit_n", l)?,
    };
    let workspace_m = a.workspace_m.unwrap_or([f64::NEG_INFINITY, f64::INFINITY]);
    let [lo, hi] = workspace_m;
    if a.workspace_m.is_some() && !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Err(format!(
            "workspace_m: must be [low, high] in m, finite, low < high, got [{lo}, {hi}]"
        ));
    }
    Ok(AxisMap {
        index,
        sign,
        position_scale: positive_finite("position_scale", a.position_scale.unwrap_or(1.0))?,
        position_offset_m: offset,
        force_scale: positive_finite("force_scale", a.force_scale.unwrap_or(1.0))?,
        force_limit_n,
        workspace_m,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::panic)]
    use super::*;

    const FALCON: &str = r#"
        device_axes = 3
        [[axis]]
        index = 2
        sign = -1
        position_scale = 0.001
        position_offset_m = 0.01
        force_scale = 2.0
        force_limit_n = 4.0
        workspace_m = [-0.05, 0.05]
    "#;

    fn reading(x: [f64; 3], v: [f64; 3], f: [f64; 3]) -> DeviceReading {
        let pad = |a: [f64; 3]| [a[0], a[1], a[2], 0.0, 0.0, 0.0];
        DeviceReading {
            seq: 1,
            axes: 3,
            enable: true,
            position_m: pad(x),
            velocity_m_per_s: pad(v),
            force_n: pad(f),
            ..Default::default()
        }
    }

    #[test]
    fn maps_index_sign_scale_and_offset_both_ways() {
        let map = DeviceMap::from_toml_str(FALCON, 1).unwrap();
        assert_eq!((map.device_axes(), map.axes()), (3, 1));
        // 20 device units (mm) on axis 2, reversed: −20 mm, plus the 10 mm offset.
        let r = reading([7.0, 8.0, 20.0], [0.0, 0.0, -100.0], [0.0, 0.0, 1.5]);
        let a = map.site_axis(0, &r);
        assert!((a.x_m - (-0.020 + 0.010)).abs() < 1e-15, "{a:?}");
        assert!((a.v_m_per_s - 0.1).abs() < 1e-15, "{a:?}");
        assert_eq!(a.f_n, -3.0);
        // 3 N teleop → −1.5 device units on axis 2; the others stay 0.
        let (f, clamped) = map.device_forces(&[3.0]);
        assert_eq!((f, clamped), ([0.0, 0.0, -1.5, 0.0, 0.0, 0.0], false));
        // The round trip through the map: what the site reads as a force is what it would send.
        let back = map.device_forces(&[a.f_n]).0[2];
        assert_eq!(back, 1.5);
    }

    #[test]
    fn clamps_forces_drops_nan_and_faults_outside_the_workspace() {
        let map = DeviceMap::from_toml_str(FALCON, 1).unwrap();
        let (f, clamped) = map.device_forces(&[10.0]);
        assert_eq!((f[2], clamped), (-2.0, true));
        assert_eq!(map.device_forces(&[f64::NAN]).0[2], 0.0);
        assert_eq!((map.limit_n(0, -9.0), map.limit_n(0, 1.0)), (-4.0, 1.0));
        let inside = reading([0.0, 0.0, 50.0], [0.0; 3], [0.0; 3]); // −40 mm
        assert_eq!(map.outside_workspace(&inside), None);
        let outside = reading([0.0, 0.0, 61.0], [0.0; 3], [0.0; 3]); // −51 mm
        assert_eq!(map.outside_workspace(&outside), Some(0));
        // Identity: unlimited, nothing outside.
        let id = DeviceMap::identity(2);
        assert_eq!(id.outside_workspace(&outside), None);
        assert_eq!(id.device_forces(&[1e9, -2.0]).0[..2], [1e9, -2.0]);
    }

    /// The documented example stays valid (and says what it says).
    #[test]
    fn the_example_device_toml_parses() {
        let text = include_str!("../../deploy/devices/device.example.toml");
        let map = DeviceMap::from_toml_str(text, 3).unwrap();
        let [_, z, y] = map.axis_maps() else {
            panic!("three axes");
        };
        assert_eq!((z.index, z.sign, z.position_scale), (2, -1.0, 0.001));
        assert_eq!(
            (y.index, y.position_offset_m, y.force_limit_n),
            (1, -0.02, 3.3)
        );
        assert!(
            DeviceMap::from_toml_str(text, 1).is_err(),
            "three tables, one axis"
        );
    }

    #[test]
    fn every_bad_field_is_named() {
        let cases = [
            ("device_axes = 7\n[[axis]]\nindex = 0", "device_axes"),
            ("[[axis]]\nindex = 1", "axis[0].index"),
            ("[[axis]]\nindex = 0\nsign = 2", "axis[0].sign"),
            (
                "[[axis]]\nindex = 0\nposition_scale = 0",
                "axis[0].position_scale",
            ),
            (
                "[[axis]]\nindex = 0\nforce_scale = -1",
                "axis[0].force_scale",
            ),
            (
                "[[axis]]\nindex = 0\nforce_limit_n = nan",
                "axis[0].force_limit_n",
            ),
            (
                "[[axis]]\nindex = 0\nworkspace_m = [1, -1]",
                "axis[0].workspace_m",
            ),
            (
                "[[axis]]\nindex = 0\nposition_offset_m = inf",
                "axis[0].position_offset_m",
            ),
            ("[[axis]]\nindex = 0\nspeed = 1", "speed"),
            ("device_axes = 2", "axis"),
        ];
        for (text, field) in cases {
            let e = DeviceMap::from_toml_str(text, 1).unwrap_err();
            assert!(e.contains(field), "{text:?}: {e}");
        }
        let two = "device_axes = 2\n[[axis]]\nindex = 1\n[[axis]]\nindex = 1";
        let e = DeviceMap::from_toml_str(two, 2).unwrap_err();
        assert!(e.starts_with("axis[1].index"), "{e}");
        let missing = DeviceMap::load(Path::new("/nonexistent/device.toml"), 1).unwrap_err();
        assert!(missing.to_string().contains("--device-config"), "{missing}");
    }
}
