//! The closed-form solver for 6R arms whose axes 2, 3 and 4 are parallel (Universal Robots and
//! their kin), on the robot's DH chain: `α2 = α3 = 0`, `|α1| = |α4| = |α5| = 90°`, `a5 = 0`, with
//! any `d1..d6`, `a1`, `a2`, `a3`, `a4`, `a6` and `α6`.
//!
//! Derivation (standard DH, `s1, s4, s5` the signs of `sin α`). Fold `Tx(a6)·Rx(α6)` into the
//! target, so that frame 6′ has `z6′ = z5`; the origin of frame 5 is `p5 = p6′ − d6·z5`.
//! - `θ1`: axes 2–4 are parallel to `z1 = Rz(θ1)·(0, −s1, 0)`, and every offset from frame 1 to
//!   frame 5 along them adds up to `D = d2 + d3 + d4`, so `(p5 − o1)·z1 = D`, that is
//!   `ρ·sin(θ1 − φ) = s1·D` with `(ρ, φ)` the polar form of `p5`'s `x, y`: two shoulder branches.
//! - `θ5`: `z5·z1 = −s4·s5·cos θ5`: two wrist branches.
//! - `θ6`: `z1` in frame 6′ is `s4·sin θ5·(cos θ6, −sin θ6, ·)`.
//! - `θ2, θ3, θ4`: `T14 = A1⁻¹·T06′·A6′⁻¹·A5⁻¹` is a planar 3R chain: `θ2 + θ3 + θ4` from its
//!   rotation, then a two-link problem for the origin of frame 3: two elbow branches.

use super::{
    Elbow, IkBranch, IkError, Raw, SINGULAR_TOL, Shoulder, Singularity, Wrist, sgn, wrap_pi,
};
use crate::kinematics::{LinkFrame, alpha_sin_cos, dh_frame_sc};
use crate::robot::DhChain;

/// Whether a DH chain has the structure this solver handles.
pub(crate) fn fits(c: &DhChain) -> bool {
    let l = &c.dh;
    let right = |x: f64| (x.abs() - std::f64::consts::FRAC_PI_2).abs() < 1e-9;
    l[1].alpha.abs() < 1e-9
        && l[2].alpha.abs() < 1e-9
        && [0, 3, 4].iter().all(|&i| right(l[i].alpha))
        && l[4].a.abs() < 1e-12
        && l[1].a.abs() > 1e-9
        && l[2].a.abs() > 1e-9
}

/// Every closed-form solution as DH angles `θ` for the frame-6 pose `t06` (in DH frame 0);
/// `seed` holds the seed's `θ`, used where a singularity leaves an angle free.
/// Frame 6′ = frame 6 · (Tx(a6)·Rx(α6))⁻¹, with Tx(a6)·Rx(α6) built directly.
fn frame_6_prime(chain: &DhChain, t06: &LinkFrame) -> LinkFrame {
    let l = &chain.dh;
    let (sa6, ca6) = alpha_sin_cos(l[5].alpha);
    let x6 = LinkFrame {
        r: nalgebra::Matrix3::new(1.0, 0.0, 0.0, 0.0, ca6, -sa6, 0.0, sa6, ca6),
        p: nalgebra::Vector3::new(l[5].a, 0.0, 0.0),
    };
    t06.compose(&x6.inverse())
}

/// `(sin θ1, cos θ1)` of each shoulder, front first, for the wrist `p5` at `ρ² = rho2` from
/// axis 1 and `r2` past the shoulder offset `sd = s1·D`: `θ1 = φ + β` or `φ + π − β`, with
/// `(cos φ, sin φ) = (x, y)/ρ` of `p5` and `(cos β, sin β) = (√r2, s1·D)/ρ`.
fn shoulder_sin_cos(
    p5: &nalgebra::Vector3<f64>,
    (rho2, r2): (f64, f64),
    sd: f64,
) -> Vec<((f64, f64), Shoulder)> {
    let rho = rho2.sqrt();
    let r = r2.sqrt();
    let (sphi, cphi, sbeta, cbeta) = if rho > 0.0 {
        (p5.y / rho, p5.x / rho, sd / rho, r / rho)
    } else {
        (0.0, 1.0, 0.0, 1.0)
    };
    let front = (sphi * cbeta + cphi * sbeta, cphi * cbeta - sphi * sbeta);
    let back = (cphi * sbeta - sphi * cbeta, -(cphi * cbeta + sphi * sbeta));
    if r2 > 0.0 {
        vec![(front, Shoulder::Front), (back, Shoulder::Back)]
    } else {
        vec![(front, Shoulder::Front)]
    }
}

/// θ6 of the positive wrist, with its sine and cosine: from axis 1 seen in frame 6′.
fn theta6(t6p: &LinkFrame, z1: &nalgebra::Vector3<f64>, s4: f64) -> (f64, f64, f64) {
    let w = t6p.r.transpose() * z1;
    let (y, x) = (-w.y * s4, w.x * s4);
    let h = x.hypot(y);
    (y.atan2(x), y / h, x / h)
}

/// `θ2 + θ3 + θ4` of the planar arm in `T14`, with its sine and cosine.
fn planar_angle(t14: &LinkFrame) -> (f64, f64, f64) {
    let (r10, r00) = (t14.r[(1, 0)], t14.r[(0, 0)]);
    let h = r00.hypot(r10);
    let (s, c) = if h > 0.0 {
        (r10 / h, r00 / h)
    } else {
        (0.0, 1.0)
    };
    (r10.atan2(r00), s, c)
}

pub(crate) fn solve(
    chain: &DhChain,
    t06: &LinkFrame,
    seed: &[f64; 6],
) -> Result<Vec<Raw>, IkError> {
    let l = &chain.dh;
    let (s1, s4, s5) = (sgn(l[0].alpha), sgn(l[3].alpha), sgn(l[4].alpha));
    let (a2, a3, a4) = (l[1].a, l[2].a, l[3].a);
    let big_d = l[1].d + l[2].d + l[3].d;
    let d6 = l[5].d;
    let t6p = frame_6_prime(chain, t06);
    let z5 = t6p.z();
    let p5 = t6p.p - z5 * d6;

    let rho2 = p5.x * p5.x + p5.y * p5.y;
    let r2 = super::reach_past_offset(
        rho2,
        big_d,
        "the wrist lies inside the shoulder-offset cylinder about axis 1",
    )?;
    // Scalar algebra throughout: every sine and cosine comes from the geometry, and each angle
    // costs one atan2. `θ1 = φ + β` or `φ + π − β`, with `(cos φ, sin φ) = (x, y)/ρ` of `p5`
    // and `(cos β, sin β) = (√r2, s1·D)/ρ`.
    let shoulder_sing = r2.sqrt() < SINGULAR_TOL;
    let alpha1 = alpha_sin_cos(l[0].alpha);
    let alpha5 = alpha_sin_cos(l[4].alpha);
    let mut out = Vec::with_capacity(8);
    let mut shortfall = f64::INFINITY;
    for ((sn1, c1), shoulder) in shoulder_sin_cos(&p5, (rho2, r2), s1 * big_d) {
        let th1 = sn1.atan2(c1);
        let z1 = nalgebra::Vector3::new(s1 * sn1, -s1 * c1, 0.0);
        let c5 = (-s4 * s5 * z5.dot(&z1)).clamp(-1.0, 1.0);
        let s5abs = (1.0 - c5 * c5).max(0.0).sqrt();
        let wrist_sing = s5abs < SINGULAR_TOL;
        let th5_pos = s5abs.atan2(c5);
        // θ6 of the positive wrist; the negative one is half a turn away.
        let (th6_pos, s6_pos, c6_pos) = if s5abs > 1e-12 {
            theta6(&t6p, &z1, s4)
        } else {
            let (s, c) = seed[5].sin_cos();
            (seed[5], s, c)
        };
        let wrists: &[(f64, Wrist)] = if s5abs > 1e-12 {
            &[(1.0, Wrist::Positive), (-1.0, Wrist::Negative)]
        } else {
            &[(1.0, Wrist::Positive)]
        };
        // A1⁻¹·T06′, once per shoulder branch.
        let t16 = dh_frame_sc(&l[0], (sn1, c1), alpha1)
            .inverse()
            .compose(&t6p);
        for &(ws, wrist) in wrists {
            let th5 = ws * th5_pos;
            let (th6, s6, c6) = if ws > 0.0 {
                (th6_pos, s6_pos, c6_pos)
            } else {
                (th6_pos + std::f64::consts::PI, -s6_pos, -c6_pos)
            };
            // T14 = A1⁻¹·T06′·(A5·A6′)⁻¹.
            let a6p = LinkFrame {
                r: crate::ik::rz_cs(c6, s6),
                p: nalgebra::Vector3::new(0.0, 0.0, d6),
            };
            let a56 = dh_frame_sc(&l[4], (ws * s5abs, c5), alpha5).compose(&a6p);
            let t14 = t16.compose(&a56.inverse());
            let (th234, s234, c234) = planar_angle(&t14);
            let x = t14.p.x - a4 * c234;
            let y = t14.p.y - a4 * s234;
            let w2 = x * x + y * y;
            let c3 = match super::elbow_cosine(w2, a2, (a3, a3 * a3)) {
                Ok(c) => c,
                Err(s) => {
                    shortfall = shortfall.min(s);
                    continue;
                }
            };
            let s3abs = (1.0 - c3 * c3).max(0.0).sqrt();
            let elbow_sing = s3abs < SINGULAR_TOL;
            let th3_up = s3abs.atan2(c3);
            let elbows: &[(f64, Elbow)] = if s3abs > 0.0 {
                &[(1.0, Elbow::Up), (-1.0, Elbow::Down)]
            } else {
                &[(1.0, Elbow::Up)]
            };
            let (k, m) = (a2 + a3 * c3, a3 * s3abs);
            for &(e, elbow) in elbows {
                let th3 = e * th3_up;
                // θ2 = atan2(y, x) − atan2(a3·s3, a2 + a3·c3), as one atan2.
                let b = e * m;
                let th2 = (y * k - x * b).atan2(x * k + y * b);
                let th4 = wrap_pi(th234 - th2 - th3);
                out.push((
                    [th1, th2, th3, th4, th5, wrap_pi(th6)],
                    IkBranch {
                        shoulder,
                        elbow,
                        wrist,
                    },
                    Singularity {
                        shoulder: shoulder_sing,
                        elbow: elbow_sing,
                        wrist: wrist_sing,
                        jacobian: false,
                    },
                ));
            }
        }
    }
    if out.is_empty() {
        return Err(IkError::OutOfReach {
            reason: "the wrist is farther than the stretched arm or nearer than the folded arm",
            shortfall,
        });
    }
    Ok(out)
}
