//! Errors from reading a robot description.

use std::fmt;
use std::path::PathBuf;

/// An error in a robot description, with where it was found: the file (when
/// the text came from one), the line (when the parser knows it) and what is
/// wrong.
#[derive(Debug)]
pub struct UrdfError {
    pub file: Option<PathBuf>,
    pub line: Option<u32>,
    pub kind: UrdfErrorKind,
}

/// What is wrong with a robot description. Every variant names the element
/// it is about.
#[derive(Debug, thiserror::Error)]
pub enum UrdfErrorKind {
    #[error("cannot read the file: {0}")]
    Io(#[source] std::io::Error),
    #[error("malformed XML: {0}")]
    Xml(String),
    #[error("the document's root element is <{0}>, expected <robot>")]
    NotARobot(String),
    #[error("<{element}> is missing its required attribute '{attribute}'")]
    MissingAttribute {
        element: String,
        attribute: &'static str,
    },
    #[error("<{element}> is missing its required child <{child}>")]
    MissingChild {
        element: String,
        child: &'static str,
    },
    #[error("{element}: attribute '{attribute}' = \"{value}\" is not {expected}")]
    BadNumber {
        element: String,
        attribute: &'static str,
        value: String,
        expected: &'static str,
    },
    #[error("{element}: {what} must be {requirement}, got {value}")]
    OutOfRange {
        element: String,
        what: &'static str,
        requirement: &'static str,
        value: f64,
    },
    #[error("link '{0}' is defined twice")]
    DuplicateLink(String),
    #[error("joint '{0}' is defined twice")]
    DuplicateJoint(String),
    #[error("joint '{joint}' has unknown type '{kind}' (expected revolute, continuous, prismatic or fixed)")]
    UnknownJointType { joint: String, kind: String },
    #[error("joint '{joint}' has type '{kind}', which gait does not support (use revolute, continuous, prismatic or fixed)")]
    UnsupportedJointType { joint: String, kind: String },
    #[error("joint '{joint}': its {role} link '{link}' is not defined")]
    MissingLink {
        joint: String,
        role: &'static str,
        link: String,
    },
    #[error("link '{link}' is the child of two joints, '{first}' and '{second}'")]
    TwoParents {
        link: String,
        first: String,
        second: String,
    },
    #[error("joint '{joint}' connects link '{link}' to itself")]
    SelfLoop { joint: String, link: String },
    #[error("the links {0:?} form a cycle: a robot must be a tree")]
    Cycle(Vec<String>),
    #[error("the robot has several root links ({0:?}); it must have exactly one")]
    SeveralRoots(Vec<String>),
    #[error("the robot has no links")]
    NoLinks,
    #[error("link '{link}': negative mass {mass}")]
    NegativeMass { link: String, mass: f64 },
    #[error("link '{link}': the inertia tensor is not positive (semi-)definite: it has a negative principal moment (ixx={ixx}, iyy={iyy}, izz={izz}, ixy={ixy}, ixz={ixz}, iyz={iyz})")]
    InertiaNotPositiveSemiDefinite {
        link: String,
        ixx: f64,
        iyy: f64,
        izz: f64,
        ixy: f64,
        ixz: f64,
        iyz: f64,
    },
    #[error("joint '{0}': its axis is the zero vector")]
    ZeroAxis(String),
    #[error("{element}: <geometry> must hold exactly one shape (box, cylinder, sphere, capsule or mesh)")]
    BadGeometry { element: String },
}

impl UrdfError {
    pub(crate) fn new(kind: UrdfErrorKind, line: Option<u32>) -> Self {
        Self {
            file: None,
            line,
            kind,
        }
    }

    pub(crate) fn in_file(mut self, file: Option<PathBuf>) -> Self {
        if self.file.is_none() {
            self.file = file;
        }
        self
    }
}

impl fmt::Display for UrdfError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (&self.file, self.line) {
            (Some(file), Some(line)) => write!(f, "{}:{line}: ", file.display())?,
            (Some(file), None) => write!(f, "{}: ", file.display())?,
            (None, Some(line)) => write!(f, "line {line}: ")?,
            (None, None) => {}
        }
        write!(f, "{}", self.kind)
    }
}

impl std::error::Error for UrdfError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.kind.source()
    }
}
