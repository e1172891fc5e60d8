//! Configuration and segment validity for the planners and the curve follower: joint limits,
//! an optional workspace box, and every critical part (the end-effector cylinder first) inside
//! the CFV — checked conservatively, at nodes and along straight joint-space segments.
//!
//! **Swept check.** Along `q(s) = q_a + s·(q_b − q_a)`, a point `x` of a part attached to frame
//! `f` moves at most `Σ_j |Δq_j|·ρ_j` for `s` from 0 to 1, where `ρ_j` bounds the distance from
//! joint `j`'s axis to any point of the part over all configurations (`|a_j|` plus the lengths
//! of the later DH translations up to frame `f`, plus the tool and part offsets and the part's
//! extent). Splitting `[0, 1]` into `n` pieces with `Σ_j |Δq_j|·ρ_j / n ≤ 2·tol` and checking the
//! part grown by `tol` at each piece's midpoint covers every intermediate placement, so the
//! segment check is as conservative as the node check. The pieces are checked middle first (then
//! the middles of the halves, and so on): a segment between two valid ends most often leaves the
//! CFV far from both, so a failing one is found sooner. A segment's answer does not depend on
//! the order.
//!
//! **Checked configurations are remembered** (a small table keyed by the joint values' bits, for
//! the settings in force): the beam search proposes the same lattice node from several parents
//! and again in later iterations, and a node is then checked once. The answers are the same.
//! (Skipping the segment samples that the ends' clearances already cover was measured too: it
//! saves 5 % of the checks on the reference task and changes which segments pass, so the beam
//! search's path with it.)

use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

use serde::Serialize;

use crate::cfv::{Cfv, ContainSettings, Containment};
use crate::kinematics::LinkFrame;
use crate::pose::Pose;
use crate::robot::{CriticalPart, Joints, MAX_DOF, RobotModel};

/// Settings of the validity check.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct CheckSettings {
    /// Containment resolution and mode.
    pub contain: ContainSettings,
    /// The growth of each part used between segment samples (m); see the module docs.
    pub sweep_tolerance: f64,
    /// An optional workspace box `(min, max)` in the base frame that every part must stay in.
    pub workspace: Option<([f64; 3], [f64; 3])>,
}

impl Default for CheckSettings {
    fn default() -> Self {
        Self {
            contain: ContainSettings::default(),
            sweep_tolerance: 0.005,
            workspace: None,
        }
    }
}

/// Why a configuration is invalid.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Invalid {
    /// A joint is past its limit.
    JointLimit {
        /// 1-based joint.
        joint: usize,
        /// Its value (rad).
        value: f64,
        /// The limit it passed (rad).
        limit: f64,
    },
    /// The configuration has the wrong number of joints for the robot.
    JointCount {
        /// The robot's joints.
        expected: usize,
        /// The configuration's.
        found: usize,
    },
    /// A part leaves the workspace box.
    OutsideWorkspace {
        /// The part.
        part: String,
    },
    /// A part is not inside the CFV.
    OutsideCfv {
        /// The part.
        part: String,
        /// The containment result.
        containment: Containment,
    },
}

impl std::fmt::Display for Invalid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Invalid::JointLimit {
                joint,
                value,
                limit,
            } => write!(
                f,
                "joint {joint} at {:.2}° is past its limit {:.2}°",
                value.to_degrees(),
                limit.to_degrees()
            ),
            Invalid::JointCount { expected, found } => write!(
                f,
                "the configuration has {found} joint values, the robot {expected}"
            ),
            Invalid::OutsideWorkspace { part } => write!(f, "the {part} leaves the workspace box"),
            Invalid::OutsideCfv { part, containment } => {
                let p = containment.worst_point;
                if !containment.clearance.is_finite() {
                    return write!(
                        f,
                        "the {part} is not inside the CFV (no sphere reaches [{:.3}, {:.3}, {:.3}] m)",
                        p.x, p.y, p.z
                    );
                }
                write!(
                    f,
                    "the {part} is not inside the CFV (clearance {:.1} mm near [{:.3}, {:.3}, {:.3}] m)",
                    containment.clearance * 1e3,
                    p.x,
                    p.y,
                    p.z
                )
            }
        }
    }
}

/// [`Invalid`] without the part's name (its index instead): what the checks produce and the
/// memo keeps, with no allocation; the name is looked up only when the reason is asked for.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Fail {
    JointLimit {
        joint: usize,
        value: f64,
        limit: f64,
    },
    JointCount {
        expected: usize,
        found: usize,
    },
    OutsideWorkspace {
        part: usize,
    },
    OutsideCfv {
        part: usize,
        containment: Containment,
    },
}

/// A failed segment: where along it and why (boxed in results: it carries a whole report).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SegmentFailure {
    /// The segment parameter `s ∈ [0, 1]` of a failing sample: the first found, the samples
    /// being checked middle first.
    pub s: f64,
    /// The configuration there.
    pub q: Joints,
    /// Why it fails.
    pub reason: Invalid,
}

/// How many checked configurations the validator remembers (direct-mapped).
const MEMO: usize = 4096;

/// The remembered checks are split into this many shards, each behind its own lock on its own
/// cache line, and the check count into as many counters: threads that check a beam's
/// candidates side by side then rarely touch the same line (one shared lock and counter made
/// every check of two threads wait for the line to move between the cores).
const SHARDS: usize = 16;

/// A value alone on its cache line (two lines: the prefetcher fetches pairs).
#[derive(Debug, Default)]
#[repr(align(128))]
struct Padded<T>(T);

/// One remembered node check: the joint values' bits and the answer.
#[derive(Clone, Copy, Debug)]
struct Memo {
    bits: [u64; MAX_DOF],
    result: Result<(), Fail>,
}

/// One shard of the remembered checks, for the settings they were made with.
#[derive(Clone, Debug)]
struct Memos {
    settings: CheckSettings,
    slots: Vec<Option<Memo>>,
}

fn bits_of(q: &Joints) -> [u64; MAX_DOF] {
    std::array::from_fn(|j| {
        if j < q.len() {
            q[j].to_bits()
        } else {
            u64::MAX
        }
    })
}

/// The shard and the slot in it that remember `bits`.
fn slot_of(bits: &[u64; MAX_DOF]) -> (usize, usize) {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for b in bits {
        h = (h ^ b).wrapping_mul(0x0100_0000_01b3);
        h ^= h >> 29;
    }
    let slot = (h as usize) % MEMO;
    (slot % SHARDS, slot / SHARDS)
}

/// This thread's check counter: threads take the counters in turn as they first count.
fn counter_index() -> usize {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    thread_local! {
        static INDEX: usize = NEXT.fetch_add(1, Ordering::Relaxed) % SHARDS;
    }
    INDEX.with(|i| *i)
}

/// A robot, a CFV and the parts to keep inside it. It is `Sync`: the beam search checks a
/// batch of candidates on several threads with one validator, which counts and remembers the
/// checks of all of them.
#[derive(Debug)]
pub struct Validator<'a> {
    robot: &'a RobotModel,
    cfv: &'a Cfv,
    parts: Vec<CriticalPart>,
    rho: Vec<[f64; MAX_DOF]>,
    /// The settings.
    pub settings: CheckSettings,
    /// Checks counted per thread (see [`SHARDS`]); written on every check, so kept off the
    /// lines of the fields above, which every check reads.
    checks: [Padded<AtomicU64>; SHARDS],
    memo: [Padded<Mutex<Memos>>; SHARDS],
}

impl Clone for Validator<'_> {
    fn clone(&self) -> Self {
        let checks =
            std::array::from_fn(|i| Padded(AtomicU64::new(if i == 0 { self.checks() } else { 0 })));
        Self {
            robot: self.robot,
            cfv: self.cfv,
            parts: self.parts.clone(),
            rho: self.rho.clone(),
            settings: self.settings,
            checks,
            memo: std::array::from_fn(|i| Padded(Mutex::new(self.memos(i).clone()))),
        }
    }
}

impl<'a> Validator<'a> {
    /// A validator for the robot's end-effector and declared critical parts plus `extra_parts`
    /// (task-specific ones).
    pub fn new(
        robot: &'a RobotModel,
        cfv: &'a Cfv,
        extra_parts: &[CriticalPart],
        settings: CheckSettings,
    ) -> Self {
        let mut parts = robot.all_critical_parts();
        parts.extend(extra_parts.iter().cloned());
        let rho = parts.iter().map(|p| sweep_radii(robot, p)).collect();
        Self {
            robot,
            cfv,
            parts,
            rho,
            settings,
            checks: Default::default(),
            memo: std::array::from_fn(|_| {
                Padded(Mutex::new(Memos {
                    settings,
                    slots: Vec::new(),
                }))
            }),
        }
    }

    /// The robot.
    pub fn robot(&self) -> &RobotModel {
        self.robot
    }

    /// The CFV.
    pub fn cfv(&self) -> &Cfv {
        self.cfv
    }

    /// The parts checked, end-effector first.
    pub fn parts(&self) -> &[CriticalPart] {
        &self.parts
    }

    /// `base_T_shape` of every part at `q`.
    pub fn part_poses(&self, q: &Joints) -> Vec<Pose> {
        let frames = self.robot.fk_frames(q);
        self.parts.iter().map(|p| part_pose(&frames, p)).collect()
    }

    fn check_limits(&self, q: &Joints) -> Result<(), Fail> {
        if q.len() != self.robot.dof() {
            return Err(Fail::JointCount {
                expected: self.robot.dof(),
                found: q.len(),
            });
        }
        for (i, l) in self.robot.links.iter().enumerate() {
            if q[i] < l.limits.0 {
                return Err(Fail::JointLimit {
                    joint: i + 1,
                    value: q[i],
                    limit: l.limits.0,
                });
            }
            if q[i] > l.limits.1 {
                return Err(Fail::JointLimit {
                    joint: i + 1,
                    value: q[i],
                    limit: l.limits.1,
                });
            }
        }
        Ok(())
    }

    /// The reason for a failure, with the part's name.
    fn reason(&self, f: Fail) -> Invalid {
        let name = |part: usize| self.parts[part].name.clone();
        match f {
            Fail::JointLimit {
                joint,
                value,
                limit,
            } => Invalid::JointLimit {
                joint,
                value,
                limit,
            },
            Fail::JointCount { expected, found } => Invalid::JointCount { expected, found },
            Fail::OutsideWorkspace { part } => Invalid::OutsideWorkspace { part: name(part) },
            Fail::OutsideCfv { part, containment } => Invalid::OutsideCfv {
                part: name(part),
                containment,
            },
        }
    }

    fn in_workspace(&self, pose: &Pose, part: &CriticalPart, grow: f64) -> bool {
        let Some((lo, hi)) = self.settings.workspace else {
            return true;
        };
        let (c, h) = part.shape.local_aabb();
        let h = h.add_scalar(grow);
        let rot = pose.rotation.to_rotation_matrix();
        let centre = pose * nalgebra::Point3::from(c);
        // World half extents of the rotated box.
        let ext = rot.matrix().abs() * h;
        (0..3).all(|i| centre[i] - ext[i] >= lo[i] && centre[i] + ext[i] <= hi[i])
    }

    /// How many configurations have been checked (each node, and each sample of a segment).
    pub fn checks(&self) -> u64 {
        self.checks
            .iter()
            .map(|c| c.0.load(Ordering::Relaxed))
            .sum()
    }

    /// Shard `i` of the remembered checks (a panic elsewhere cannot leave them half-written:
    /// each slot is replaced whole).
    fn memos(&self, i: usize) -> std::sync::MutexGuard<'_, Memos> {
        self.memo[i]
            .0
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn check_parts(&self, q: &Joints, grow: f64) -> Result<(), Fail> {
        self.checks[counter_index()]
            .0
            .fetch_add(1, Ordering::Relaxed);
        let chain = self.robot.chain(q);
        let n = self.robot.dof();
        let tool = self.robot.tool_frame_of(&chain);
        for (index, part) in self.parts.iter().enumerate() {
            let (shape, dz) = if grow > 0.0 {
                part.shape.dilated(grow)
            } else {
                (part.shape, 0.0)
            };
            let frame = if part.frame > n {
                tool
            } else {
                chain[part.frame]
            };
            let f = frame.compose(&LinkFrame::from_pose(&part.offset));
            let t = f.p + f.r.column(2) * dz;
            if self.settings.workspace.is_some() {
                let pose = LinkFrame { r: f.r, p: t }.to_pose();
                if !self.in_workspace(&pose, part, grow) {
                    return Err(Fail::OutsideWorkspace { part: index });
                }
            }
            let c = self
                .cfv
                .contains_shape_rt(&f.r, &t, &shape, &self.settings.contain);
            if !c.inside {
                return Err(Fail::OutsideCfv {
                    part: index,
                    containment: c,
                });
            }
        }
        Ok(())
    }

    /// Whether `q` is valid: inside the limits, and every part inside the workspace and the CFV.
    pub fn check(&self, q: &Joints) -> Result<(), Invalid> {
        self.check_node(q).map_err(|f| self.reason(f))
    }

    /// [`Validator::check`] without naming the reason (no allocation), through the memo.
    fn check_node(&self, q: &Joints) -> Result<(), Fail> {
        let bits = bits_of(q);
        let (shard, slot) = slot_of(&bits);
        {
            let mut memo = self.memos(shard);
            if memo.settings != self.settings {
                memo.settings = self.settings;
                memo.slots.clear();
            }
            if let Some(Some(m)) = memo.slots.get(slot)
                && m.bits == bits
            {
                return m.result;
            }
        }
        // Checked without the lock, so that other threads check meanwhile; two threads that
        // check the same configuration at once store the same answer.
        let result = self.check_limits(q).and_then(|()| self.check_parts(q, 0.0));
        let mut memo = self.memos(shard);
        if memo.settings == self.settings {
            if memo.slots.is_empty() {
                memo.slots = vec![None; MEMO / SHARDS];
            }
            memo.slots[slot] = Some(Memo { bits, result });
        }
        result
    }

    /// Every part's containment at `q`, exhaustively (for reports and the CLI).
    pub fn report(&self, q: &Joints) -> Vec<(String, Pose, Containment)> {
        let frames = self.robot.fk_frames(q);
        let settings = ContainSettings {
            exhaustive: true,
            ..self.settings.contain
        };
        self.parts
            .iter()
            .map(|p| {
                let pose = part_pose(&frames, p);
                (
                    p.name.clone(),
                    pose,
                    self.cfv.contains_shape(&pose, &p.shape, &settings),
                )
            })
            .collect()
    }

    /// The number of samples the swept check uses for `a → b`.
    pub fn segment_samples(&self, a: &Joints, b: &Joints) -> usize {
        let d = (b - a).abs();
        let motion = self
            .rho
            .iter()
            .map(|rho| d.iter().zip(rho).map(|(d, r)| d * r).sum::<f64>())
            .fold(0.0, f64::max);
        let tol = self.settings.sweep_tolerance.max(1e-5);
        ((motion / (2.0 * tol)).ceil() as usize).max(1)
    }

    /// [`Validator::check_segment`] for an `a` already known to be valid: checks `b` and the
    /// interior only.
    pub fn check_segment_from_valid(
        &self,
        a: &Joints,
        b: &Joints,
    ) -> Result<usize, Box<SegmentFailure>> {
        self.segment_from_valid(a, b).map_err(|(s, q, f)| {
            Box::new(SegmentFailure {
                s,
                q,
                reason: self.reason(f),
            })
        })
    }

    /// Whether [`Validator::check_segment_from_valid`] passes, without naming the reason: the
    /// planners' question, answered with no allocation (two threads that allocate and free
    /// each other's reasons slowed every check).
    pub fn segment_from_valid_ok(&self, a: &Joints, b: &Joints) -> bool {
        self.segment_from_valid(a, b).is_ok()
    }

    /// [`Validator::check_segment_from_valid`] with only where it fails: the `s` of the first
    /// failing sample found (no allocation).
    pub fn segment_from_valid_fails_at(&self, a: &Joints, b: &Joints) -> Result<usize, f64> {
        self.segment_from_valid(a, b).map_err(|(s, _, _)| s)
    }

    /// [`Validator::check_segment_from_valid`] with the failure as `(s, q, why)`, by value: a
    /// boxed failure would allocate on every refusal, which is what the planners' path avoids.
    #[allow(clippy::result_large_err)]
    fn segment_from_valid(&self, a: &Joints, b: &Joints) -> Result<usize, (f64, Joints, Fail)> {
        self.check_node(b).map_err(|f| (1.0, *b, f))?;
        self.check_interior(a, b).map(|n| n + 1)
    }

    #[allow(clippy::result_large_err)]
    fn check_interior(&self, a: &Joints, b: &Joints) -> Result<usize, (f64, Joints, Fail)> {
        let n = self.segment_samples(a, b);
        for i in midpoints_first(n) {
            let s = (i as f64 + 0.5) / n as f64;
            let q = a + (b - a) * s;
            self.check_parts(&q, self.settings.sweep_tolerance)
                .map_err(|f| (s, q, f))?;
        }
        Ok(n)
    }

    /// Whether every configuration on the straight joint-space segment `a → b` is valid
    /// (conservatively). The end points themselves are checked with [`Validator::check`]; the
    /// interior with the grown parts. Returns the number of samples checked.
    pub fn check_segment(&self, a: &Joints, b: &Joints) -> Result<usize, Box<SegmentFailure>> {
        let fail = |s: f64, q: Joints, f: Fail| {
            Box::new(SegmentFailure {
                s,
                q,
                reason: self.reason(f),
            })
        };
        self.check_node(a).map_err(|f| fail(0.0, *a, f))?;
        self.check_node(b).map_err(|f| fail(1.0, *b, f))?;
        self.check_interior(a, b)
            .map(|n| n + 2)
            .map_err(|(s, q, f)| fail(s, q, f))
    }
}

/// `0..n` in breadth-first midpoint order: the middle piece, then the middles of the two
/// halves, and so on. A segment whose ends are valid is most likely to leave the CFV far from
/// both, so a failing segment is found in fewer checks; a valid one takes all `n` in any order.
fn midpoints_first(n: usize) -> MidpointsFirst {
    let mut it = MidpointsFirst {
        inline: [(0, 0); INLINE_PIECES],
        head: 0,
        tail: 0,
        // The queue takes `2n + 1` entries in all: on the stack for the few samples of a
        // lattice step (no allocation per check), on the heap for a long segment.
        heap: (2 * n + 1 > INLINE_PIECES).then(std::collections::VecDeque::new),
    };
    it.push((0, n));
    it
}

/// Pieces a segment's sample order keeps on the stack.
const INLINE_PIECES: usize = 32;

/// The iterator of [`midpoints_first`]: a queue of the pieces `lo..hi` still to split.
struct MidpointsFirst {
    inline: [(usize, usize); INLINE_PIECES],
    head: usize,
    tail: usize,
    heap: Option<std::collections::VecDeque<(usize, usize)>>,
}

impl MidpointsFirst {
    fn push(&mut self, piece: (usize, usize)) {
        match &mut self.heap {
            Some(q) => q.push_back(piece),
            None => {
                self.inline[self.tail] = piece;
                self.tail += 1;
            }
        }
    }
}

impl Iterator for MidpointsFirst {
    type Item = usize;

    fn next(&mut self) -> Option<usize> {
        loop {
            let (lo, hi) = match &mut self.heap {
                Some(q) => q.pop_front()?,
                None => {
                    let piece = *self
                        .inline
                        .get(self.head)
                        .filter(|_| self.head < self.tail)?;
                    self.head += 1;
                    piece
                }
            };
            if lo < hi {
                let mid = lo + (hi - lo) / 2;
                self.push((lo, mid));
                self.push((mid + 1, hi));
                return Some(mid);
            }
        }
    }
}

/// `base_T_shape` of a part from the chain frames.
pub fn part_pose(frames: &crate::ChainFrames, part: &CriticalPart) -> Pose {
    frames.frame(part.frame) * part.offset
}

/// `ρ_j`: a configuration-independent bound on how far any point of `part` moves per unit of
/// joint `j` (its distance from a revolute joint's axis; 1 for a prismatic joint), zero for
/// joints that do not move it.
pub fn sweep_radii(robot: &RobotModel, part: &CriticalPart) -> [f64; MAX_DOF] {
    let n = robot.dof();
    let last = part.frame.min(n);
    let mut tail = part.offset.translation.vector.norm() + part.shape.extent();
    if part.frame > n {
        tail += robot.flange.translation.vector.norm() + robot.tool.translation.vector.norm();
    }
    // Joint j (0-based) turns about an axis through the origin of link frame j + 1 and moves
    // frames j + 1..; frame k + 1 sits at `links[k].origin` (plus a prismatic extension) in
    // frame k.
    let reach = |k: usize| {
        let l = &robot.links[k];
        let slide = match l.kind {
            crate::robot::JointKind::Prismatic => l.limits.0.abs().max(l.limits.1.abs()),
            crate::robot::JointKind::Revolute => 0.0,
        };
        l.origin.translation.vector.norm() + slide
    };
    std::array::from_fn(|j| {
        if j >= last {
            0.0
        } else if !robot.is_revolute(j) {
            1.0
        } else {
            (j + 1..last).map(reach).sum::<f64>() + tail
        }
    })
}

#[cfg(test)]
mod tests {
    use super::midpoints_first;

    /// Every piece once, the middle first, and each later piece as far as can be from those
    /// before it: for 7 pieces 3, then 1 and 5, then 0, 2, 4 and 6.
    #[test]
    fn the_samples_are_checked_middle_first_and_each_once() {
        assert_eq!(
            midpoints_first(7).collect::<Vec<_>>(),
            [3, 1, 5, 0, 2, 4, 6]
        );
        assert_eq!(midpoints_first(1).collect::<Vec<_>>(), [0]);
        assert_eq!(midpoints_first(0).count(), 0);
        for n in 1..200 {
            let mut seen: Vec<usize> = midpoints_first(n).collect();
            assert_eq!(seen[0], n / 2, "{n}");
            seen.sort_unstable();
            assert_eq!(seen, (0..n).collect::<Vec<_>>(), "{n}");
        }
    }
}
