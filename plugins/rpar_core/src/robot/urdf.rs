//! URDF robots: parsing with `urdf-rs` (after a check with line numbers), rpar's own resolver of
//! `package://` and relative mesh URIs, the base→tip chain with fixed joints folded in, the
//! visuals and off-chain links for drawing, the URDF-wrapping robot RON file, and the built-in
//! URDF robots.
//!
//! The base is the root link; poses are in its frame, after the mount. The tip is the requested
//! link, else `tool0` when present, else the deepest link. Joints off the chain stay at zero.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;

use super::dh_file::{CylinderFile, PoseFile};
use super::{
    BoundingCylinder, CriticalPart, Geometry, JointKind, Joints, Link, MAX_DOF, MIN_DOF, OffChain,
    RobotError, RobotModel, Visual,
};
use crate::pose::{self, Pose};

/// Why a URDF file cannot be used. Each names the file, the line where known, and what was
/// expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum UrdfError {
    /// The file is not well-formed XML.
    #[error("{path}:{line}:{column}: malformed XML: {message}")]
    Xml {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u32,
        /// 1-based column.
        column: u32,
        /// The parser's message.
        message: String,
    },
    /// The file uses xacro macros or `${…}` expressions.
    #[error(
        "{path}:{line}: this is a xacro file ({what}); run `xacro {name} > robot.urdf` first and load the .urdf"
    )]
    Xacro {
        /// The file.
        path: PathBuf,
        /// 1-based line of the first xacro use.
        line: u32,
        /// What was found.
        what: String,
        /// The file name, for the advice.
        name: String,
    },
    /// Well-formed XML that `urdf-rs` cannot read as a URDF.
    #[error("{path}: not a URDF robot: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// The cause.
        message: String,
    },
    /// The link tree is not a tree with one root.
    #[error("{path}: {message}")]
    Tree {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The requested tip link does not exist.
    #[error("{path}: no link named '{tip}' for the tip; links: {known}")]
    Tip {
        /// The file.
        path: PathBuf,
        /// The requested link.
        tip: String,
        /// The link names.
        known: String,
    },
    /// The base→tip chain has too few or too many movable joints.
    #[error(
        "{path}: the chain {root} → {tip} has {found} movable joints ({joints}); rpar needs {MIN_DOF} or {MAX_DOF} (pick another tip with --tip)"
    )]
    JointCount {
        /// The file.
        path: PathBuf,
        /// The root link.
        root: String,
        /// The tip link.
        tip: String,
        /// How many.
        found: usize,
        /// Their names.
        joints: String,
    },
    /// A number that cannot be right: not finite, a negative mass, an inertia tensor that is
    /// not positive semi-definite.
    #[error("{path}:{line}: {owner}: <{element}> {attribute}=\"{value}\": {message}")]
    Value {
        /// The file.
        path: PathBuf,
        /// 1-based line of the element.
        line: u32,
        /// The joint or link it belongs to, as `joint 'name'` or `link 'name'`.
        owner: String,
        /// The element.
        element: String,
        /// The attribute.
        attribute: String,
        /// The attribute as written.
        value: String,
        /// What was expected.
        message: String,
    },
    /// A joint on the chain that rpar cannot use.
    #[error("{path}:{line}: joint '{joint}': {message}")]
    Joint {
        /// The file.
        path: PathBuf,
        /// 1-based line of the `<joint>` element (0 when unknown).
        line: u32,
        /// The joint.
        joint: String,
        /// What is wrong and what was expected.
        message: String,
    },
}

/// Where `package://NAME/…` URIs are looked for.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PackagePaths {
    /// `--package-path NAME=DIR` pairs, searched first.
    pub explicit: Vec<(String, PathBuf)>,
    /// Folders from `RPAR_PACKAGE_PATH` and `ROS_PACKAGE_PATH`, each holding packages or being
    /// one.
    pub search: Vec<PathBuf>,
}

impl PackagePaths {
    /// The search folders of `RPAR_PACKAGE_PATH` and `ROS_PACKAGE_PATH` (colon-separated).
    pub fn from_env() -> Self {
        let mut search = Vec::new();
        for var in ["RPAR_PACKAGE_PATH", "ROS_PACKAGE_PATH"] {
            if let Some(v) = std::env::var_os(var) {
                search.extend(std::env::split_paths(&v).filter(|p| !p.as_os_str().is_empty()));
            }
        }
        Self {
            explicit: Vec::new(),
            search,
        }
    }

    /// Parses `NAME=DIR`.
    pub fn parse_pair(s: &str) -> Result<(String, PathBuf), PackagePairError> {
        match s.split_once('=') {
            Some((n, d)) if !n.trim().is_empty() && !d.trim().is_empty() => {
                Ok((n.trim().to_string(), PathBuf::from(d.trim())))
            }
            _ => Err(PackagePairError(s.to_string())),
        }
    }

    /// The file a mesh URI names, relative to the URDF's folder `base`, if it exists.
    pub fn resolve(&self, uri: &str, base: &Path) -> Option<PathBuf> {
        let exists = |p: PathBuf| p.is_file().then_some(p);
        if let Some(rest) = uri.strip_prefix("package://") {
            let (name, rel) = rest.split_once('/')?;
            for (n, dir) in &self.explicit {
                if n == name
                    && let Some(p) = exists(dir.join(rel))
                {
                    return Some(p);
                }
            }
            for dir in &self.search {
                if dir.file_name().is_some_and(|f| f == name)
                    && let Some(p) = exists(dir.join(rel))
                {
                    return Some(p);
                }
                if let Some(p) = exists(dir.join(name).join(rel)) {
                    return Some(p);
                }
            }
            // The URDF's ancestors: a folder named like the package, or holding one.
            for a in base.ancestors() {
                if a.file_name().is_some_and(|f| f == name)
                    && let Some(p) = exists(a.join(rel))
                {
                    return Some(p);
                }
                if let Some(p) = exists(a.join(name).join(rel)) {
                    return Some(p);
                }
            }
            None
        } else if let Some(abs) = uri.strip_prefix("file://") {
            exists(PathBuf::from(abs))
        } else {
            exists(base.join(uri))
        }
    }
}

/// How to load a URDF.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoadOptions {
    /// Package search paths.
    pub packages: PackagePaths,
    /// The tip link (`--tip`), else `tool0` or the deepest link.
    pub tip: Option<String>,
}

impl LoadOptions {
    /// Package paths from the environment and no tip.
    pub fn from_env() -> Self {
        Self {
            packages: PackagePaths::from_env(),
            tip: None,
        }
    }
}

/// A built-in URDF robot: its wrapper RON file in `assets/robots/`.
#[derive(Clone, Copy, Debug)]
pub struct BuiltinUrdf {
    /// The name, such as `ur5e`.
    pub name: &'static str,
    /// The wrapper file, relative to `assets/robots/`.
    pub file: &'static str,
}

/// The built-in URDF robots.
pub const BUILTIN_URDFS: &[BuiltinUrdf] = &[
    BuiltinUrdf {
        name: "ur5e",
        file: "ur5e/ur5e.ron",
    },
    BuiltinUrdf {
        name: "panda",
        file: "panda/panda.ron",
    },
];

/// The folder of the robot assets: `RPAR_ASSETS/robots` when set, else the source tree's.
pub fn robots_dir() -> PathBuf {
    if let Some(a) = std::env::var_os("RPAR_ASSETS") {
        return PathBuf::from(a).join("robots");
    }
    let here = PathBuf::from("assets/robots");
    if here.is_dir() {
        return here;
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/robots")
}

/// The built-in URDF robot `name`, if it is one.
pub(super) fn builtin(name: &str, opts: &LoadOptions) -> Result<Option<RobotModel>, RobotError> {
    let Some(b) = BUILTIN_URDFS.iter().find(|b| b.name == name) else {
        return Ok(None);
    };
    let path = robots_dir().join(b.file);
    let text = std::fs::read_to_string(&path).map_err(|source| RobotError::Io {
        path: path.clone(),
        source,
    })?;
    from_wrapper_str(&text, &path, &opts.packages).map(Some)
}

// ---------------------------------------------------------------------------------------------
// The check before parsing: well-formed XML, no xacro, element lines.

/// Declares every namespace prefix that is used but not declared (real URDFs carry such
/// attributes), on the root element's line so that line numbers stay.
fn declare_prefixes(text: &str) -> String {
    let mut used: Vec<String> = Vec::new();
    let bytes = text.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        // A prefix: an XML name directly after '<' or whitespace, followed by ':' and a name.
        if (bytes[i] == b'<' || bytes[i].is_ascii_whitespace() || bytes[i] == b'/')
            && i + 1 < bytes.len()
        {
            let start = i + 1;
            let mut j = start;
            while j < bytes.len()
                && (bytes[j].is_ascii_alphanumeric() || bytes[j] == b'_' || bytes[j] == b'-')
            {
                j += 1;
            }
            if j > start
                && j + 1 < bytes.len()
                && bytes[j] == b':'
                && (bytes[j + 1].is_ascii_alphabetic() || bytes[j + 1] == b'_')
            {
                let p = &text[start..j];
                if p != "xmlns" && p != "xml" && !used.iter().any(|u| u == p) {
                    used.push(p.to_string());
                }
            }
        }
        i += 1;
    }
    let missing: Vec<&String> = used
        .iter()
        .filter(|p| !text.contains(&format!("xmlns:{p}=")))
        .collect();
    if missing.is_empty() {
        return text.to_string();
    }
    let Some(pos) = text.find("<robot") else {
        return text.to_string();
    };
    let decl: String = missing
        .iter()
        .map(|p| format!(" xmlns:{p}=\"urn:rpar:undeclared:{p}\""))
        .collect();
    let at = pos + "<robot".len();
    format!("{}{}{}", &text[..at], decl, &text[at..])
}

/// The text with undeclared namespace prefixes declared, for the XML parsers.
pub(super) fn declared(text: &str) -> String {
    declare_prefixes(text)
}

/// What the check learns: joint lines and the links that have an `<inertial>`.
struct Checked {
    joint_lines: HashMap<String, u32>,
    with_inertial: Vec<String>,
    fixed_text: String,
}

fn check(text: &str, path: &Path) -> Result<Checked, UrdfError> {
    let fixed = declare_prefixes(text);
    let doc = roxmltree::Document::parse(&fixed).map_err(|e| {
        let p = e.pos();
        UrdfError::Xml {
            path: path.to_path_buf(),
            line: p.row,
            column: p.col,
            message: e.to_string(),
        }
    })?;
    let name = path
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    // Line numbers from one index of the newlines (roxmltree's `text_pos_at` counts them from
    // the start of the text at every call, which made checking a URDF quadratic in its size).
    let newlines: Vec<usize> = fixed
        .bytes()
        .enumerate()
        .filter(|(_, b)| *b == b'\n')
        .map(|(i, _)| i)
        .collect();
    let line_of = |n: roxmltree::Node| {
        u32::try_from(newlines.partition_point(|&i| i < n.range().start) + 1).unwrap_or(u32::MAX)
    };
    let mut joint_lines = HashMap::new();
    let mut with_inertial = Vec::new();
    for n in doc.descendants().filter(|n| n.is_element()) {
        let tag = n.tag_name();
        let ns = tag.namespace().unwrap_or("");
        if ns.contains("xacro") || ns.ends_with(":xacro") {
            return Err(UrdfError::Xacro {
                path: path.to_path_buf(),
                line: line_of(n),
                what: format!("element <xacro:{}>", tag.name()),
                name,
            });
        }
        if let Some(a) = n.attributes().find(|a| a.value().contains("${")) {
            return Err(UrdfError::Xacro {
                path: path.to_path_buf(),
                line: line_of(n),
                what: format!("expression {}=\"{}\"", a.name(), a.value()),
                name,
            });
        }
        check_numbers(n, path, line_of(n))?;
        match tag.name() {
            // Top-level joints only: a <transmission> names joints too.
            "joint" if ns.is_empty() && n.parent_element() == Some(doc.root_element()) => {
                if let Some(j) = n.attribute("name") {
                    joint_lines.insert(j.to_string(), line_of(n));
                }
            }
            "link" if ns.is_empty() => {
                if n.children().any(|c| c.has_tag_name("inertial"))
                    && let Some(l) = n.attribute("name")
                {
                    with_inertial.push(l.to_string());
                }
            }
            _ => {}
        }
    }
    if doc.root_element().tag_name().name() != "robot" {
        return Err(UrdfError::Format {
            path: path.to_path_buf(),
            message: format!(
                "the root element is <{}>, expected <robot>",
                doc.root_element().tag_name().name()
            ),
        });
    }
    Ok(Checked {
        joint_lines,
        with_inertial,
        fixed_text: fixed,
    })
}

/// The joint or link an element belongs to, for errors: `joint 'name'`, `link 'name'`, or the
/// element itself.
fn owner_of(n: roxmltree::Node) -> String {
    n.ancestors()
        .filter(|a| a.is_element())
        .find(|a| matches!(a.tag_name().name(), "joint" | "link"))
        .map_or_else(
            || format!("<{}>", n.tag_name().name()),
            |a| {
                format!(
                    "{} '{}'",
                    a.tag_name().name(),
                    a.attribute("name").unwrap_or("?")
                )
            },
        )
}

/// The numeric attributes of URDF elements that rpar reads (origins, axes, limits, dynamics,
/// inertials, geometry), each checked to be finite; masses not negative and inertia tensors
/// positive semi-definite, so that a hand-edited file with `nan` or a sign slip is refused with
/// its line instead of giving `null` poses or negative torques.
fn check_numbers(n: roxmltree::Node, path: &Path, line: u32) -> Result<(), UrdfError> {
    const NUMERIC: &[(&str, &[&str])] = &[
        ("origin", &["xyz", "rpy"]),
        ("axis", &["xyz"]),
        ("limit", &["lower", "upper", "effort", "velocity"]),
        ("dynamics", &["damping", "friction"]),
        ("mass", &["value"]),
        ("inertia", &["ixx", "ixy", "ixz", "iyy", "iyz", "izz"]),
        ("box", &["size"]),
        ("cylinder", &["radius", "length"]),
        ("sphere", &["radius"]),
        ("mesh", &["scale"]),
        (
            "safety_controller",
            &[
                "soft_lower_limit",
                "soft_upper_limit",
                "k_position",
                "k_velocity",
            ],
        ),
    ];
    let tag = n.tag_name().name();
    let Some((_, attrs)) = NUMERIC.iter().find(|(t, _)| *t == tag) else {
        return Ok(());
    };
    let err = |attribute: &str, value: &str, message: String| UrdfError::Value {
        path: path.to_path_buf(),
        line,
        owner: owner_of(n),
        element: tag.to_string(),
        attribute: attribute.to_string(),
        value: value.to_string(),
        message,
    };
    let mut values = HashMap::new();
    for &a in *attrs {
        let Some(v) = n.attribute(a) else { continue };
        for tok in v.split_whitespace() {
            // A malformed number is urdf-rs's to report; a parsed `nan` or `inf` is ours.
            if let Ok(x) = tok.parse::<f64>() {
                if !x.is_finite() {
                    return Err(err(
                        a,
                        v,
                        format!("expected a finite number, found `{tok}`"),
                    ));
                }
                values.insert(a, x);
            }
        }
    }
    match tag {
        "mass" => {
            if let Some(&m) = values.get("value")
                && m < 0.0
            {
                return Err(err(
                    "value",
                    n.attribute("value").unwrap_or(""),
                    format!("expected a mass of at least 0 kg, found {m} kg"),
                ));
            }
        }
        "inertia" => {
            let g = |k: &str| values.get(k).copied().unwrap_or(0.0);
            let m = Matrix3::new(
                g("ixx"),
                g("ixy"),
                g("ixz"),
                g("ixy"),
                g("iyy"),
                g("iyz"),
                g("ixz"),
                g("iyz"),
                g("izz"),
            );
            let eig = m.symmetric_eigenvalues();
            let scale = eig.iter().fold(0.0f64, |a, e| a.max(e.abs())).max(1e-12);
            if let Some(min) = eig.iter().copied().reduce(f64::min)
                && min < -1e-9 * scale
            {
                return Err(err(
                    "ixx",
                    n.attribute("ixx").unwrap_or(""),
                    format!(
                        "the inertia tensor is not positive semi-definite (eigenvalues {:.3e}, \
                         {:.3e}, {:.3e} kg·m²); expected ixx, iyy, izz ≥ 0 that satisfy the \
                         triangle inequality, with small products",
                        eig[0], eig[1], eig[2]
                    ),
                ));
            }
        }
        _ => {}
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// The chain.

fn urdf_pose(p: &urdf_rs::Pose) -> Pose {
    pose::from_xyz_rpy(p.xyz.0, p.rpy.0)
}

/// The inertial data of a URDF link in its own frame: mass, centre of mass, inertia about it.
fn inertial(l: &urdf_rs::Link) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let i = &l.inertial;
    let o = urdf_pose(&i.origin);
    let r = o.rotation.to_rotation_matrix();
    let t = &i.inertia;
    let local = Matrix3::new(
        t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
    );
    (
        i.mass.value,
        o.translation.vector,
        r.matrix() * local * r.matrix().transpose(),
    )
}

/// Adds a rigid body (mass, centre and inertia in frame `f`, placed by `t_f` in the link
/// frame) to the accumulated body of a link, by the parallel-axis theorem.
fn merge(
    acc: &mut (f64, Vector3<f64>, Matrix3<f64>),
    t_f: &Pose,
    body: (f64, Vector3<f64>, Matrix3<f64>),
) {
    let (m2, c2, i2) = body;
    if m2 <= 0.0 {
        return;
    }
    let r = t_f.rotation.to_rotation_matrix();
    let c2 = t_f * nalgebra::Point3::from(c2);
    let i2 = r.matrix() * i2 * r.matrix().transpose();
    let (m1, c1, i1) = *acc;
    let m = m1 + m2;
    let c = (c1 * m1 + c2.coords * m2) / m;
    let shift =
        |mass: f64, d: Vector3<f64>| (Matrix3::identity() * d.dot(&d) - d * d.transpose()) * mass;
    let i = i1 + shift(m1, c1 - c) + i2 + shift(m2, c2.coords - c);
    *acc = (m, c, i);
}

fn geometry(g: &urdf_rs::Geometry, base: &Path, packages: &PackagePaths) -> Geometry {
    match g {
        urdf_rs::Geometry::Box { size } => Geometry::Box(size.0),
        urdf_rs::Geometry::Cylinder { radius, length }
        | urdf_rs::Geometry::Capsule { radius, length } => Geometry::Cylinder {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere(*radius),
        urdf_rs::Geometry::Mesh { filename, scale } => Geometry::Mesh {
            path: packages.resolve(filename, base),
            uri: filename.clone(),
            scale: scale.map(|s| s.0).unwrap_or([1.0; 3]),
        },
    }
}

/// The link tree of a URDF: each link's index and parent joint, and the one root. A link named
/// by a joint but not defined, a link with two parents, a cycle of joints and more than one root
/// are each named as such.
fn link_tree<'r>(
    robot: &'r urdf_rs::Robot,
    path: &Path,
) -> Result<(HashMap<&'r str, usize>, HashMap<&'r str, usize>, &'r str), UrdfError> {
    let tree_err = |message: String| UrdfError::Tree {
        path: path.to_path_buf(),
        message,
    };
    let link_index: HashMap<&str, usize> = robot
        .links
        .iter()
        .enumerate()
        .map(|(i, l)| (l.name.as_str(), i))
        .collect();
    // Parent joint of each link.
    let mut parent_joint: HashMap<&str, usize> = HashMap::new();
    for (k, j) in robot.joints.iter().enumerate() {
        for l in [&j.parent.link, &j.child.link] {
            if !link_index.contains_key(l.as_str()) {
                return Err(tree_err(format!(
                    "joint '{}' names link '{l}', which is not defined",
                    j.name
                )));
            }
        }
        if let Some(first) = parent_joint.insert(j.child.link.as_str(), k) {
            return Err(tree_err(format!(
                "link '{}' has two parents: it is the child of joint '{}' and of joint '{}'; \
                 expected one parent joint per link (a tree)",
                j.child.link, robot.joints[first].name, j.name
            )));
        }
    }
    // A loop of joints: walking up from any of its links comes back to it.
    for l in &robot.links {
        let mut seen = vec![l.name.as_str()];
        let mut cur = l.name.as_str();
        while let Some(&k) = parent_joint.get(cur) {
            cur = robot.joints[k].parent.link.as_str();
            if let Some(at) = seen.iter().position(|s| *s == cur) {
                let mut cycle: Vec<&str> = seen[at..].to_vec();
                cycle.reverse();
                cycle.push(cycle[0]);
                return Err(tree_err(format!(
                    "the joints form a cycle: {} (each link is the parent of the next); \
                     expected a tree",
                    cycle.join(" → ")
                )));
            }
            seen.push(cur);
        }
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|l| !parent_joint.contains_key(l))
        .collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => return Err(tree_err("no root link: the joints form a cycle".into())),
        many => {
            return Err(tree_err(format!(
                "{} root links ({}); expected one tree",
                many.len(),
                many.join(", ")
            )));
        }
    };
    Ok((link_index, parent_joint, root))
}

/// Whether a joint moves (revolute, continuous or prismatic).
fn movable(j: &urdf_rs::Joint) -> bool {
    matches!(
        j.joint_type,
        urdf_rs::JointType::Revolute
            | urdf_rs::JointType::Continuous
            | urdf_rs::JointType::Prismatic
    )
}

/// The tip link: the one asked for, else `tool0`, else the deepest link (the first in the file
/// among equals).
fn choose_tip(
    robot: &urdf_rs::Robot,
    opts: &LoadOptions,
    path: &Path,
    link_index: &HashMap<&str, usize>,
    parent_joint: &HashMap<&str, usize>,
    root: &str,
) -> Result<String, UrdfError> {
    let depth = |l: &str| {
        let mut d = 0;
        let mut cur = l;
        while let Some(&k) = parent_joint.get(cur) {
            cur = robot.joints[k].parent.link.as_str();
            d += 1;
            if d > robot.joints.len() {
                break;
            }
        }
        d
    };
    Ok(match &opts.tip {
        Some(t) => {
            if !link_index.contains_key(t.as_str()) {
                return Err(UrdfError::Tip {
                    path: path.to_path_buf(),
                    tip: t.clone(),
                    known: robot
                        .links
                        .iter()
                        .map(|l| l.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", "),
                });
            }
            t.clone()
        }
        None if link_index.contains_key("tool0") => "tool0".to_string(),
        None => robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .max_by_key(|l| (depth(l), std::cmp::Reverse(link_index[l])))
            .unwrap_or(root)
            .to_string(),
    })
}

/// The joints from the root to the tip, each of a type a chain can have, with 6 or 7 of them
/// moving.
fn movable_chain(
    robot: &urdf_rs::Robot,
    parent_joint: &HashMap<&str, usize>,
    root: &str,
    tip: &str,
    path: &Path,
    joint_err: &dyn Fn(&urdf_rs::Joint, String) -> UrdfError,
) -> Result<Vec<usize>, UrdfError> {
    // The joints from the root to the tip.
    let mut chain_joints = Vec::new();
    let mut cur = tip;
    while let Some(&k) = parent_joint.get(cur) {
        chain_joints.push(k);
        cur = robot.joints[k].parent.link.as_str();
    }
    chain_joints.reverse();
    for &k in &chain_joints {
        let j = &robot.joints[k];
        if matches!(
            j.joint_type,
            urdf_rs::JointType::Floating
                | urdf_rs::JointType::Planar
                | urdf_rs::JointType::Spherical
        ) {
            return Err(joint_err(
                j,
                format!(
                    "type {:?} on the chain; expected revolute, continuous, prismatic or fixed",
                    j.joint_type
                ),
            ));
        }
    }
    let n_movable = chain_joints
        .iter()
        .filter(|&&k| movable(&robot.joints[k]))
        .count();
    if !(MIN_DOF..=MAX_DOF).contains(&n_movable) {
        return Err(UrdfError::JointCount {
            path: path.to_path_buf(),
            root: root.to_string(),
            tip: tip.to_string(),
            found: n_movable,
            joints: chain_joints
                .iter()
                .filter(|&&k| movable(&robot.joints[k]))
                .map(|&k| robot.joints[k].name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        });
    }

    Ok(chain_joints)
}

/// One moving joint of the chain as a link at `origin` (from the previous chain frame): its
/// axis, limits, speed and acceleration; inertia comes later.
fn chain_link(
    j: &urdf_rs::Joint,
    origin: Pose,
    joint_err: &dyn Fn(&urdf_rs::Joint, String) -> UrdfError,
    warnings: &mut Vec<String>,
) -> Result<Link, UrdfError> {
    let axis = Vector3::from(j.axis.xyz.0);
    if axis.norm() < 1e-9 || !axis.iter().all(|v| v.is_finite()) {
        return Err(joint_err(
            j,
            format!("axis {:?}; expected a non-zero direction", j.axis.xyz.0),
        ));
    }
    let axis = axis.normalize();
    let lim = &j.limit;
    let kind = match j.joint_type {
        urdf_rs::JointType::Prismatic => JointKind::Prismatic,
        _ => JointKind::Revolute,
    };
    let limits = if j.joint_type == urdf_rs::JointType::Continuous {
        let turn = 2.0 * std::f64::consts::PI;
        let (lo, hi) = (lim.lower, lim.upper);
        if lo.is_finite() && hi.is_finite() && lo < hi {
            (lo, hi)
        } else {
            (-turn, turn)
        }
    } else if lim.lower.is_finite() && lim.upper.is_finite() && lim.lower < lim.upper {
        (lim.lower, lim.upper)
    } else {
        return Err(joint_err(
            j,
            format!(
                "{:?} joint with no usable <limit lower=… upper=…> (found lower {} upper {}); expected lower < upper",
                j.joint_type, lim.lower, lim.upper
            ),
        ));
    };
    let vmax = if lim.velocity > 0.0 && lim.velocity.is_finite() {
        lim.velocity
    } else {
        warnings.push(format!(
            "joint '{}' has no velocity limit: 1 rad/s assumed",
            j.name
        ));
        1.0
    };
    let amax = if lim.acceleration > 0.0 && lim.acceleration.is_finite() {
        lim.acceleration
    } else {
        4.0 * vmax
    };
    Ok(Link {
        joint: j.name.clone(),
        name: j.child.link.clone(),
        kind,
        origin,
        origin_frame: crate::kinematics::LinkFrame::from_pose(&origin),
        axis_kind: crate::kinematics::AxisKind::of(&axis),
        axis,
        limits,
        vmax,
        amax,
        effort: (lim.effort > 0.0 && lim.effort.is_finite()).then_some(lim.effort),
        mass: 0.0,
        com: Vector3::zeros(),
        inertia: Matrix3::zeros(),
    })
}

/// Off-chain links, placed from their parents at zero joint positions (parents first: the
/// joints are visited until nothing new is placed).
fn place_off_chain(
    robot: &urdf_rs::Robot,
    placed: &mut HashMap<String, (usize, Pose)>,
) -> Vec<OffChain> {
    let mut off_chain = Vec::new();
    loop {
        let mut progress = false;
        for j in &robot.joints {
            if placed.contains_key(&j.child.link) {
                continue;
            }
            if let Some(&(frame, t)) = placed.get(&j.parent.link) {
                let t = t * urdf_pose(&j.origin);
                placed.insert(j.child.link.clone(), (frame, t));
                off_chain.push(OffChain {
                    name: j.child.link.clone(),
                    parent: frame,
                    origin: t,
                });
                progress = true;
            }
        }
        if !progress {
            break;
        }
    }
    off_chain
}

/// Each placed link's inertia merged into its chain frame's body, and its visuals; warns of
/// missing meshes and of moving links with no inertia.
#[allow(clippy::too_many_arguments)]
fn inertia_and_visuals(
    robot: &urdf_rs::Robot,
    checked: &Checked,
    placed: &HashMap<String, (usize, Pose)>,
    bodies: &mut [(f64, Vector3<f64>, Matrix3<f64>)],
    links: &[Link],
    base_dir: &Path,
    opts: &LoadOptions,
    warnings: &mut Vec<String>,
) -> Vec<Visual> {
    let n = links.len();
    let mut no_inertial = Vec::new();
    let mut visuals = Vec::new();
    for l in &robot.links {
        let Some(&(frame, t)) = placed.get(&l.name) else {
            continue;
        };
        if checked.with_inertial.contains(&l.name) {
            merge(&mut bodies[frame.min(n)], &t, inertial(l));
        } else if frame > 0 {
            no_inertial.push(l.name.clone());
        }
        for v in &l.visual {
            let geometry = geometry(&v.geometry, base_dir, &opts.packages);
            if let Geometry::Mesh {
                path: None, uri, ..
            } = &geometry
            {
                warnings.push(format!(
                    "link '{}': mesh '{uri}' not found (searched --package-path, RPAR_PACKAGE_PATH, ROS_PACKAGE_PATH and the URDF's folders); drawn as a primitive",
                    l.name
                ));
            }
            let rgba = v
                .material
                .as_ref()
                .and_then(|m| {
                    m.color.as_ref().map(|c| c.rgba.0).or_else(|| {
                        robot
                            .materials
                            .iter()
                            .find(|g| g.name == m.name)
                            .and_then(|g| g.color.as_ref().map(|c| c.rgba.0))
                    })
                })
                .map(|c| c.map(|x| x as f32));
            visuals.push(Visual {
                frame,
                origin: t * urdf_pose(&v.origin),
                geometry,
                rgba,
            });
        }
    }
    if !no_inertial.is_empty() {
        let moving: Vec<&String> = no_inertial
            .iter()
            .filter(|l| links.iter().any(|k| &&k.name == l))
            .collect();
        if !moving.is_empty() {
            warnings.push(format!(
                "links with no <inertial>: {}; gravity is zero for them",
                moving
                    .iter()
                    .map(|s| s.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
    }
    visuals
}

/// Loads a URDF robot from its text; `path` names it in errors and anchors relative URIs.
pub fn from_urdf_str(text: &str, path: &Path, opts: &LoadOptions) -> Result<RobotModel, UrdfError> {
    let checked = check(text, path)?;
    let robot = urdf_rs::read_from_string(&checked.fixed_text).map_err(|e| UrdfError::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let (link_index, parent_joint, root) = link_tree(&robot, path)?;
    let tip = choose_tip(&robot, opts, path, &link_index, &parent_joint, root)?;
    let line = |j: &str| checked.joint_lines.get(j).copied().unwrap_or(0);
    let joint_err = |j: &urdf_rs::Joint, message: String| UrdfError::Joint {
        path: path.to_path_buf(),
        line: line(&j.name),
        joint: j.name.clone(),
        message,
    };
    let chain_joints = movable_chain(&robot, &parent_joint, root, &tip, path, &joint_err)?;
    let n_movable = chain_joints
        .iter()
        .filter(|&&k| movable(&robot.joints[k]))
        .count();

    // Walk the chain: `pending` is the fixed transform since the last chain frame.
    let mut warnings = Vec::new();
    let mut links: Vec<Link> = Vec::new();
    let mut pending = Pose::identity();
    // Where each link of the file sits: (chain frame, frame_T_link).
    let mut placed: HashMap<String, (usize, Pose)> = HashMap::new();
    placed.insert(root.to_string(), (0, Pose::identity()));
    let mut bodies: Vec<(f64, Vector3<f64>, Matrix3<f64>)> =
        vec![(0.0, Vector3::zeros(), Matrix3::zeros()); n_movable + 1];
    for &k in &chain_joints {
        let j = &robot.joints[k];
        let origin = urdf_pose(&j.origin);
        if !movable(j) {
            pending *= origin;
            let frame = links.len();
            placed.insert(j.child.link.clone(), (frame, pending));
            continue;
        }
        links.push(chain_link(j, pending * origin, &joint_err, &mut warnings)?);
        pending = Pose::identity();
        placed.insert(j.child.link.clone(), (links.len(), Pose::identity()));
    }
    let n = links.len();
    let flange = pending;
    let off_chain = place_off_chain(&robot, &mut placed);
    let visuals = inertia_and_visuals(
        &robot,
        &checked,
        &placed,
        &mut bodies,
        &links,
        &base_dir,
        opts,
        &mut warnings,
    );
    for (i, l) in links.iter_mut().enumerate() {
        let (m, c, inertia) = bodies[i + 1];
        l.mass = m;
        l.com = c;
        l.inertia = inertia;
    }
    let home = Joints::from_fn(n, |i| {
        let (lo, hi) = links[i].limits;
        0.0f64.clamp(lo, hi)
    });
    let mut model = RobotModel {
        name: robot.name.clone(),
        title: robot.name.clone(),
        manufacturer: String::new(),
        source: format!("URDF {}", path.display()),
        gravity: Vector3::new(0.0, 0.0, -9.81),
        mount: Pose::identity(),
        links,
        flange,
        flange_cache: (crate::kinematics::LinkFrame::from_pose(&flange), flange),
        tip,
        tool: Pose::identity(),
        end_effector: BoundingCylinder {
            radius: 0.04,
            length: 0.10,
            tool_t_cylinder: Pose::identity(),
        },
        home,
        critical_parts: Vec::new(),
        solver: super::Solver::Numerical,
        visuals,
        off_chain,
        warnings,
    };
    model.solver = crate::ik::classify::classify(&model);
    Ok(model)
}

// ---------------------------------------------------------------------------------------------
// The wrapper RON file.

/// Whether a RON robot file wraps a URDF (it has a `urdf:` field).
pub fn is_wrapper(text: &str) -> bool {
    text.lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .any(|l| {
            let t = l.trim_start().trim_start_matches('(').trim_start();
            t.starts_with("urdf:") || t.starts_with("urdf :")
        })
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WrapperFile {
    /// The URDF, relative to this file.
    urdf: String,
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    title: Option<String>,
    #[serde(default)]
    manufacturer: Option<String>,
    #[serde(default)]
    source: Option<String>,
    #[serde(default)]
    tip: Option<String>,
    #[serde(default)]
    package_paths: Vec<(String, String)>,
    #[serde(default)]
    mount: Option<PoseFile>,
    #[serde(default)]
    tool: Option<PoseFile>,
    #[serde(default)]
    end_effector: Option<CylinderFile>,
    #[serde(default)]
    home_deg: Vec<f64>,
    #[serde(default)]
    vmax_deg_s: Vec<f64>,
    #[serde(default)]
    amax_deg_s2: Vec<f64>,
    #[serde(default)]
    critical: Vec<CriticalFile>,
    /// Links whose URDF collision geometry become critical parts.
    #[serde(default)]
    collision_parts: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CriticalFile {
    name: String,
    /// The link it is fixed to, or `tool`.
    link: String,
    shape: crate::cfv::Shape,
    #[serde(default)]
    xyz: [f64; 3],
    #[serde(default)]
    rpy_deg: [f64; 3],
}

/// The chain frame of a link name (`tool` for the tool frame) and the link's placement in it.
pub(super) fn frame_of(model: &RobotModel, link: &str) -> Option<(usize, Pose)> {
    if link == "tool" {
        return Some((model.tool_frame(), Pose::identity()));
    }
    if link == model.tip {
        return Some((model.dof(), model.flange));
    }
    if let Some(i) = model.links.iter().position(|l| l.name == link) {
        return Some((i + 1, Pose::identity()));
    }
    model
        .off_chain
        .iter()
        .find(|o| o.name == link)
        .map(|o| (o.parent, o.origin))
}

/// The wrapper's home, speed and acceleration per joint, each checked.
fn joint_overrides(
    w: &WrapperFile,
    m: &mut RobotModel,
    invalid: &dyn Fn(&str, String) -> RobotError,
) -> Result<(), RobotError> {
    let n = m.dof();
    let per_joint = |v: &[f64], field: &str| -> Result<Option<Joints>, RobotError> {
        match v.len() {
            0 => Ok(None),
            k if k == n && v.iter().all(|x| x.is_finite()) => {
                Ok(Some(Joints::from_fn(n, |i| v[i].to_radians())))
            }
            k => Err(invalid(
                field,
                format!("expected {n} finite values (one per joint), found {k}"),
            )),
        }
    };
    if let Some(h) = per_joint(&w.home_deg, "home_deg")? {
        if !m.within_limits(&h, 1e-9) {
            return Err(invalid(
                "home_deg",
                "the home configuration is outside the joint limits".into(),
            ));
        }
        m.home = h;
    }
    if let Some(v) = per_joint(&w.vmax_deg_s, "vmax_deg_s")? {
        if v.iter().any(|x| *x <= 0.0) {
            return Err(invalid("vmax_deg_s", "expected positive speeds".into()));
        }
        for (l, x) in m.links.iter_mut().zip(v.iter()) {
            l.vmax = *x;
        }
    }
    if let Some(v) = per_joint(&w.amax_deg_s2, "amax_deg_s2")? {
        if v.iter().any(|x| *x <= 0.0) {
            return Err(invalid(
                "amax_deg_s2",
                "expected positive accelerations".into(),
            ));
        }
        for (l, x) in m.links.iter_mut().zip(v.iter()) {
            l.amax = *x;
        }
    }
    Ok(())
}

/// The wrapper's critical parts, and the collision parts from the URDF's meshes.
fn critical_parts(
    w: &WrapperFile,
    m: &mut RobotModel,
    (urdf_text, urdf_path, opts): (&str, &Path, &LoadOptions),
    invalid: &dyn Fn(&str, String) -> RobotError,
) -> Result<(), RobotError> {
    for (i, c) in w.critical.iter().enumerate() {
        let field = format!("critical[{i}].link");
        let (frame, t) = frame_of(m, &c.link)
            .ok_or_else(|| invalid(&field, format!("no link named '{}' (or `tool`)", c.link)))?;
        if !c.shape.is_valid() {
            return Err(invalid(
                &format!("critical[{i}].shape"),
                "expected positive, finite dimensions".into(),
            ));
        }
        m.critical_parts.push(CriticalPart {
            name: c.name.clone(),
            frame,
            shape: c.shape,
            offset: t * pose::from_xyz_rpy(c.xyz, c.rpy_deg.map(f64::to_radians)),
        });
    }
    for (i, link) in w.collision_parts.iter().enumerate() {
        let parts = super::collision::parts_of(urdf_text, urdf_path, opts, m, link)
            .map_err(|e| invalid(&format!("collision_parts[{i}]"), e.to_string()))?;
        m.critical_parts.extend(parts);
    }
    Ok(())
}

/// Loads a robot RON file that wraps a URDF.
pub fn from_wrapper_str(
    text: &str,
    path: &Path,
    packages: &PackagePaths,
) -> Result<RobotModel, RobotError> {
    let w: WrapperFile = crate::io::from_ron(
        text,
        path,
        "a robot file wrapping a URDF, see assets/robots/ur5e/ur5e.ron",
    )?;
    let invalid = |field: &str, message: String| RobotError::Invalid {
        path: path.to_path_buf(),
        field: field.to_string(),
        message,
    };
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let urdf_path = dir.join(&w.urdf);
    let urdf_text = std::fs::read_to_string(&urdf_path).map_err(|source| RobotError::Io {
        path: urdf_path.clone(),
        source,
    })?;
    let mut packages = packages.clone();
    for (n, d) in &w.package_paths {
        packages.explicit.push((n.clone(), dir.join(d)));
    }
    let opts = LoadOptions {
        packages,
        tip: w.tip.clone(),
    };
    let mut m = from_urdf_str(&urdf_text, &urdf_path, &opts)?;
    if let Some(v) = w.name.clone() {
        m.name = v;
    }
    if let Some(v) = w.title.clone() {
        m.title = v;
    }
    if let Some(v) = w.manufacturer.clone() {
        m.manufacturer = v;
    }
    if let Some(v) = w.source.clone() {
        m.source = v;
    }
    if let Some(p) = &w.mount {
        m.mount = p.to_pose();
    }
    if let Some(p) = &w.tool {
        m.tool = p.to_pose();
    }
    if let Some(c) = &w.end_effector {
        if !(c.radius > 0.0 && c.length > 0.0 && c.radius.is_finite() && c.length.is_finite()) {
            return Err(invalid(
                "end_effector",
                "expected a radius and a length > 0 m".into(),
            ));
        }
        m.end_effector = BoundingCylinder {
            radius: c.radius,
            length: c.length,
            tool_t_cylinder: pose::from_xyz_rpy(c.xyz, c.rpy_deg.map(f64::to_radians)),
        };
    }
    joint_overrides(&w, &mut m, &invalid)?;
    critical_parts(&w, &mut m, (&urdf_text, &urdf_path, &opts), &invalid)?;
    Ok(m)
}

/// A `--package` that is not `NAME=DIR`.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("expected NAME=DIR, found '{0}'")]
pub struct PackagePairError(pub String);
