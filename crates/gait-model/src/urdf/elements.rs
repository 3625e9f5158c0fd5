//! First stage of URDF loading: XML elements into plain link and joint
//! records, with every number checked and every error located.

use std::collections::HashMap;

use glam::DVec3;
use roxmltree::{Document, Node};

use super::paths::Resolver;
use crate::error::{UrdfError, UrdfErrorKind as K};
use crate::model::{
    JointDynamics, JointKind, JointLimits, Material, MeshRef, Shape, VisualGeometry,
};
use crate::spatial::{inertia_tensor, is_positive_semidefinite, Inertia, Pose};

pub(crate) type Result<T> = std::result::Result<T, UrdfError>;

pub(crate) struct RawRobot {
    pub name: String,
    pub links: Vec<RawLink>,
    pub joints: Vec<RawJoint>,
}

pub(crate) struct RawLink {
    pub name: String,
    pub line: u32,
    pub inertia: Option<Inertia>,
    /// `None` shapes are mesh collision elements, which gait skips.
    pub collisions: Vec<(Pose, Option<Shape>)>,
    pub visuals: Vec<RawVisual>,
}

pub(crate) struct RawVisual {
    pub origin: Pose,
    pub geometry: VisualGeometry,
    pub material: Option<Material>,
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum RawJointKind {
    Fixed,
    Moving(JointKind),
}

pub(crate) struct RawJoint {
    pub name: String,
    pub line: u32,
    pub kind: RawJointKind,
    pub origin: Pose,
    pub parent: String,
    pub child: String,
    pub axis: DVec3,
    pub limits: JointLimits,
    pub dynamics: JointDynamics,
}

/// Reads the elements of a parsed document.
pub(crate) struct Reader<'a, 'input> {
    doc: &'a Document<'input>,
    resolver: &'a Resolver,
}

impl<'a, 'input> Reader<'a, 'input> {
    pub fn new(doc: &'a Document<'input>, resolver: &'a Resolver) -> Self {
        Self { doc, resolver }
    }

    pub fn line(&self, node: Node) -> u32 {
        self.doc.text_pos_at(node.range().start).row
    }

    fn err(&self, node: Node, kind: K) -> UrdfError {
        UrdfError::new(kind, Some(self.line(node)))
    }

    pub fn robot(&self) -> Result<RawRobot> {
        let root = self.doc.root_element();
        if root.tag_name().name() != "robot" {
            return Err(self.err(root, K::NotARobot(root.tag_name().name().to_string())));
        }
        let name = root.attribute("name").unwrap_or("robot").to_string();
        // Named materials may be declared at the top level and used anywhere.
        let mut materials = HashMap::new();
        for node in children(root, "material") {
            let m = self.material(node, &HashMap::new())?;
            if let Some(n) = &m.name {
                materials.insert(n.clone(), m);
            }
        }
        let mut links = Vec::new();
        let mut joints = Vec::new();
        for node in root.children().filter(Node::is_element) {
            match node.tag_name().name() {
                "link" => links.push(self.link(node, &materials)?),
                "joint" => joints.push(self.joint(node)?),
                _ => {} // materials (read above), transmissions, gazebo tags...
            }
        }
        Ok(RawRobot {
            name,
            links,
            joints,
        })
    }

    fn required_attr(
        &self,
        node: Node<'a, 'input>,
        attr: &'static str,
        element: &str,
    ) -> Result<&'a str> {
        node.attribute(attr).ok_or_else(|| {
            self.err(
                node,
                K::MissingAttribute {
                    element: element.to_string(),
                    attribute: attr,
                },
            )
        })
    }

    fn number(&self, node: Node, attr: &'static str, text: &str, element: &str) -> Result<f64> {
        match text.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.err(
                node,
                K::BadNumber {
                    element: element.to_string(),
                    attribute: attr,
                    value: text.to_string(),
                    expected: "a finite number",
                },
            )),
        }
    }

    fn f64_attr(&self, node: Node, attr: &'static str, element: &str) -> Result<Option<f64>> {
        node.attribute(attr)
            .map(|t| self.number(node, attr, t, element))
            .transpose()
    }

    fn required_f64(
        &self,
        node: Node<'a, 'input>,
        attr: &'static str,
        element: &str,
    ) -> Result<f64> {
        let text = self.required_attr(node, attr, element)?;
        self.number(node, attr, text, element)
    }

    fn numbers<const N: usize>(
        &self,
        node: Node,
        attr: &'static str,
        text: &str,
        element: &str,
    ) -> Result<[f64; N]> {
        let bad = || {
            self.err(
                node,
                K::BadNumber {
                    element: element.to_string(),
                    attribute: attr,
                    value: text.to_string(),
                    expected: match N {
                        3 => "three finite numbers",
                        4 => "four finite numbers",
                        _ => "a list of finite numbers",
                    },
                },
            )
        };
        let mut out = [0.0; N];
        let mut parts = text.split_whitespace();
        for slot in out.iter_mut() {
            let v: f64 = parts.next().ok_or_else(bad)?.parse().map_err(|_| bad())?;
            if !v.is_finite() {
                return Err(bad());
            }
            *slot = v;
        }
        if parts.next().is_some() {
            return Err(bad());
        }
        Ok(out)
    }

    fn vec3_attr(&self, node: Node, attr: &'static str, element: &str) -> Result<Option<DVec3>> {
        node.attribute(attr)
            .map(|t| {
                self.numbers::<3>(node, attr, t, element)
                    .map(DVec3::from_array)
            })
            .transpose()
    }

    /// An optional `<origin>` child; identity when absent.
    fn origin(&self, parent: Node, element: &str) -> Result<Pose> {
        let Some(node) = child(parent, "origin") else {
            return Ok(Pose::IDENTITY);
        };
        let element = format!("{element} <origin>");
        let xyz = self
            .vec3_attr(node, "xyz", &element)?
            .unwrap_or(DVec3::ZERO);
        let rpy = self
            .vec3_attr(node, "rpy", &element)?
            .unwrap_or(DVec3::ZERO);
        Ok(Pose::from_xyz_rpy(xyz, rpy))
    }

    fn positive(&self, node: Node, what: &'static str, value: f64, element: &str) -> Result<f64> {
        if value > 0.0 {
            Ok(value)
        } else {
            Err(self.err(
                node,
                K::OutOfRange {
                    element: element.to_string(),
                    what,
                    requirement: "positive",
                    value,
                },
            ))
        }
    }

    fn link(
        &self,
        node: Node<'a, 'input>,
        materials: &HashMap<String, Material>,
    ) -> Result<RawLink> {
        let name = self.required_attr(node, "name", "link")?.to_string();
        let element = format!("link '{name}'");
        let inertia = child(node, "inertial")
            .map(|n| self.inertial(n, &name))
            .transpose()?;
        let mut collisions = Vec::new();
        for c in children(node, "collision") {
            let el = format!("{element} <collision>");
            let origin = self.origin(c, &el)?;
            let shape = match self.geometry(c, &el)? {
                VisualGeometry::Shape(s) => Some(s),
                VisualGeometry::Mesh(_) => None,
            };
            collisions.push((origin, shape));
        }
        let mut visuals = Vec::new();
        for v in children(node, "visual") {
            let el = format!("{element} <visual>");
            let origin = self.origin(v, &el)?;
            let geometry = self.geometry(v, &el)?;
            let material = child(v, "material")
                .map(|m| self.material(m, materials))
                .transpose()?;
            visuals.push(RawVisual {
                origin,
                geometry,
                material,
            });
        }
        Ok(RawLink {
            name,
            line: self.line(node),
            inertia,
            collisions,
            visuals,
        })
    }

    fn inertial(&self, node: Node<'a, 'input>, link: &str) -> Result<Inertia> {
        let element = format!("link '{link}' <inertial>");
        let origin = self.origin(node, &element)?;
        let mass_node = child(node, "mass").ok_or_else(|| {
            self.err(
                node,
                K::MissingChild {
                    element: element.clone(),
                    child: "mass",
                },
            )
        })?;
        let mass = self.required_f64(mass_node, "value", &format!("{element} <mass>"))?;
        if mass < 0.0 {
            return Err(self.err(
                mass_node,
                K::NegativeMass {
                    link: link.to_string(),
                    mass,
                },
            ));
        }
        let inertia_com = match child(node, "inertia") {
            None => glam::DMat3::ZERO,
            Some(i) => {
                let el = format!("{element} <inertia>");
                let get = |a| self.f64_attr(i, a, &el).map(|v| v.unwrap_or(0.0));
                let (ixx, ixy, ixz) = (get("ixx")?, get("ixy")?, get("ixz")?);
                let (iyy, iyz, izz) = (get("iyy")?, get("iyz")?, get("izz")?);
                let tensor = inertia_tensor(ixx, ixy, ixz, iyy, iyz, izz);
                if !is_positive_semidefinite(&tensor) {
                    return Err(self.err(
                        i,
                        K::InertiaNotPositiveSemiDefinite {
                            link: link.to_string(),
                            ixx,
                            iyy,
                            izz,
                            ixy,
                            ixz,
                            iyz,
                        },
                    ));
                }
                tensor
            }
        };
        // The tensor is given in the inertial frame; bring it to the link frame.
        Ok(Inertia {
            mass,
            com: DVec3::ZERO,
            inertia_com,
        }
        .transformed(&origin))
    }

    fn geometry(&self, parent: Node<'a, 'input>, element: &str) -> Result<VisualGeometry> {
        let geom = child(parent, "geometry").ok_or_else(|| {
            self.err(
                parent,
                K::MissingChild {
                    element: element.to_string(),
                    child: "geometry",
                },
            )
        })?;
        let mut shapes = geom.children().filter(Node::is_element);
        let (Some(shape), None) = (shapes.next(), shapes.next()) else {
            return Err(self.err(
                geom,
                K::BadGeometry {
                    element: element.to_string(),
                },
            ));
        };
        let el = format!("{element} <{}>", shape.tag_name().name());
        let el = el.as_str();
        let dim = |attr: &'static str| -> Result<f64> {
            let v = self.required_f64(shape, attr, el)?;
            self.positive(shape, attr, v, el)
        };
        Ok(match shape.tag_name().name() {
            "box" => {
                let text = self.required_attr(shape, "size", el)?;
                let size = DVec3::from_array(self.numbers::<3>(shape, "size", text, el)?);
                for s in size.to_array() {
                    self.positive(shape, "size", s, el)?;
                }
                VisualGeometry::Shape(Shape::Box { size })
            }
            "cylinder" => VisualGeometry::Shape(Shape::Cylinder {
                radius: dim("radius")?,
                length: dim("length")?,
            }),
            "capsule" => VisualGeometry::Shape(Shape::Capsule {
                radius: dim("radius")?,
                length: dim("length")?,
            }),
            "sphere" => VisualGeometry::Shape(Shape::Sphere {
                radius: dim("radius")?,
            }),
            "mesh" => {
                let uri = self.required_attr(shape, "filename", el)?;
                let scale = self.vec3_attr(shape, "scale", el)?.unwrap_or(DVec3::ONE);
                VisualGeometry::Mesh(MeshRef {
                    file: self.resolver.resolve(uri),
                    scale,
                })
            }
            _ => {
                return Err(self.err(
                    geom,
                    K::BadGeometry {
                        element: element.to_string(),
                    },
                ))
            }
        })
    }

    fn material(
        &self,
        node: Node<'a, 'input>,
        named: &HashMap<String, Material>,
    ) -> Result<Material> {
        let name = node.attribute("name").filter(|n| !n.is_empty());
        let element = format!("material '{}'", name.unwrap_or(""));
        let rgba = match child(node, "color") {
            Some(c) => {
                let text = self.required_attr(c, "rgba", &element)?;
                Some(self.numbers::<4>(c, "rgba", text, &element)?)
            }
            None => None,
        };
        // An empty <texture/> (common in exported files) means no texture.
        let texture = child(node, "texture")
            .and_then(|t| t.attribute("filename"))
            .filter(|f| !f.is_empty())
            .map(|f| self.resolver.resolve(f));
        // A bare reference to a named top-level material takes its colour.
        if rgba.is_none() && texture.is_none() {
            if let Some(m) = name.and_then(|n| named.get(n)) {
                return Ok(m.clone());
            }
        }
        Ok(Material {
            name: name.map(str::to_string),
            rgba,
            texture,
        })
    }

    fn joint(&self, node: Node<'a, 'input>) -> Result<RawJoint> {
        let name = self.required_attr(node, "name", "joint")?.to_string();
        let element = format!("joint '{name}'");
        let type_name = self.required_attr(node, "type", &element)?;
        let kind = match type_name {
            "revolute" => RawJointKind::Moving(JointKind::Revolute),
            "continuous" => RawJointKind::Moving(JointKind::Continuous),
            "prismatic" => RawJointKind::Moving(JointKind::Prismatic),
            "fixed" => RawJointKind::Fixed,
            "floating" | "planar" => {
                return Err(self.err(
                    node,
                    K::UnsupportedJointType {
                        joint: name,
                        kind: type_name.to_string(),
                    },
                ))
            }
            other => {
                return Err(self.err(
                    node,
                    K::UnknownJointType {
                        joint: name,
                        kind: other.to_string(),
                    },
                ))
            }
        };
        let link_of = |role: &'static str| -> Result<String> {
            let n = child(node, role).ok_or_else(|| {
                self.err(
                    node,
                    K::MissingChild {
                        element: element.clone(),
                        child: role,
                    },
                )
            })?;
            Ok(self
                .required_attr(n, "link", &format!("{element} <{role}>"))?
                .to_string())
        };
        let parent = link_of("parent")?;
        let child_link = link_of("child")?;
        let origin = self.origin(node, &element)?;

        let mut axis = DVec3::X; // URDF's default axis
        if let Some(a) = child(node, "axis") {
            axis = self
                .vec3_attr(a, "xyz", &format!("{element} <axis>"))?
                .unwrap_or(DVec3::X);
        }
        if let RawJointKind::Moving(_) = kind {
            let len = axis.length();
            if len == 0.0 {
                return Err(self.err(node, K::ZeroAxis(name)));
            }
            axis /= len;
        }

        let limits = self.limits(node, kind, &element)?;
        let mut dynamics = JointDynamics::default();
        if let Some(d) = child(node, "dynamics") {
            let el = format!("{element} <dynamics>");
            dynamics.damping = self.f64_attr(d, "damping", &el)?.unwrap_or(0.0);
            dynamics.friction = self.f64_attr(d, "friction", &el)?.unwrap_or(0.0);
            for (what, v) in [
                ("damping", dynamics.damping),
                ("friction", dynamics.friction),
            ] {
                if v < 0.0 {
                    return Err(self.err(
                        d,
                        K::OutOfRange {
                            element: el,
                            what,
                            requirement: "zero or positive",
                            value: v,
                        },
                    ));
                }
            }
        }
        Ok(RawJoint {
            name,
            line: self.line(node),
            kind,
            origin,
            parent,
            child: child_link,
            axis,
            limits,
            dynamics,
        })
    }

    fn limits(
        &self,
        node: Node<'a, 'input>,
        kind: RawJointKind,
        element: &str,
    ) -> Result<JointLimits> {
        let mut limits = JointLimits::UNLIMITED;
        let Some(l) = child(node, "limit") else {
            return Ok(limits);
        };
        let el = format!("{element} <limit>");
        if kind != RawJointKind::Moving(JointKind::Continuous) {
            // URDF: lower and upper default to zero when <limit> is given.
            limits.lower = self.f64_attr(l, "lower", &el)?.unwrap_or(0.0);
            limits.upper = self.f64_attr(l, "upper", &el)?.unwrap_or(0.0);
            if limits.lower > limits.upper {
                return Err(self.err(
                    l,
                    K::OutOfRange {
                        element: el,
                        what: "upper",
                        requirement: "at least the lower limit",
                        value: limits.upper,
                    },
                ));
            }
        }
        for (what, slot) in [
            ("effort", &mut limits.effort),
            ("velocity", &mut limits.velocity),
        ] {
            if let Some(v) = self.f64_attr(l, what, &el)? {
                if v < 0.0 {
                    return Err(self.err(
                        l,
                        K::OutOfRange {
                            element: el,
                            what,
                            requirement: "zero or positive",
                            value: v,
                        },
                    ));
                }
                *slot = v;
            }
        }
        Ok(limits)
    }
}

fn child<'a, 'input>(node: Node<'a, 'input>, tag: &str) -> Option<Node<'a, 'input>> {
    node.children()
        .find(|c| c.is_element() && c.tag_name().name() == tag)
}

fn children<'a, 'input: 'a>(
    node: Node<'a, 'input>,
    tag: &'a str,
) -> impl Iterator<Item = Node<'a, 'input>> + 'a {
    node.children()
        .filter(move |c| c.is_element() && c.tag_name().name() == tag)
}
