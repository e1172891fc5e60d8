//! Registering the real robot to base B, so that a program made in AR runs where it was drawn.
//!
//! Two ways in:
//!
//! - **Robot poses and marker observations, `A_i·Y = X·B_i`.** A marker is fixed to the flange
//!   and seen in the observation frame O (B). At each of N poses, `A_i = base_T_flange` comes
//!   from the robot model's FK and `B_i = O_T_marker` from the tracker. The unknowns are
//!   `X = base_T_O` and `Y = flange_T_marker`. A closed-form start (the rotations from the null
//!   vector of the stacked Kronecker system `R_A·R_Y = R_X·R_B`, then the translations by linear
//!   least squares, as in Shah's method) is refined by Levenberg–Marquardt over both transforms
//!   with a Huber loss; pairs far above the median residual are flagged and left out.
//! - **Touched points.** The robot's tool and the probe tip touch the same N ≥ 3 points; a rigid
//!   fit (Kabsch, no scale) of the tool positions in the robot's base to the tip positions in B
//!   gives the mount.
//!
//! Both give the mount `B_T_base` (the scene's `robot.mount`). What cannot determine it is
//! refused with the reason: too few poses or points, rotations about one axis only, collinear or
//! coincident points, a residual too large for a rigid fit.

use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::Pose;

/// Why a registration cannot be solved.
#[derive(Clone, Debug, PartialEq, thiserror::Error, Serialize)]
#[non_exhaustive]
pub enum RegisterError {
    /// Fewer poses or points than the solve needs.
    #[error("registration needs at least {needed} {what}, found {found}")]
    TooFew {
        /// Poses or points.
        what: &'static str,
        /// The least that determines the answer.
        needed: usize,
        /// How many were given.
        found: usize,
    },
    /// The flange's rotations between the poses do not span two independent axes, so the
    /// rotation about that axis (and the offset along it) is unobservable.
    #[error(
        "the robot's rotations between the poses do not span two independent axes (the axes of the relative rotations lie within {spread_deg:.1}° of one line, and at least {needed_deg:.0}° is needed): the rotation about that axis cannot be determined; add poses that turn the wrist about a second axis"
    )]
    OneAxis {
        /// How far the relative rotation axes spread about their mean line (degrees).
        spread_deg: f64,
        /// The spread needed (degrees).
        needed_deg: f64,
    },
    /// The touch points do not span a plane.
    #[error(
        "the touch points are {shape}: they spread {spread_mm:.1} mm across their best line, and at least {needed_mm:.0} mm is needed to fix the rotation; touch points that span a triangle"
    )]
    Degenerate {
        /// `coincident` or `collinear`.
        shape: &'static str,
        /// The spread of the points off their best line (mm); for coincident points, their
        /// spread along it.
        spread_mm: f64,
        /// The spread needed (mm).
        needed_mm: f64,
    },
    /// The best rigid fit leaves residuals no rigid transform explains.
    #[error(
        "the residual is {rms_mm:.1} mm RMS, more than the {max_mm:.1} mm a rigid fit of good data leaves: a pose, a point or the robot model is wrong (worst: {worst} at {worst_mm:.1} mm)"
    )]
    Residual {
        /// RMS residual (mm).
        rms_mm: f64,
        /// The largest accepted (mm).
        max_mm: f64,
        /// The worst pair or point (0-based).
        worst: usize,
        /// Its residual (mm).
        worst_mm: f64,
    },
}

/// One robot pose with its observation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pair {
    /// `A_i = base_T_flange`, from the robot model's FK.
    pub robot: Pose,
    /// `B_i = O_T_marker`, the observed marker in the observation frame.
    pub observed: Pose,
}

/// Settings of a registration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RegisterSettings {
    /// A rotation residual counts as the displacement it makes at this distance (m), so that
    /// one loss weighs millimetres and degrees: 0.3 m makes 0.1° count as 0.5 mm.
    pub lever_m: f64,
    /// A pair or point is an outlier when its residual is over this many times the median.
    pub outlier_factor: f64,
    /// Residuals below these are never outliers (mm, degrees).
    pub outlier_floor_mm: f64,
    /// See `outlier_floor_mm`.
    pub outlier_floor_deg: f64,
    /// Largest RMS residual of the inliers (mm) that is still a rigid fit.
    pub max_rms_mm: f64,
    /// Least spread of the relative rotation axes (degrees).
    pub min_axis_spread_deg: f64,
    /// Least spread of the touch points off their best line (mm).
    pub min_point_spread_mm: f64,
}

impl Default for RegisterSettings {
    fn default() -> Self {
        Self {
            lever_m: 0.3,
            outlier_factor: 3.0,
            outlier_floor_mm: 0.5,
            outlier_floor_deg: 0.05,
            max_rms_mm: 5.0,
            min_axis_spread_deg: 5.0,
            min_point_spread_mm: 10.0,
        }
    }
}

/// One pair's or point's residual.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Residual {
    /// Position (mm).
    pub mm: f64,
    /// Rotation (degrees; 0 for touch points).
    pub deg: f64,
}

/// A solved registration.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Registration {
    /// `B_T_base`: where the robot's base stands in B (the scene's `robot.mount`).
    #[serde(skip)]
    pub mount: Pose,
    /// `flange_T_marker` (pairs only; the identity for touch points).
    #[serde(skip)]
    pub marker_in_flange: Pose,
    /// RMS residual of the inliers (mm).
    pub rms_mm: f64,
    /// RMS rotation residual of the inliers (degrees; 0 for touch points).
    pub rms_deg: f64,
    /// Every pair's or point's residual, in input order.
    pub per_pair: Vec<Residual>,
    /// Pairs or points left out as outliers (0-based).
    pub outliers: Vec<usize>,
    /// 1σ uncertainty of the mount's position (mm, the root of the covariance's trace).
    pub sigma_mm: f64,
    /// 1σ uncertainty of the mount's rotation (degrees, likewise).
    pub sigma_deg: f64,
    /// How it was solved.
    pub method: &'static str,
}

/// What a registration leaves of the robot's position error, offered as eq. (3)'s robot margin
/// `a` (m): its RMS residual plus three standard deviations of the mount (both mm).
pub fn margin_a(rms_mm: f64, sigma_mm: f64) -> f64 {
    (rms_mm + 3.0 * sigma_mm) * 1e-3
}

impl Registration {
    /// [`margin_a`] of this registration (m).
    pub fn margin_a(&self) -> f64 {
        margin_a(self.rms_mm, self.sigma_mm)
    }
}

/// A recorded pair as a row of a pairs CSV: the real robot's joints (rad) and the flange
/// marker's observed pose in B.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointPair {
    /// Joints (rad).
    pub q: crate::robot::Joints,
    /// `B_T_marker`.
    pub observed: Pose,
}

/// The columns of a pairs CSV for `dof` joints: `q1..qn` (rad), then the observed marker's
/// position `x,y,z` (m) and orientation `qw,qx,qy,qz`.
pub fn pairs_csv_columns(dof: usize) -> Vec<String> {
    (1..=dof)
        .map(|i| format!("q{i}"))
        .chain(["x", "y", "z", "qw", "qx", "qy", "qz"].map(String::from))
        .collect()
}

/// Reads a pairs CSV ([`pairs_csv_columns`]); a zero quaternion is refused with its line.
pub fn parse_pairs_csv(
    text: &str,
    path: &str,
    dof: usize,
) -> Result<Vec<(usize, JointPair)>, crate::io::CsvError> {
    let cols = pairs_csv_columns(dof);
    let names: Vec<&str> = cols.iter().map(String::as_str).collect();
    crate::io::parse_csv(text, path, &names)?
        .into_iter()
        .map(|(line, v)| {
            let observed = crate::pose::from_xyz_wxyz(
                [v[dof], v[dof + 1], v[dof + 2]],
                [v[dof + 3], v[dof + 4], v[dof + 5], v[dof + 6]],
            )
            .ok_or_else(|| crate::io::CsvError {
                path: path.to_string(),
                line,
                message: "the quaternion qw,qx,qy,qz must not be zero".into(),
            })?;
            Ok((
                line,
                JointPair {
                    q: crate::robot::Joints::from_slice(&v[..dof]),
                    observed,
                },
            ))
        })
        .collect()
}

/// Pairs as a pairs CSV, with its header.
pub fn format_pairs_csv(dof: usize, pairs: &[JointPair]) -> String {
    let cols = pairs_csv_columns(dof);
    let names: Vec<&str> = cols.iter().map(String::as_str).collect();
    crate::io::format_csv(
        &names,
        pairs.iter().map(|p| {
            p.q.iter()
                .copied()
                .chain(crate::pose::to_xyz_wxyz(&p.observed))
                .collect()
        }),
    )
}

fn huber_weight(r: f64, k: f64) -> f64 {
    if r <= k { 1.0 } else { k / r }
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.is_empty() {
        return 0.0;
    }
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// The rotation nearest to `m` (Frobenius), through its SVD.
fn nearest_rotation(m: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return Matrix3::identity();
    };
    let d = (u * vt).determinant().signum();
    u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * vt
}

fn pose_from(r: &Matrix3<f64>, t: &Vector3<f64>) -> Pose {
    Pose::from_parts(
        Translation3::from(*t),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r)),
    )
}

/// The spread of the relative rotation axes of the flange about their mean line (degrees): the
/// angle whose sine squared is the second eigenvalue of the axes' scatter, over every pair of
/// poses that turns the flange by more than 2°. 0 when fewer than two such pairs exist.
pub fn rotation_axis_spread_deg(robot: &[Pose]) -> f64 {
    let mut scatter = Matrix3::zeros();
    let mut n = 0.0;
    for i in 0..robot.len() {
        for j in i + 1..robot.len() {
            let rel = robot[i].rotation.inverse() * robot[j].rotation;
            if let Some((axis, angle)) = rel.axis_angle()
                && angle > 2f64.to_radians()
            {
                scatter += axis.into_inner() * axis.into_inner().transpose();
                n += 1.0;
            }
        }
    }
    if n < 2.0 {
        return 0.0;
    }
    let mut ev: Vec<f64> = (scatter / n)
        .symmetric_eigenvalues()
        .iter()
        .copied()
        .collect();
    ev.sort_by(|a, b| b.total_cmp(a));
    ev[1].clamp(0.0, 1.0).sqrt().asin().to_degrees()
}

/// The closed-form start: rotations from the Kronecker null vector, translations by least
/// squares. Returns `(X = base_T_O, Y = flange_T_marker)`.
pub fn closed_form(pairs: &[Pair]) -> (Pose, Pose) {
    // vec(R_A·R_Y) = (I ⊗ R_A)·vec(R_Y) and vec(R_X·R_B) = (R_Bᵀ ⊗ I)·vec(R_X), column-major.
    let i3 = Matrix3::<f64>::identity();
    let mut normal = DMatrix::<f64>::zeros(18, 18);
    for p in pairs {
        let ra = p.robot.rotation.to_rotation_matrix().into_inner();
        let rb = p.observed.rotation.to_rotation_matrix().into_inner();
        let mut k = DMatrix::<f64>::zeros(9, 18);
        k.view_mut((0, 0), (9, 9)).copy_from(&i3.kronecker(&ra));
        k.view_mut((0, 9), (9, 9))
            .copy_from(&(-rb.transpose().kronecker(&i3)));
        normal += k.transpose() * &k;
    }
    let eig = normal.symmetric_eigen();
    let smallest = (0..18)
        .min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))
        .unwrap_or(0);
    let v = eig.eigenvectors.column(smallest);
    let ry = Matrix3::from_iterator(v.rows(0, 9).iter().copied());
    let rx = Matrix3::from_iterator(v.rows(9, 9).iter().copied());
    // The null vector's scale and sign are free: det(R) = 1 fixes both.
    let det = rx.determinant();
    let s = det.signum() * det.abs().cbrt().max(1e-300);
    let (rx, ry) = (nearest_rotation(&(rx / s)), nearest_rotation(&(ry / s)));
    // R_A·t_Y − t_X = R_X·t_B − t_A.
    let mut m = DMatrix::<f64>::zeros(3 * pairs.len(), 6);
    let mut b = DVector::<f64>::zeros(3 * pairs.len());
    for (i, p) in pairs.iter().enumerate() {
        let ra = p.robot.rotation.to_rotation_matrix().into_inner();
        m.view_mut((3 * i, 0), (3, 3)).copy_from(&ra);
        m.view_mut((3 * i, 3), (3, 3)).copy_from(&(-i3));
        let rhs = rx * p.observed.translation.vector - p.robot.translation.vector;
        b.rows_mut(3 * i, 3).copy_from(&rhs);
    }
    let sol = m
        .svd(true, true)
        .solve(&b, 1e-12)
        .unwrap_or_else(|_| DVector::zeros(6));
    let ty = Vector3::new(sol[0], sol[1], sol[2]);
    let tx = Vector3::new(sol[3], sol[4], sol[5]);
    (pose_from(&rx, &tx), pose_from(&ry, &ty))
}

/// `pose · T(v) · R(ω)` for a 6-vector `[v, ω]`: a move of `pose` in its own frame.
fn nudged(pose: &Pose, d: &[f64]) -> Pose {
    let delta = Pose::from_parts(
        Translation3::new(d[0], d[1], d[2]),
        UnitQuaternion::from_scaled_axis(Vector3::new(d[3], d[4], d[5])),
    );
    pose * delta
}

/// A pair's residual with the mount `M = B_T_base` and `Y`: the observed marker against the one
/// the robot puts there, `M·A·Y`, as `[Δp (m), lever·θ (m)]` in the observation frame.
fn pair_residual(mount: &Pose, y: &Pose, p: &Pair, lever: f64) -> [f64; 6] {
    let predicted = mount * p.robot * y;
    let dp = predicted.translation.vector - p.observed.translation.vector;
    let dr = (p.observed.rotation.inverse() * predicted.rotation).scaled_axis() * lever;
    [dp.x, dp.y, dp.z, dr.x, dr.y, dr.z]
}

/// The stacked weighted residuals and their Jacobian over `[mount (6), y (6)]` (central
/// differences), for the pairs with a non-zero weight.
fn residuals_and_jacobian(
    mount: &Pose,
    y: &Pose,
    pairs: &[Pair],
    weights: &[f64],
    lever: f64,
) -> (DVector<f64>, DMatrix<f64>) {
    let rows: Vec<usize> = (0..pairs.len()).filter(|&i| weights[i] > 0.0).collect();
    let mut r = DVector::zeros(6 * rows.len());
    let mut j = DMatrix::zeros(6 * rows.len(), 12);
    let h = 1e-7;
    for (row, &i) in rows.iter().enumerate() {
        let w = weights[i].sqrt();
        let r0 = pair_residual(mount, y, &pairs[i], lever);
        for k in 0..6 {
            r[6 * row + k] = w * r0[k];
        }
        for c in 0..12 {
            let mut d = [0.0; 6];
            d[c % 6] = h;
            let minus = d.map(|v| -v);
            let (rp, rm) = if c < 6 {
                (
                    pair_residual(&nudged(mount, &d), y, &pairs[i], lever),
                    pair_residual(&nudged(mount, &minus), y, &pairs[i], lever),
                )
            } else {
                (
                    pair_residual(mount, &nudged(y, &d), &pairs[i], lever),
                    pair_residual(mount, &nudged(y, &minus), &pairs[i], lever),
                )
            };
            for k in 0..6 {
                j[(6 * row + k, c)] = w * (rp[k] - rm[k]) / (2.0 * h);
            }
        }
    }
    (r, j)
}

/// Levenberg–Marquardt over the mount and `Y`, with the pairs' weights fixed.
fn refine_pairs(mount: &mut Pose, y: &mut Pose, pairs: &[Pair], weights: &[f64], lever: f64) {
    let mut mu = 1e-6;
    for _ in 0..50 {
        let (r, j) = residuals_and_jacobian(mount, y, pairs, weights, lever);
        let f = r.norm_squared();
        let jtj = j.transpose() * &j;
        let g = j.transpose() * &r;
        let mut stepped = false;
        for _ in 0..10 {
            let a = &jtj + DMatrix::identity(12, 12) * (mu * (1.0 + jtj.diagonal().max()));
            let Some(ch) = a.cholesky() else {
                mu *= 10.0;
                continue;
            };
            let d = ch.solve(&(-&g));
            let (m2, y2) = (
                nudged(mount, &d.as_slice()[..6]),
                nudged(y, &d.as_slice()[6..]),
            );
            let (r2, _) = residuals_and_jacobian(&m2, &y2, pairs, weights, lever);
            if r2.norm_squared() < f {
                *mount = m2;
                *y = y2;
                mu = (mu / 10.0).max(1e-12);
                stepped = d.norm() > 1e-12;
                break;
            }
            mu *= 10.0;
        }
        if !stepped {
            break;
        }
    }
}

/// 1σ of the mount from the Jacobian: `cov = σ²·(JᵀJ)⁻¹`, with `σ²` the residuals' sum of
/// squares over the degrees of freedom; the mount's parameters are the first six columns,
/// `[v (m), ω (rad)]` in its own frame. Returns the roots of the position and rotation blocks'
/// traces (mm, degrees); infinite when `JᵀJ` is singular.
fn mount_sigma(r: &DVector<f64>, j: &DMatrix<f64>) -> (f64, f64) {
    let dof = (r.len() as f64 - j.ncols() as f64).max(1.0);
    let var = r.norm_squared() / dof;
    match (j.transpose() * j).try_inverse() {
        Some(inv) => {
            let cov = inv * var;
            let pos: f64 = (0..3).map(|k| cov[(k, k)]).sum();
            let rot: f64 = (3..6).map(|k| cov[(k, k)]).sum();
            (pos.max(0.0).sqrt() * 1e3, rot.max(0.0).sqrt().to_degrees())
        }
        None => (f64::INFINITY, f64::INFINITY),
    }
}

fn residual_of(mount: &Pose, y: &Pose, p: &Pair) -> Residual {
    let predicted = mount * p.robot * y;
    let (mm, rad) = crate::pose::distance(&predicted, &p.observed);
    Residual {
        mm: mm * 1e3,
        deg: rad.to_degrees(),
    }
}

/// Registration from robot poses and marker observations (`A_i·Y = X·B_i`).
pub fn register_pairs(pairs: &[Pair], s: &RegisterSettings) -> Result<Registration, RegisterError> {
    if pairs.len() < 3 {
        return Err(RegisterError::TooFew {
            what: "robot poses",
            needed: 3,
            found: pairs.len(),
        });
    }
    let robot: Vec<Pose> = pairs.iter().map(|p| p.robot).collect();
    let spread = rotation_axis_spread_deg(&robot);
    if spread < s.min_axis_spread_deg {
        return Err(RegisterError::OneAxis {
            spread_deg: spread,
            needed_deg: s.min_axis_spread_deg,
        });
    }
    let (x, mut y) = closed_form(pairs);
    let mut mount = x.inverse();
    // Robust refinement: Huber weights from the residuals' median, a few rounds.
    let mut weights = vec![1.0; pairs.len()];
    for _ in 0..4 {
        refine_pairs(&mut mount, &mut y, pairs, &weights, s.lever_m);
        let norms: Vec<f64> = pairs
            .iter()
            .map(|p| {
                let r = pair_residual(&mount, &y, p, s.lever_m);
                r.iter().map(|v| v * v).sum::<f64>().sqrt()
            })
            .collect();
        let k = 1.345 * (1.4826 * median(&norms)).max(1e-6);
        weights = norms.iter().map(|&n| huber_weight(n, k)).collect();
    }
    // Outliers: far above the median in position or rotation, and above the floors.
    let per: Vec<Residual> = pairs.iter().map(|p| residual_of(&mount, &y, p)).collect();
    let med_mm = median(&per.iter().map(|r| r.mm).collect::<Vec<_>>());
    let med_deg = median(&per.iter().map(|r| r.deg).collect::<Vec<_>>());
    let outliers: Vec<usize> = (0..pairs.len())
        .filter(|&i| {
            (per[i].mm > s.outlier_factor * med_mm && per[i].mm > s.outlier_floor_mm)
                || (per[i].deg > s.outlier_factor * med_deg && per[i].deg > s.outlier_floor_deg)
        })
        .collect();
    let inlier_weights: Vec<f64> = (0..pairs.len())
        .map(|i| if outliers.contains(&i) { 0.0 } else { 1.0 })
        .collect();
    if pairs.len() - outliers.len() < 3 {
        return Err(RegisterError::TooFew {
            what: "robot poses that agree with each other",
            needed: 3,
            found: pairs.len() - outliers.len(),
        });
    }
    refine_pairs(&mut mount, &mut y, pairs, &inlier_weights, s.lever_m);
    let per: Vec<Residual> = pairs.iter().map(|p| residual_of(&mount, &y, p)).collect();
    let inliers: Vec<usize> = (0..pairs.len()).filter(|i| !outliers.contains(i)).collect();
    let rms = |f: &dyn Fn(&Residual) -> f64| {
        (inliers.iter().map(|&i| f(&per[i]).powi(2)).sum::<f64>() / inliers.len() as f64).sqrt()
    };
    let (rms_mm, rms_deg) = (rms(&|r| r.mm), rms(&|r| r.deg));
    if rms_mm > s.max_rms_mm {
        let worst = (0..pairs.len())
            .max_by(|&a, &b| per[a].mm.total_cmp(&per[b].mm))
            .unwrap_or(0);
        return Err(RegisterError::Residual {
            rms_mm,
            max_mm: s.max_rms_mm,
            worst,
            worst_mm: per[worst].mm,
        });
    }
    let (r, j) = residuals_and_jacobian(&mount, &y, pairs, &inlier_weights, s.lever_m);
    let (sigma_mm, sigma_deg) = mount_sigma(&r, &j);
    Ok(Registration {
        mount,
        marker_in_flange: y,
        rms_mm,
        rms_deg,
        per_pair: per,
        outliers,
        sigma_mm,
        sigma_deg,
        method: "closed form (Kronecker rotations, least-squares translations), then Levenberg–Marquardt over both transforms with a Huber loss",
    })
}

/// The rigid transform `T` (no scale) that minimises `Σ |T·from_i − to_i|²` (Kabsch).
pub fn kabsch(from: &[Vector3<f64>], to: &[Vector3<f64>]) -> Pose {
    let n = from.len().min(to.len()).max(1) as f64;
    let cf = from.iter().sum::<Vector3<f64>>() / n;
    let ct = to.iter().sum::<Vector3<f64>>() / n;
    let h: Matrix3<f64> = from
        .iter()
        .zip(to)
        .map(|(a, b)| (a - cf) * (b - ct).transpose())
        .sum();
    let svd = h.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return Pose::identity();
    };
    let v = vt.transpose();
    let d = (v * u.transpose()).determinant().signum();
    let r = v * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    pose_from(&r, &(ct - r * cf))
}

/// How far points spread: `(along their best line, off it)` (m), the first two singular values
/// of the centred points over `√N`.
fn point_spread(p: &[Vector3<f64>]) -> (f64, f64) {
    let n = p.len().max(1) as f64;
    let c = p.iter().sum::<Vector3<f64>>() / n;
    let scatter: Matrix3<f64> = p.iter().map(|q| (q - c) * (q - c).transpose()).sum();
    let mut ev: Vec<f64> = (scatter / n)
        .symmetric_eigenvalues()
        .iter()
        .copied()
        .collect();
    ev.sort_by(|a, b| b.total_cmp(a));
    (ev[0].max(0.0).sqrt(), ev[1].max(0.0).sqrt())
}

/// Registration from touched points: the robot's tool positions in its base frame and the probe
/// tip's positions in B, point for point.
pub fn register_points(
    robot: &[Vector3<f64>],
    probe: &[Vector3<f64>],
    s: &RegisterSettings,
) -> Result<Registration, RegisterError> {
    let n = robot.len().min(probe.len());
    if n < 3 {
        return Err(RegisterError::TooFew {
            what: "touch points",
            needed: 3,
            found: n,
        });
    }
    let needed = s.min_point_spread_mm * 1e-3;
    for pts in [robot, probe] {
        let (along, off) = point_spread(&pts[..n]);
        if along < needed {
            return Err(RegisterError::Degenerate {
                shape: "coincident",
                spread_mm: along * 1e3,
                needed_mm: s.min_point_spread_mm,
            });
        }
        if off < needed {
            return Err(RegisterError::Degenerate {
                shape: "collinear",
                spread_mm: off * 1e3,
                needed_mm: s.min_point_spread_mm,
            });
        }
    }
    let mount = kabsch(&robot[..n], &probe[..n]);
    let per: Vec<Residual> = (0..n)
        .map(|i| Residual {
            mm: (mount * nalgebra::Point3::from(robot[i]) - nalgebra::Point3::from(probe[i]))
                .norm()
                * 1e3,
            deg: 0.0,
        })
        .collect();
    let rms_mm = (per.iter().map(|r| r.mm * r.mm).sum::<f64>() / n as f64).sqrt();
    let worst = (0..n)
        .max_by(|&a, &b| per[a].mm.total_cmp(&per[b].mm))
        .unwrap_or(0);
    if rms_mm > s.max_rms_mm {
        return Err(RegisterError::Residual {
            rms_mm,
            max_mm: s.max_rms_mm,
            worst,
            worst_mm: per[worst].mm,
        });
    }
    let med = median(&per.iter().map(|r| r.mm).collect::<Vec<_>>());
    let outliers = (0..n)
        .filter(|&i| per[i].mm > s.outlier_factor * med && per[i].mm > s.outlier_floor_mm)
        .collect();
    // The Jacobian of the residuals `M·p_i − q_i` over a move of the mount in its own frame.
    let point_residuals = |m: &Pose| {
        DVector::from_iterator(
            3 * n,
            (0..n).flat_map(|i| {
                (m * nalgebra::Point3::from(robot[i]) - nalgebra::Point3::from(probe[i]))
                    .iter()
                    .copied()
                    .collect::<Vec<_>>()
            }),
        )
    };
    let r = point_residuals(&mount);
    let h = 1e-7;
    let mut j = DMatrix::zeros(3 * n, 6);
    for c in 0..6 {
        let mut d = [0.0; 6];
        d[c] = h;
        let plus = point_residuals(&nudged(&mount, &d));
        d[c] = -h;
        let minus = point_residuals(&nudged(&mount, &d));
        j.set_column(c, &((plus - minus) / (2.0 * h)));
    }
    let (sigma_mm, sigma_deg) = mount_sigma(&r, &j);
    Ok(Registration {
        mount,
        marker_in_flange: Pose::identity(),
        rms_mm,
        rms_deg: 0.0,
        per_pair: per,
        outliers,
        sigma_mm,
        sigma_deg,
        method: "rigid fit of the touched points (Kabsch, no scale)",
    })
}

/// Synthetic pairs for tests, benchmarks and trying the command: `n` flange poses spread over a
/// 0.4 m box in front of the robot, tool down and the wrist turned 10–40° about random axes, each
/// observed as `mount·A·marker` with Gaussian noise of `mm` and `deg` per axis.
pub fn synthetic_pairs(
    mount: &Pose,
    marker_in_flange: &Pose,
    n: usize,
    mm: f64,
    deg: f64,
    seed: u64,
) -> Vec<Pair> {
    let mut rng = crate::rng::SplitMix64::new(seed);
    let down = UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
    (0..n)
        .map(|_| {
            let p = Vector3::new(
                rng.range(0.2, 0.6),
                rng.range(-0.2, 0.2),
                rng.range(0.2, 0.6),
            );
            let axis = Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
            let turn = UnitQuaternion::from_scaled_axis(axis * rng.range(10.0, 40.0).to_radians());
            let robot = Pose::from_parts(Translation3::from(p), down * turn);
            let exact = mount * robot * marker_in_flange;
            let dt = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * mm * 1e-3;
            let dr = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * deg.to_radians();
            let observed = Pose::from_parts(
                Translation3::from(exact.translation.vector + dt),
                UnitQuaternion::from_scaled_axis(dr) * exact.rotation,
            );
            Pair { robot, observed }
        })
        .collect()
}
