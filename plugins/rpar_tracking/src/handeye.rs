//! OpenCV's robot-world/hand-eye calibration (`calibrateRobotWorldHandEye`, in 4.6's calib3d),
//! as a second opinion beside the core's registration (`rpar_core::register`), which solves the
//! same `A_i·Y = X·B_i` in closed form and then refines it robustly.

use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use opencv::calib3d;
use opencv::core::{Mat, Vector};
use opencv::prelude::*;
use rpar_core::Pose;
use rpar_core::register::Pair;

use crate::TrackingError;

/// Which closed form OpenCV runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Shah (2013).
    Shah,
    /// Li, Wang and Wu (2010).
    Li,
}

fn rotation_mat(p: &Pose) -> Result<Mat, TrackingError> {
    let r = p.rotation.to_rotation_matrix().into_inner();
    let rows: Vec<Vec<f64>> = (0..3)
        .map(|i| (0..3).map(|j| r[(i, j)]).collect())
        .collect();
    Ok(Mat::from_slice_2d(&rows)?)
}

fn translation_mat(p: &Pose) -> Result<Mat, TrackingError> {
    let t = p.translation.vector;
    Ok(Mat::from_slice_2d(&[vec![t.x], vec![t.y], vec![t.z]])?)
}

fn pose_from_mats(r: &Mat, t: &Mat) -> Result<Pose, TrackingError> {
    let mut m = Matrix3::zeros();
    for i in 0..3 {
        for j in 0..3 {
            m[(i, j)] = *r.at_2d::<f64>(i as i32, j as i32)?;
        }
    }
    let v = Vector3::new(
        *t.at_2d::<f64>(0, 0)?,
        *t.at_2d::<f64>(1, 0)?,
        *t.at_2d::<f64>(2, 0)?,
    );
    Ok(Pose::from_parts(
        Translation3::from(v),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&m)),
    ))
}

/// `(X = base_T_O, Y = flange_T_marker)` from OpenCV. Its form is `A·X' = Z'·B` with
/// `A = cTw`, `X' = wTb`, `Z' = cTg`, `B = gTb`; rpar's `A_i·Y = X·B_i` is the same equation
/// with `A = A_i` (base_T_flange), `X' = Y`, `Z' = X` and `B = B_i` (O_T_marker).
pub fn robot_world_hand_eye(pairs: &[Pair], method: Method) -> Result<(Pose, Pose), TrackingError> {
    if pairs.len() < 3 {
        return Err(TrackingError::Invalid(format!(
            "calibrateRobotWorldHandEye needs at least 3 pairs, found {}",
            pairs.len()
        )));
    }
    let (mut ra, mut ta, mut rb, mut tb) = (
        Vector::<Mat>::new(),
        Vector::<Mat>::new(),
        Vector::<Mat>::new(),
        Vector::<Mat>::new(),
    );
    for p in pairs {
        ra.push(rotation_mat(&p.robot)?);
        ta.push(translation_mat(&p.robot)?);
        rb.push(rotation_mat(&p.observed)?);
        tb.push(translation_mat(&p.observed)?);
    }
    let (mut r_y, mut t_y, mut r_x, mut t_x) = (
        Mat::default(),
        Mat::default(),
        Mat::default(),
        Mat::default(),
    );
    let method = match method {
        Method::Shah => {
            calib3d::RobotWorldHandEyeCalibrationMethod::CALIB_ROBOT_WORLD_HAND_EYE_SHAH
        }
        Method::Li => calib3d::RobotWorldHandEyeCalibrationMethod::CALIB_ROBOT_WORLD_HAND_EYE_LI,
    };
    calib3d::calibrate_robot_world_hand_eye(
        &ra, &ta, &rb, &tb, &mut r_y, &mut t_y, &mut r_x, &mut t_x, method,
    )?;
    Ok((pose_from_mats(&r_x, &t_x)?, pose_from_mats(&r_y, &t_y)?))
}
