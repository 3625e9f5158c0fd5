//! Robot files: everything the task needs to know about a robot, in TOML,
//! in the spirit of legged_gym's per-robot configs and Isaac Lab's
//! articulation configs.
//!
//! A robot file names the URDF and says, by joint- and body-name patterns
//! (regular expressions that must match the whole name, as Isaac Lab's):
//! the policy's joint order, the default angles, the PD gains and limits,
//! the action scale, the feet, the bodies whose ground contact ends an
//! episode or is penalised, the base heights and the command ranges. The
//! left–right mirror follows from the joint names ([`crate::mirror`]).
//!
//! [`RobotConfig`] is the file as written (it is also the `[env.robot]`
//! section of a run's config, so a run records its robot); [`Robot`] is
//! the file resolved against the loaded model: indices, and one number per
//! joint.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use gait_model::{LoadOptions, Model};
use regex_lite::Regex;
use serde::{Deserialize, Serialize};

/// The robot files built into gait (`--robot NAME`), and their text.
/// The Go2's URDF is built in too; the others' come from PyPI's
/// `example-robot-data`, found where it installs.
pub const BUILTIN_ROBOTS: [(&str, &str); 4] = [
    ("go2", include_str!("../../../robots/go2/robot.toml")),
    ("a1", include_str!("../../../robots/a1/robot.toml")),
    (
        "anymal_b",
        include_str!("../../../robots/anymal_b/robot.toml"),
    ),
    ("b1", include_str!("../../../robots/b1/robot.toml")),
];

/// The URDF of a built-in robot file (`urdf = "builtin:NAME"`).
fn builtin_urdf(name: &str) -> Option<&'static str> {
    match name {
        "go2" => Some(gait_model::builtin::GO2_URDF),
        _ => None,
    }
}

/// A robot file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// The robot's name (in checkpoints, contracts and messages).
    pub name: String,
    /// `builtin:NAME` (a URDF inside gait), `package://PACKAGE/PATH` (looked
    /// up in `package_paths`, `--package-path`, `GAIT_PACKAGE_PATH`,
    /// `ROS_PACKAGE_PATH` and where PyPI's `example-robot-data` installs),
    /// or a file path (relative to the robot file's folder).
    pub urdf: String,
    /// SHA-256 of the URDF text: written when a run starts, checked when a
    /// checkpoint is loaded. Empty: not yet known.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub urdf_sha256: String,
    /// Folders searched for `package://` names (relative to the robot file).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub package_paths: Vec<PathBuf>,
    /// The policy's joint order (actions and observations); empty: the
    /// model's order.
    #[serde(default)]
    pub joint_order: Vec<String>,
    /// Joint-name pattern → standing angle (rad). Every joint must match
    /// exactly one pattern.
    pub default_joint_angles: BTreeMap<String, f64>,
    /// Joint-name pattern → PD gains and limits. Every joint must match
    /// exactly one pattern.
    pub actuators: BTreeMap<String, Actuator>,
    /// PD target = default angle + action_scale · action.
    pub action_scale: f64,
    /// The feet: frame or body names (or patterns), in order. A foot is
    /// the body that carries it; its ground contact is the foot's contact.
    pub feet: Vec<String>,
    /// Body-name patterns whose ground contact ends an episode.
    #[serde(default)]
    pub terminate_contacts: Vec<String>,
    /// Body-name patterns whose ground contact is penalised
    /// (`rewards.penalised_contact`).
    #[serde(default)]
    pub penalise_contacts: Vec<String>,
    /// Episodes start with the base this high (m), at the default angles.
    pub init_height: f64,
    /// The base height while standing (m), and the height command's range.
    pub nominal_height: f64,
    pub height_range: [f64; 2],
    /// The velocity commands' full ranges (min, max).
    pub commands: CommandRanges,
    /// Derive the left–right mirror from the joint names (for the mirror
    /// loss); `false`: the robot has none.
    #[serde(default = "yes")]
    pub mirror: bool,
    /// Where the file was read from (for messages); not part of the file.
    #[serde(skip)]
    pub origin: Origin,
}

/// Where a robot file was read from: for messages only, so two robots from
/// different places are still equal.
#[derive(Clone, Debug, Default)]
pub struct Origin(pub String);

impl PartialEq for Origin {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

fn yes() -> bool {
    true
}

/// PD gains and limits of the joints a pattern matches.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actuator {
    /// N·m/rad and N·m·s/rad.
    pub kp: f64,
    pub kd: f64,
    /// Torque limit (N·m); absent: the URDF's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub effort: Option<f64>,
    /// Velocity limit (rad/s); absent: the URDF's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<f64>,
    /// The joints' own damping (N·m·s/rad) and friction loss (N·m) on the
    /// robot, a motor's and gearbox's (a reference model's, such as MuJoCo
    /// Menagerie's): what presets that train on the robot's actuator
    /// (`rough`) take as nominal and randomise around. Across joints they
    /// set each joint's share of `sim.damping` and `sim.frictionloss`
    /// (those are the most damped joints' values); a joint whose pattern
    /// gives none, where another's does, has none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frictionloss: Option<f64>,
}

/// Velocity command ranges (min, max): m/s, m/s, rad/s.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandRanges {
    pub vx: [f64; 2],
    pub vy: [f64; 2],
    pub wz: [f64; 2],
}

/// A robot file that cannot be read or does not fit its robot; the message
/// names the file, the key and the joint or body.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    #[error("{origin}: {message}")]
    File { origin: String, message: String },
    #[error("unknown robot '{0}': not a file, and not a built-in robot (built in: go2, a1, anymal_b, b1)")]
    Unknown(String),
    #[error("{origin}: urdf = \"{urdf}\": {message}")]
    Urdf {
        origin: String,
        urdf: String,
        message: String,
    },
    #[error("{origin}: {key}: {message}")]
    Key {
        origin: String,
        key: &'static str,
        message: String,
    },
}

/// The robot file resolved against its model: indices and per-joint numbers.
#[derive(Clone, Debug, PartialEq)]
pub struct Robot {
    /// Policy joint p is model joint `policy_to_model[p]`.
    pub policy_to_model: Vec<usize>,
    /// Joint names in policy order.
    pub joint_names: Vec<String>,
    /// Standing angles in policy order.
    pub default_pose: Vec<f64>,
    /// Per model joint: gains (Kp, Kd), torque and velocity limits.
    pub gains: Vec<[f64; 2]>,
    pub effort: Vec<f64>,
    pub velocity: Vec<f64>,
    /// Per model joint: its share of the damping and of the friction loss
    /// (`Actuator::damping` over the robot's highest; 1 at every joint
    /// where the file gives none).
    pub passive_shares: Vec<[f64; 2]>,
    /// Per foot: its frame's name and index, and the body that carries it.
    pub foot_names: Vec<String>,
    pub foot_frames: Vec<usize>,
    pub feet: Vec<usize>,
    /// Bodies whose ground contact ends an episode, or is penalised.
    pub terminate: Vec<usize>,
    pub penalise: Vec<usize>,
}

impl RobotConfig {
    /// The built-in Unitree Go2 (`robots/go2/robot.toml`).
    pub fn go2() -> Self {
        Self::builtin("go2").expect("the built-in Go2 robot file is valid (tested)")
    }

    /// A built-in robot file by name.
    pub fn builtin(name: &str) -> Result<Self, RobotError> {
        let (_, text) = BUILTIN_ROBOTS
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| RobotError::Unknown(name.to_string()))?;
        Self::parse(text, &format!("built-in robot '{name}'"), None)
    }

    /// `--robot FILE|NAME`: a robot file, or a built-in robot's name.
    pub fn find(file_or_name: &str) -> Result<Self, RobotError> {
        let path = Path::new(file_or_name);
        if path.is_file() {
            Self::from_file(path)
        } else if BUILTIN_ROBOTS.iter().any(|(n, _)| *n == file_or_name) {
            Self::builtin(file_or_name)
        } else if file_or_name.ends_with(".toml") {
            Err(RobotError::File {
                origin: file_or_name.to_string(),
                message: "no such file".into(),
            })
        } else {
            Err(RobotError::Unknown(file_or_name.to_string()))
        }
    }

    /// Reads a robot file. Relative paths in it resolve against its folder.
    pub fn from_file(path: &Path) -> Result<Self, RobotError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| RobotError::File {
            origin: origin.clone(),
            message: e.to_string(),
        })?;
        let dir = path.parent().map(|d| {
            if d.as_os_str().is_empty() {
                Path::new(".")
            } else {
                d
            }
        });
        let dir = dir.map(|d| d.canonicalize().unwrap_or_else(|_| d.to_path_buf()));
        Self::parse(&text, &origin, dir.as_deref())
    }

    /// Robot-file text; `dir` is where relative paths resolve.
    pub fn parse(text: &str, origin: &str, dir: Option<&Path>) -> Result<Self, RobotError> {
        let mut robot: Self = toml::from_str(text).map_err(|e| RobotError::File {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        robot.origin = Origin(origin.to_string());
        if let Some(dir) = dir {
            let is_file_path =
                !robot.urdf.starts_with("builtin:") && !robot.urdf.starts_with("package://");
            if is_file_path && Path::new(&robot.urdf).is_relative() {
                robot.urdf = dir.join(&robot.urdf).display().to_string();
            }
            for p in &mut robot.package_paths {
                if p.is_relative() {
                    *p = dir.join(&*p);
                }
            }
        }
        robot.check_numbers()?;
        Ok(robot)
    }

    fn key_error(&self, key: &'static str, message: impl Into<String>) -> RobotError {
        RobotError::Key {
            origin: self.origin_or_config(),
            key,
            message: message.into(),
        }
    }

    fn origin_or_config(&self) -> String {
        if self.origin.0.is_empty() {
            format!("robot '{}' (env.robot)", self.name)
        } else {
            self.origin.0.clone()
        }
    }

    /// Numbers that cannot be right for any robot.
    fn check_numbers(&self) -> Result<(), RobotError> {
        // Positive and finite (false for NaN, unlike `!(x <= 0.0)`).
        let positive = |x: f64| x.is_finite() && x > 0.0;
        for (pattern, a) in &self.actuators {
            let bad = !(a.kp >= 0.0 && a.kd >= 0.0)
                || a.effort.is_some_and(|e| !positive(e))
                || a.velocity.is_some_and(|v| !positive(v));
            if bad {
                return Err(self.key_error(
                    "actuators",
                    format!("'{pattern}': gains must be ≥ 0 and limits > 0, got {a:?}"),
                ));
            }
            let passive = [a.damping, a.frictionloss];
            if passive
                .iter()
                .flatten()
                .any(|x| !(x.is_finite() && *x >= 0.0))
            {
                return Err(self.key_error(
                    "actuators",
                    format!("'{pattern}': damping and frictionloss must be ≥ 0, got {a:?}"),
                ));
            }
        }
        if !positive(self.action_scale) {
            return Err(self.key_error("action_scale", "must be positive"));
        }
        if !(positive(self.init_height) && positive(self.nominal_height)) {
            return Err(self.key_error(
                "init_height",
                "init_height and nominal_height must be positive",
            ));
        }
        if self.feet.is_empty() {
            return Err(self.key_error("feet", "a legged robot needs at least one foot"));
        }
        Ok(())
    }

    /// The URDF's text and the folder its relative file names resolve in.
    pub fn urdf_text(
        &self,
        extra_paths: &[PathBuf],
    ) -> Result<(String, Option<PathBuf>), RobotError> {
        let urdf_error = |message: String| RobotError::Urdf {
            origin: self.origin_or_config(),
            urdf: self.urdf.clone(),
            message,
        };
        if let Some(name) = self.urdf.strip_prefix("builtin:") {
            let text = builtin_urdf(name)
                .ok_or_else(|| urdf_error(format!("no built-in URDF '{name}' (built in: go2)")))?;
            return Ok((text.to_string(), None));
        }
        let path = if self.urdf.starts_with("package://") {
            let paths = self.search_paths(extra_paths);
            gait_model::urdf::resolve_package(&self.urdf, &paths).ok_or_else(|| {
                urdf_error(format!(
                    "not found in the package paths ({}); install the package \
                     (e.g. `pip install example-robot-data`) or pass --package-path",
                    if paths.is_empty() {
                        "none".to_string()
                    } else {
                        paths
                            .iter()
                            .map(|p| p.display().to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    }
                ))
            })?
        } else {
            PathBuf::from(&self.urdf)
        };
        let text = std::fs::read_to_string(&path)
            .map_err(|e| urdf_error(format!("cannot read {}: {e}", path.display())))?;
        Ok((text, path.parent().map(Path::to_path_buf)))
    }

    /// Every folder searched for `package://` names, in order.
    pub fn search_paths(&self, extra_paths: &[PathBuf]) -> Vec<PathBuf> {
        let mut paths = self.package_paths.clone();
        paths.extend(extra_paths.iter().cloned());
        paths.extend(installed_package_paths());
        paths
    }

    /// Loads the robot's model (floating base) and checks its URDF against
    /// `urdf_sha256` when that is set. Returns the model and the hash.
    pub fn load_model(&self, extra_paths: &[PathBuf]) -> Result<(Model, String), RobotError> {
        let (text, dir) = self.urdf_text(extra_paths)?;
        let hash = sha256_hex(text.as_bytes());
        if !self.urdf_sha256.is_empty() && self.urdf_sha256 != hash {
            return Err(RobotError::Urdf {
                origin: self.origin_or_config(),
                urdf: self.urdf.clone(),
                message: format!(
                    "the URDF has changed since this robot was recorded (SHA-256 {}, recorded {})",
                    short(&hash),
                    short(&self.urdf_sha256)
                ),
            });
        }
        let options = LoadOptions {
            package_paths: self.search_paths(extra_paths),
            root: gait_model::RootChoice::Floating,
        };
        let model = gait_model::parse_str(&text, dir.as_deref(), &options).map_err(|e| {
            RobotError::Urdf {
                origin: self.origin_or_config(),
                urdf: self.urdf.clone(),
                message: e.to_string(),
            }
        })?;
        Ok((model, hash))
    }

    /// Resolves the file against the model: every joint matched to its
    /// angle and actuator, every foot and contact body found.
    pub fn resolve(&self, model: &Model) -> Result<Robot, RobotError> {
        let names: Vec<&str> = model.joints().map(|j| j.name.as_str()).collect();
        let order: Vec<String> = if self.joint_order.is_empty() {
            names.iter().map(|s| s.to_string()).collect()
        } else {
            self.joint_order.clone()
        };
        if order.len() != names.len() {
            return Err(self.key_error(
                "joint_order",
                format!(
                    "lists {} joints, the robot has {} ({})",
                    order.len(),
                    names.len(),
                    names.join(", ")
                ),
            ));
        }
        let mut policy_to_model = Vec::with_capacity(order.len());
        for name in &order {
            let m = model.joint_index(name).ok_or_else(|| {
                self.key_error(
                    "joint_order",
                    format!(
                        "the robot has no joint '{name}' (it has {})",
                        names.join(", ")
                    ),
                )
            })?;
            if policy_to_model.contains(&m) {
                return Err(self.key_error("joint_order", format!("'{name}' is listed twice")));
            }
            policy_to_model.push(m);
        }
        let angles = self.patterns("default_joint_angles", &self.default_joint_angles)?;
        let actuators = self.patterns("actuators", &self.actuators)?;
        let default_pose = order
            .iter()
            .map(|n| self.only_match("default_joint_angles", &angles, n).copied())
            .collect::<Result<Vec<_>, _>>()?;
        let mut gains = Vec::new();
        let mut effort = Vec::new();
        let mut velocity = Vec::new();
        let mut passive_shares = Vec::new();
        let levels = self.passive_levels();
        // A joint's value over the highest; where the file gives none
        // (or none above zero) every joint takes all of the configured one.
        let share = |x: Option<f64>, level: Option<f64>| match level {
            Some(l) if l > 0.0 => x.unwrap_or(0.0) / l,
            _ => 1.0,
        };
        for j in model.joints() {
            let a = self.only_match("actuators", &actuators, &j.name)?;
            gains.push([a.kp, a.kd]);
            effort.push(a.effort.unwrap_or(j.limits.effort));
            velocity.push(a.velocity.unwrap_or(j.limits.velocity));
            passive_shares.push([
                share(a.damping, levels[0]),
                share(a.frictionloss, levels[1]),
            ]);
        }
        let mut feet = Vec::new();
        let mut foot_names = Vec::new();
        let mut foot_frames = Vec::new();
        for pattern in &self.feet {
            let re = self.regex("feet", pattern)?;
            let found: Vec<_> = model
                .frames
                .iter()
                .enumerate()
                .filter(|(_, f)| re.is_match(&f.name))
                .collect();
            if found.is_empty() {
                return Err(self.key_error(
                    "feet",
                    format!("'{pattern}' matches no frame or body of the robot"),
                ));
            }
            for (i, f) in found {
                if feet.contains(&f.body) {
                    return Err(self.key_error(
                        "feet",
                        format!(
                            "'{}' is on body '{}', which already carries a foot",
                            f.name, model.bodies[f.body].name
                        ),
                    ));
                }
                feet.push(f.body);
                foot_names.push(f.name.clone());
                foot_frames.push(i);
            }
        }
        let terminate = self.bodies(model, "terminate_contacts", &self.terminate_contacts)?;
        let penalise = self.bodies(model, "penalise_contacts", &self.penalise_contacts)?;
        if let Some(&b) = terminate.iter().find(|b| feet.contains(b)) {
            return Err(self.key_error(
                "terminate_contacts",
                format!(
                    "body '{}' carries a foot: every step would end the episode",
                    model.bodies[b].name
                ),
            ));
        }
        Ok(Robot {
            policy_to_model,
            joint_names: order,
            default_pose,
            gains,
            effort,
            velocity,
            passive_shares,
            foot_names,
            foot_frames,
            feet,
            terminate,
            penalise,
        })
    }

    fn regex(&self, key: &'static str, pattern: &str) -> Result<Regex, RobotError> {
        Regex::new(&format!("^(?:{pattern})$")).map_err(|e| {
            self.key_error(key, format!("'{pattern}' is not a regular expression: {e}"))
        })
    }

    fn patterns<'a, T>(
        &self,
        key: &'static str,
        table: &'a BTreeMap<String, T>,
    ) -> Result<Vec<(&'a str, Regex, &'a T)>, RobotError> {
        table
            .iter()
            .map(|(p, v)| Ok((p.as_str(), self.regex(key, p)?, v)))
            .collect()
    }

    /// The value of the one pattern that matches `name`.
    fn only_match<'a, T>(
        &self,
        key: &'static str,
        patterns: &[(&str, Regex, &'a T)],
        name: &str,
    ) -> Result<&'a T, RobotError> {
        let mut found = patterns.iter().filter(|(_, re, _)| re.is_match(name));
        match (found.next(), found.next()) {
            (Some((_, _, v)), None) => Ok(v),
            (None, _) => Err(self.key_error(key, format!("no pattern matches joint '{name}'"))),
            (Some((a, _, _)), Some((b, _, _))) => {
                Err(self.key_error(key, format!("joint '{name}' matches both '{a}' and '{b}'")))
            }
        }
    }

    /// The bodies whose names match any of `patterns`; each pattern must
    /// match at least one.
    fn bodies(
        &self,
        model: &Model,
        key: &'static str,
        patterns: &[String],
    ) -> Result<Vec<usize>, RobotError> {
        let mut out = Vec::new();
        for pattern in patterns {
            let re = self.regex(key, pattern)?;
            let before = out.len();
            for (b, body) in model.bodies.iter().enumerate() {
                if re.is_match(&body.name) && !out.contains(&b) {
                    out.push(b);
                }
            }
            if out.len() == before {
                let names: Vec<&str> = model.bodies.iter().map(|b| b.name.as_str()).collect();
                return Err(self.key_error(
                    key,
                    format!(
                        "'{pattern}' matches no body of the robot (bodies: {})",
                        names.join(", ")
                    ),
                ));
            }
        }
        Ok(out)
    }

    /// The highest joint damping (N·m·s/rad) and friction loss (N·m) the
    /// file gives (`Actuator::damping`, `frictionloss`), if it gives any.
    pub fn passive_levels(&self) -> [Option<f64>; 2] {
        let highest = |x: fn(&Actuator) -> Option<f64>| {
            self.actuators.values().filter_map(x).reduce(f64::max)
        };
        [highest(|a| a.damping), highest(|a| a.frictionloss)]
    }

    /// Every joint at the same gains, the way SPEC's presets set them.
    pub fn set_uniform_gains(&mut self, kp: f64, kd: f64) {
        for a in self.actuators.values_mut() {
            a.kp = kp;
            a.kd = kd;
        }
    }

    /// The same robot: name and URDF (by hash when both are known).
    pub fn same_robot(&self, other: &RobotConfig) -> bool {
        self.name == other.name
            && (self.urdf_sha256.is_empty()
                || other.urdf_sha256.is_empty()
                || self.urdf_sha256 == other.urdf_sha256)
    }
}

/// Where installed packages put robot descriptions: `GAIT_PACKAGE_PATH` and
/// `ROS_PACKAGE_PATH`, then PyPI's `example-robot-data` (a cmeel prefix in
/// Python's site-packages), conda's and robotpkg's share folders.
pub fn installed_package_paths() -> Vec<PathBuf> {
    let mut paths = Vec::new();
    for var in ["GAIT_PACKAGE_PATH", "ROS_PACKAGE_PATH"] {
        if let Some(v) = std::env::var_os(var) {
            paths.extend(std::env::split_paths(&v));
        }
    }
    let mut prefixes: Vec<PathBuf> = python_site_packages()
        .into_iter()
        .map(|p| p.join("cmeel.prefix"))
        .collect();
    if let Some(conda) = std::env::var_os("CONDA_PREFIX") {
        prefixes.push(PathBuf::from(conda));
    }
    prefixes.push(PathBuf::from("/opt/openrobots"));
    for prefix in prefixes {
        let share = prefix.join("share");
        if share.join("example-robot-data").is_dir() && !paths.contains(&share) {
            paths.push(share);
        }
    }
    paths
}

/// Python's module folders, asked of `python3` once per process (none when
/// there is no Python).
fn python_site_packages() -> Vec<PathBuf> {
    static PATHS: std::sync::OnceLock<Vec<PathBuf>> = std::sync::OnceLock::new();
    PATHS
        .get_or_init(|| {
            std::process::Command::new("python3")
                .args([
                    "-c",
                    "import sys; print('\\n'.join(p for p in sys.path if p))",
                ])
                .stderr(std::process::Stdio::null())
                .output()
                .ok()
                .filter(|o| o.status.success())
                .map(|o| {
                    String::from_utf8_lossy(&o.stdout)
                        .lines()
                        .map(PathBuf::from)
                        .filter(|p| p.is_dir())
                        .collect()
                })
                .unwrap_or_default()
        })
        .clone()
}

/// Lower-case hex SHA-256.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn short(hash: &str) -> &str {
    &hash[..hash.len().min(12)]
}
