//! The trajectory viewer's lines: one a joint of the robot, each its own colour, for six and
//! seven joints, the values the joints' and the torques' own.

use rpar_core::RobotModel;
use rpar_robot::Trajectory;
use rpar_ui::plots::joint_series;

fn trajectory(robot: &RobotModel) -> Trajectory {
    let n = 25;
    let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.1).collect();
    let q: Vec<rpar_core::Joints> = (0..n)
        .map(|i| robot.home.map(|x| x + 0.02 * i as f64))
        .collect();
    Trajectory::new("leg", robot, &t, &q).expect("a trajectory")
}

#[test]
fn every_joint_of_six_and_seven_joint_arms_has_its_own_line_and_colour() {
    for (name, dof) in [("puma560", 6), ("panda", 7)] {
        let robot = RobotModel::load(name).expect("robot");
        let tr = trajectory(&robot);
        let (joints, torques) = joint_series(&tr);
        assert_eq!(joints.len(), dof, "{name}");
        assert_eq!(torques.len(), dof, "{name}");
        let mut colours: Vec<_> = joints.iter().map(|s| s.color).collect();
        colours.sort_by_key(|c| c.to_array());
        colours.dedup();
        assert_eq!(colours.len(), dof, "{name}: a colour a joint");
        for (j, (s, tau)) in joints.iter().zip(&torques).enumerate() {
            assert_eq!(s.name, format!("q{}", j + 1));
            assert_eq!(tau.name, format!("τ{}", j + 1));
            assert_eq!(s.color, tau.color, "a joint's two lines share its colour");
            for (i, (p, pt)) in s.points.iter().zip(&tau.points).enumerate() {
                assert_eq!(p[0], tr.t[i]);
                assert!((p[1] - tr.q[i][j].to_degrees()).abs() < 1e-12);
                assert!((pt[1] - robot.gravity_torque(&tr.q[i])[j]).abs() < 1e-9);
            }
        }
    }
}
