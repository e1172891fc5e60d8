//! ROS 2 trajectories as YAML: `trajectory_msgs/msg/JointTrajectory` and the MoveIt
//! `moveit_msgs/msg/RobotTrajectory` that wraps one.
//!
//! The message is written in YAML's flow style (one point a line), so that the same file is
//! both the argument of `ros2 topic pub … trajectory_msgs/msg/JointTrajectory "$(cat F)"` and,
//! inside braces, the `trajectory` of a `control_msgs/action/FollowJointTrajectory` goal:
//! `ros2 action send_goal … "{trajectory: $(cat F)}"`. `joint_names` are the robot file's (the
//! URDF's joint names); points are the timed path every `dt` seconds and at every waypoint,
//! with positions (rad), velocities (rad/s), accelerations (rad/s²) and `time_from_start`.

use std::fmt::Write as _;

use super::{ProgramError, ProgramPath};

fn floats(v: &crate::Joints, decimals: usize) -> String {
    let items: Vec<String> = v
        .iter()
        .map(|x| {
            let s = format!("{x:.decimals$}");
            // No negative zero, and always a decimal point, so YAML reads a float.
            if s.trim_start_matches('-')
                .chars()
                .all(|c| c == '0' || c == '.')
            {
                format!("{:.decimals$}", 0.0)
            } else {
                s
            }
        })
        .collect();
    format!("[{}]", items.join(", "))
}

/// A YAML flow scalar for a name: plain when it is safe, else single-quoted.
fn name(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '/')
        && s.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_');
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "''"))
    }
}

/// `(sec, nanosec)` of a duration (s), as `builtin_interfaces/Duration` holds it.
pub fn duration(t: f64) -> (i64, u32) {
    let ns = (t * 1e9).round() as i64;
    (
        ns.div_euclid(1_000_000_000),
        ns.rem_euclid(1_000_000_000) as u32,
    )
}

/// The message body (`{header: …, joint_names: …, points: […]}`), each line indented by
/// `indent`.
fn message(p: &ProgramPath, dt: f64, indent: &str) -> String {
    let names: Vec<String> = p.robot.joint_names().iter().map(|n| name(n)).collect();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{indent}{{header: {{stamp: {{sec: 0, nanosec: 0}}, frame_id: ''}},"
    );
    let _ = writeln!(s, "{indent} joint_names: [{}],", names.join(", "));
    let _ = writeln!(s, "{indent} points: [");
    let samples = p.sampled(dt);
    for (k, x) in samples.iter().enumerate() {
        let (sec, nanosec) = duration(x.t);
        let _ = writeln!(
            s,
            "{indent}  {{positions: {}, velocities: {}, accelerations: {}, effort: [], time_from_start: {{sec: {sec}, nanosec: {nanosec}}}}}{}",
            floats(&x.q, 9),
            floats(&x.qd, 9),
            floats(&x.qdd, 9),
            if k + 1 == samples.len() { "" } else { "," }
        );
    }
    let _ = write!(s, "{indent} ]}}");
    s
}

fn header(p: &ProgramPath, what: &str) -> String {
    format!(
        "# {what}. {}\n# {}; positions in rad, velocities in rad/s, accelerations in rad/s^2\n",
        p.provenance(),
        p.summary()
    )
}

/// `trajectory_msgs/msg/JointTrajectory` of `p`, sampled every `dt` seconds.
pub fn to_joint_trajectory(p: &ProgramPath, dt: f64) -> Result<String, ProgramError> {
    p.check()?;
    let mut s = header(p, "trajectory_msgs/msg/JointTrajectory");
    s.push_str(&message(p, dt, ""));
    s.push('\n');
    Ok(s)
}

/// `moveit_msgs/msg/RobotTrajectory` of `p`: its `joint_trajectory` and an empty
/// `multi_dof_joint_trajectory`.
pub fn to_robot_trajectory(p: &ProgramPath, dt: f64) -> Result<String, ProgramError> {
    p.check()?;
    let mut s = header(p, "moveit_msgs/msg/RobotTrajectory");
    s.push_str("{joint_trajectory:\n");
    s.push_str(&message(p, dt, "  "));
    s.push_str(",\n multi_dof_joint_trajectory: {header: {stamp: {sec: 0, nanosec: 0}, frame_id: ''}, joint_names: [], points: []}}\n");
    Ok(s)
}
