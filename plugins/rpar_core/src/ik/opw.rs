//! The closed-form solver for 6R arms with a spherical wrist (PUMA 560, ABB IRB 120, KUKA KR 6
//! and their kin), on the robot's DH chain. See the module documentation of [`super`] for the
//! derivation.

use nalgebra::{Matrix3, Vector3};

use super::{
    Elbow, IkBranch, IkError, Raw, SINGULAR_TOL, Shoulder, Singularity, Wrist, rx_sign, rz_cs, sgn,
    wrap_pi,
};
use crate::kinematics::{LinkFrame, alpha_sin_cos};
use crate::robot::DhChain;

/// Whether a DH chain has the structure this solver handles: `α2 = 0`,
/// `|α1| = |α3| = |α4| = |α5| = 90°`, `a4 = a5 = d5 = 0` and a non-zero upper arm and forearm.
pub(crate) fn fits(c: &DhChain) -> bool {
    let l = &c.dh;
    let right = |x: f64| (x.abs() - std::f64::consts::FRAC_PI_2).abs() < 1e-9;
    l[1].alpha.abs() < 1e-9
        && [0, 2, 3, 4].iter().all(|&i| right(l[i].alpha))
        && l[3].a.abs() < 1e-12
        && l[4].a.abs() < 1e-12
        && l[4].d.abs() < 1e-12
        && l[1].a.abs() > 1e-9
        && l[2].a.hypot(l[3].d) > 1e-9
}

/// The wrist centre (in DH frame 0) for the frame-6 pose `t06`, and `R06·Rx(α6)ᵀ`, of which
/// the wrist's `M = R03ᵀ·R06·Rx(α6)ᵀ` is made.
fn wrist_centre(chain: &DhChain, t06: &LinkFrame) -> (Vector3<f64>, Matrix3<f64>) {
    let l = &chain.dh;
    let (a6, d6) = (l[5].a, l[5].d);
    let (sa6, ca6) = alpha_sin_cos(l[5].alpha);
    let r06 = t06.r;
    let p = t06.p + r06 * Vector3::new(-a6, -d6 * sa6, -d6 * ca6);
    #[rustfmt::skip]
    let rx6t = Matrix3::new(1.0, 0.0, 0.0, 0.0, ca6, sa6, 0.0, -sa6, ca6);
    (p, r06 * rx6t)
}

/// `cos θ1, sin θ1` from `p_xy = Rz(θ1)·(r, −s1·D)` (`sd = s1·D`); the seed's angle where the
/// wrist centre is on axis 1.
fn shoulder_cos_sin(p: &Vector3<f64>, r: f64, sd: f64, seed1: f64) -> (f64, f64) {
    let n1 = r * r + sd * sd;
    if n1 > 0.0 {
        ((p.x * r - p.y * sd) / n1, (p.y * r + p.x * sd) / n1)
    } else {
        (seed1.cos(), seed1.sin())
    }
}

/// The wrist's angles `θ4, θ5, θ6` for the arm's `R03` (its columns) and
/// `M_base = R06·Rx(α6)ᵀ`, with `(s4, s5)` the signs of `α4` and `α5`: both wrists, or at the
/// wrist singularity (returned as `true`) the one with `θ4` kept at `seed4`.
fn wrist_angles(
    r03: &[Vector3<f64>; 3],
    m_base: &Matrix3<f64>,
    (s4, s5): (f64, f64),
    seed4: f64,
) -> (bool, Vec<([f64; 3], Wrist)>) {
    // The five entries of M = R03ᵀ·R06·Rx(α6)ᵀ the wrist needs (the whole M only at the wrist
    // singularity).
    let m = |i: usize, j: usize| r03[i].dot(&m_base.column(j));
    let (m02, m12, m22) = (m(0, 2), m(1, 2), m(2, 2));
    let c5 = -s4 * s5 * m22;
    let s5abs = (m02 * m02 + m12 * m12).sqrt();
    let wrist_sing = s5abs < SINGULAR_TOL;
    if s5abs > 1e-12 {
        let th5 = s5abs.atan2(c5);
        let th4 = (s5 * m12).atan2(s5 * m02);
        // Third row of M: s4·sin θ5·(cos θ6, −sin θ6).
        let th6 = (-s4 * m(2, 1)).atan2(s4 * m(2, 0));
        // The flipped wrist: θ4 + π, −θ5, θ6 + π.
        let pi = std::f64::consts::PI;
        (
            wrist_sing,
            vec![
                ([th4, th5, th6], Wrist::Positive),
                (
                    [wrap_pi(th4 + pi), -th5, wrap_pi(th6 + pi)],
                    Wrist::Negative,
                ),
            ],
        )
    } else {
        // Axes 4 and 6 aligned: keep θ4 at the seed, θ6 takes the rest.
        let th5 = if c5 >= 0.0 { 0.0 } else { std::f64::consts::PI };
        let th4 = seed4;
        let (sn5, cs5) = (th5.sin(), th5.cos());
        let mm = Matrix3::from_columns(r03).transpose() * m_base;
        let rest = (rz_cs(th4.cos(), th4.sin()) * rx_sign(s4) * rz_cs(cs5, sn5) * rx_sign(s5))
            .transpose()
            * mm;
        let th6 = rest[(1, 0)].atan2(rest[(0, 0)]);
        (wrist_sing, vec![([th4, th5, th6], Wrist::Positive)])
    }
}

/// Every closed-form solution as DH angles `θ` for the frame-6 pose `t06` (in DH frame 0);
/// `seed` holds the seed's `θ`, used where a singularity leaves an angle free.
pub(crate) fn solve(
    chain: &DhChain,
    t06: &LinkFrame,
    seed: &[f64; 6],
) -> Result<Vec<Raw>, IkError> {
    let l = &chain.dh;
    let (d1, a1) = (l[0].d, l[0].a);
    let a2 = l[1].a;
    let a3 = l[2].a;
    let d4 = l[3].d;
    let big_d = l[1].d + l[2].d;
    let (s1, s3, s4, s5) = (
        sgn(l[0].alpha),
        sgn(l[2].alpha),
        sgn(l[3].alpha),
        sgn(l[4].alpha),
    );
    let (p, m_base) = wrist_centre(chain, t06);

    let rho2 = p.x * p.x + p.y * p.y;
    let r2 = super::reach_past_offset(
        rho2,
        big_d,
        "the wrist centre lies inside the shoulder-offset cylinder about axis 1",
    )?;
    let r_abs = r2.sqrt();
    let shoulder_sing = r_abs < SINGULAR_TOL;
    let big_l2 = a3 * a3 + d4 * d4;
    let big_l = big_l2.sqrt();
    // ψ = atan2(s3·d4, a3) by its cosine and sine.
    let (cpsi, spsi) = (a3 / big_l, s3 * d4 / big_l);
    let psi = spsi.atan2(cpsi);

    let mut out = Vec::with_capacity(8);
    let mut shortfall = f64::INFINITY;
    let n_shoulders = if r_abs > 0.0 { 2 } else { 1 };
    for k in 0..n_shoulders {
        let (sr, shoulder) = if k == 0 {
            (1.0, Shoulder::Front)
        } else {
            (-1.0, Shoulder::Back)
        };
        let r = sr * r_abs;
        let (c1, sn1) = shoulder_cos_sin(&p, r, s1 * big_d, seed[0]);
        let th1 = sn1.atan2(c1);
        let x = r - a1;
        let y = s1 * (p.z - d1);
        let w2 = x * x + y * y;
        let c = match super::elbow_cosine(w2, a2, (big_l, big_l2)) {
            Ok(c) => c,
            Err(s) => {
                shortfall = shortfall.min(s);
                continue;
            }
        };
        let sabs = (1.0 - c * c).max(0.0).sqrt();
        let elbow_sing = sabs < SINGULAR_TOL;
        let ac = c.acos();
        let n_elbows = if sabs > 0.0 { 2 } else { 1 };
        for e in [1.0, -1.0].into_iter().take(n_elbows) {
            // θ3 = ψ + e·acos(c): cosine and sine by angle addition.
            let (cd, sd) = (c, e * sabs);
            let cs3 = cpsi * cd - spsi * sd;
            let sn3 = spsi * cd + cpsi * sd;
            let th3 = wrap_pi(psi + e * ac);
            let big_a = a2 + a3 * cs3 + s3 * d4 * sn3;
            let big_b = a3 * sn3 - s3 * d4 * cs3;
            // θ2 = atan2(Y, X) − atan2(B, A); |(A, B)| = |(X, Y)|.
            let (c2, sn2) = if w2 > 0.0 {
                ((x * big_a + y * big_b) / w2, (y * big_a - x * big_b) / w2)
            } else {
                (1.0, 0.0)
            };
            let th2 = sn2.atan2(c2);
            // Elbow up/down: the side of the shoulder–wrist line the elbow is on, "up"
            // meaning world +z (the arm plane's +s1·Y direction).
            let side = sgn(s1 * x) * (x * sn2 - y * c2);
            let elbow = if side >= 0.0 { Elbow::Up } else { Elbow::Down };

            let (c23, s23) = (c2 * cs3 - sn2 * sn3, sn2 * cs3 + c2 * sn3);
            // R03 = Rz(θ1)·Rx(±90°)·Rz(θ2 + θ3)·Rx(±90°), column by column.
            let r03 = [
                Vector3::new(c1 * c23, sn1 * c23, s1 * s23),
                Vector3::new(s1 * s3 * sn1, -s1 * s3 * c1, 0.0),
                Vector3::new(s3 * s23 * c1, s3 * s23 * sn1, -s1 * s3 * c23),
            ];
            let (wrist_sing, wrists) = wrist_angles(&r03, &m_base, (s4, s5), seed[3]);
            let singular = Singularity {
                shoulder: shoulder_sing,
                elbow: elbow_sing,
                wrist: wrist_sing,
                jacobian: false,
            };
            for ([th4, th5, th6], wrist) in wrists {
                out.push((
                    [th1, th2, th3, th4, th5, th6],
                    IkBranch {
                        shoulder,
                        elbow,
                        wrist,
                    },
                    singular,
                ));
            }
        }
    }
    if out.is_empty() {
        return Err(IkError::OutOfReach {
            reason: "the wrist centre is farther than the stretched arm or nearer than the folded arm",
            shortfall,
        });
    }
    Ok(out)
}
