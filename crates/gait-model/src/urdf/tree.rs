//! Second stage of URDF loading: links and joints into a kinematic tree.
//!
//! Checks that the links form one tree, numbers the moving joints the way
//! Pinocchio does (depth first from the root, the children of each link taken
//! in byte order of their joint names, through fixed joints as well), and
//! merges every link reached through fixed joints into the body above it.

use std::collections::HashMap;

use super::elements::{RawJointKind, RawLink, RawRobot, Result};
use crate::error::{UrdfError, UrdfErrorKind as K};
use crate::model::{Body, Collision, Frame, Joint, Model, RootJoint, Visual};
use crate::spatial::{Inertia, Pose};

/// What the loader should do with the root link.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RootChoice {
    /// Floating, unless the root link is a massless link named `world`
    /// (the usual way a URDF says "bolted to the ground").
    #[default]
    Auto,
    Floating,
    Fixed,
}

enum Visit {
    /// Visit a link that belongs to `body`, its frame at `pose` in the body frame.
    Link {
        link: usize,
        body: usize,
        pose: Pose,
    },
    /// Start a new body below `parent` through moving joint `joint`.
    Body {
        joint: usize,
        parent: usize,
        placement: Pose,
    },
}

pub(crate) fn build(raw: RawRobot, root_choice: RootChoice) -> Result<(Model, usize)> {
    if raw.links.is_empty() {
        return Err(UrdfError::new(K::NoLinks, None));
    }
    let link_index = index_links(&raw)?;
    let (parent_joint, child_joints) = connect_joints(&raw, &link_index)?;
    let root = find_root(&raw, &parent_joint)?;
    let root_link = &raw.links[root];
    let mut model = Model {
        name: raw.name.clone(),
        root_joint: root_joint(root_link, root_choice),
        bodies: vec![Body {
            name: root_link.name.clone(),
            parent: None,
            joint: None,
            inertia: Inertia::ZERO,
        }],
        frames: Vec::new(),
        collisions: Vec::new(),
        visuals: Vec::new(),
        skipped_mesh_collisions: 0,
        source: None,
    };
    let visited = walk_tree(&raw, &link_index, &child_joints, root, &mut model);
    if let Some(first) = visited.iter().position(|v| !v) {
        // Links that have a parent but cannot be reached from the root hang
        // on a loop of their own.
        let names = (0..raw.links.len())
            .filter(|&l| !visited[l])
            .map(|l| raw.links[l].name.clone())
            .collect();
        return Err(UrdfError::new(K::Cycle(names), Some(raw.links[first].line)));
    }
    Ok((model, root))
}

/// Each link's index by name; a name used twice is an error.
fn index_links(raw: &RawRobot) -> Result<HashMap<&str, usize>> {
    let mut link_index = HashMap::with_capacity(raw.links.len());
    for (i, link) in raw.links.iter().enumerate() {
        if link_index.insert(link.name.as_str(), i).is_some() {
            return Err(UrdfError::new(
                K::DuplicateLink(link.name.clone()),
                Some(link.line),
            ));
        }
    }
    Ok(link_index)
}

/// Each link's parent joint and child joints (sorted by name), checking
/// that joints name existing links, are unique, and give no link two parents.
#[allow(clippy::type_complexity)]
fn connect_joints(
    raw: &RawRobot,
    link_index: &HashMap<&str, usize>,
) -> Result<(Vec<Option<usize>>, Vec<Vec<usize>>)> {
    let mut joint_names = HashMap::with_capacity(raw.joints.len());
    // parent_joint[link] = the joint whose child it is.
    let mut parent_joint: Vec<Option<usize>> = vec![None; raw.links.len()];
    let mut child_joints: Vec<Vec<usize>> = vec![Vec::new(); raw.links.len()];
    for (j, joint) in raw.joints.iter().enumerate() {
        let located = |kind| UrdfError::new(kind, Some(joint.line));
        if joint_names.insert(joint.name.as_str(), j).is_some() {
            return Err(located(K::DuplicateJoint(joint.name.clone())));
        }
        let find = |role: &'static str, name: &str| {
            link_index.get(name).copied().ok_or_else(|| {
                located(K::MissingLink {
                    joint: joint.name.clone(),
                    role,
                    link: name.to_string(),
                })
            })
        };
        let parent = find("parent", &joint.parent)?;
        let child = find("child", &joint.child)?;
        if parent == child {
            return Err(located(K::SelfLoop {
                joint: joint.name.clone(),
                link: joint.child.clone(),
            }));
        }
        if let Some(first) = parent_joint[child] {
            return Err(located(K::TwoParents {
                link: joint.child.clone(),
                first: raw.joints[first].name.clone(),
                second: joint.name.clone(),
            }));
        }
        parent_joint[child] = Some(j);
        child_joints[parent].push(j);
    }
    for list in &mut child_joints {
        list.sort_by(|&a, &b| {
            raw.joints[a]
                .name
                .as_bytes()
                .cmp(raw.joints[b].name.as_bytes())
        });
    }

    Ok((parent_joint, child_joints))
}

/// The one link without a parent joint.
fn find_root(raw: &RawRobot, parent_joint: &[Option<usize>]) -> Result<usize> {
    let roots: Vec<usize> = (0..raw.links.len())
        .filter(|&l| parent_joint[l].is_none())
        .collect();
    match roots.as_slice() {
        [root] => Ok(*root),
        [] => {
            // Every link has a parent: the graph is one or more cycles.
            let names = raw.links.iter().map(|l| l.name.clone()).collect();
            Err(UrdfError::new(K::Cycle(names), Some(raw.links[0].line)))
        }
        several => {
            let names = several.iter().map(|&l| raw.links[l].name.clone()).collect();
            Err(UrdfError::new(
                K::SeveralRoots(names),
                Some(raw.links[several[1]].line),
            ))
        }
    }
}

/// A floating base, or a fixed one (asked for, or a massless root named `world`).
fn root_joint(root_link: &RawLink, choice: RootChoice) -> RootJoint {
    match choice {
        RootChoice::Floating => RootJoint::Floating,
        RootChoice::Fixed => RootJoint::Fixed,
        RootChoice::Auto => {
            let massless = root_link.inertia.is_none_or(|i| i.mass == 0.0);
            if root_link.name == "world" && massless {
                RootJoint::Fixed
            } else {
                RootJoint::Floating
            }
        }
    }
}

/// Depth first from the root: a body for every moving joint, every link's
/// frame, inertia, collisions and visuals merged into the body it is fixed
/// to. Returns which links were reached.
fn walk_tree(
    raw: &RawRobot,
    link_index: &HashMap<&str, usize>,
    child_joints: &[Vec<usize>],
    root: usize,
    model: &mut Model,
) -> Vec<bool> {
    let mut visited = vec![false; raw.links.len()];
    let mut stack = vec![Visit::Link {
        link: root,
        body: 0,
        pose: Pose::IDENTITY,
    }];
    while let Some(visit) = stack.pop() {
        let (link, body, pose) = match visit {
            Visit::Link { link, body, pose } => (link, body, pose),
            Visit::Body {
                joint,
                parent,
                placement,
            } => {
                let j = &raw.joints[joint];
                let RawJointKind::Moving(kind) = j.kind else {
                    unreachable!("only moving joints start bodies")
                };
                let child = link_index[j.child.as_str()];
                model.bodies.push(Body {
                    name: raw.links[child].name.clone(),
                    parent: Some(parent),
                    joint: Some(Joint {
                        name: j.name.clone(),
                        kind,
                        axis: j.axis,
                        placement,
                        limits: j.limits,
                        dynamics: j.dynamics,
                    }),
                    inertia: Inertia::ZERO,
                });
                (child, model.bodies.len() - 1, Pose::IDENTITY)
            }
        };
        visited[link] = true;
        let l = &raw.links[link];
        model.frames.push(Frame {
            name: l.name.clone(),
            body,
            placement: pose,
            merged: model.bodies[body].name != l.name,
        });
        if let Some(inertia) = &l.inertia {
            let b = &mut model.bodies[body];
            b.inertia = b.inertia.combined(&inertia.transformed(&pose));
        }
        for (origin, shape) in &l.collisions {
            match shape {
                Some(shape) => model.collisions.push(Collision {
                    body,
                    link: l.name.clone(),
                    placement: pose.compose(origin),
                    shape: *shape,
                }),
                None => model.skipped_mesh_collisions += 1,
            }
        }
        for v in &l.visuals {
            model.visuals.push(Visual {
                body,
                link: l.name.clone(),
                placement: pose.compose(&v.origin),
                geometry: v.geometry.clone(),
                material: v.material.clone(),
            });
        }
        // Reverse so that the first child (by name) is visited first.
        for &j in child_joints[link].iter().rev() {
            let joint = &raw.joints[j];
            let placement = pose.compose(&joint.origin);
            let child = link_index[joint.child.as_str()];
            stack.push(match joint.kind {
                RawJointKind::Fixed => Visit::Link {
                    link: child,
                    body,
                    pose: placement,
                },
                RawJointKind::Moving(_) => Visit::Body {
                    joint: j,
                    parent: body,
                    placement,
                },
            });
        }
    }

    visited
}
