//! The URDF's sanity before anything is built: [`check_urdf`], and the XML's nesting depth.

use super::{RobotError, inertia_matrix, urdf_rs};
use std::path::Path;

/// Element nesting depth of an XML text, counted without recursion (comments, declarations and
/// self-closing elements handled; quoted `>` inside attributes is rare in URDF and only makes the
/// count larger).
pub(super) fn xml_depth(text: &str) -> usize {
    let bytes = text.as_bytes();
    let (mut depth, mut deepest, mut i) = (0usize, 0usize, 0usize);
    while let Some(off) = bytes[i..].iter().position(|&b| b == b'<') {
        let start = i + off;
        let end = bytes[start..]
            .iter()
            .position(|&b| b == b'>')
            .map_or(bytes.len(), |e| start + e);
        let tag = &bytes[start + 1..end.min(bytes.len())];
        match tag.first() {
            Some(b'/') => depth = depth.saturating_sub(1),
            Some(b'?') | Some(b'!') => {}
            Some(_) if tag.last() == Some(&b'/') => deepest = deepest.max(depth + 1),
            Some(_) => {
                depth += 1;
                deepest = deepest.max(depth);
            }
            None => {}
        }
        i = (end + 1).min(bytes.len());
    }
    deepest
}

/// The URDF's sanity before anything is built: unique names, a tree, finite origins and axes,
/// masses that are finite and ≥ 0, and for a massive link a symmetric positive-definite inertia
/// that obeys the triangle inequality. Names the link or joint, the field and the value.
pub(super) fn check_urdf(robot: &urdf_rs::Robot, path: &Path) -> Result<(), RobotError> {
    let mut links = std::collections::BTreeSet::new();
    for l in &robot.links {
        if !links.insert(l.name.as_str()) {
            return Err(structure(path, format!("two links are named `{}`", l.name)));
        }
        check_link(l, path)?;
    }
    let mut joints = std::collections::BTreeSet::new();
    let mut children = std::collections::BTreeSet::new();
    for j in &robot.joints {
        if !joints.insert(j.name.as_str()) {
            return Err(structure(
                path,
                format!("two joints are named `{}`", j.name),
            ));
        }
        for (role, link) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !links.contains(link.as_str()) {
                return Err(structure(
                    path,
                    format!(
                        "joint `{}`: its {role} link `{link}` is not in the URDF",
                        j.name
                    ),
                ));
            }
        }
        if !children.insert(j.child.link.as_str()) {
            return Err(structure(
                path,
                format!(
                    "link `{}` is the child of two joints: the links do not form a tree",
                    j.child.link
                ),
            ));
        }
        check_joint_frame(j, path)?;
    }
    let roots = robot
        .links
        .iter()
        .filter(|l| !children.contains(l.name.as_str()))
        .count();
    if roots != 1 && !robot.links.is_empty() {
        return Err(structure(
            path,
            format!("{roots} links have no parent joint: a URDF tree has exactly one root"),
        ));
    }
    Ok(())
}

/// One link's inertial: a finite mass in [0, 1e6] kg, a finite origin, finite inertia numbers
/// and, if it has mass, a positive-definite inertia that obeys the triangle inequality.
fn check_link(l: &urdf_rs::Link, path: &Path) -> Result<(), RobotError> {
    let m = l.inertial.mass.value;
    if !(m.is_finite() && (0.0..=1e6).contains(&m)) {
        return Err(invalid(
            path,
            "link",
            &l.name,
            "inertial.mass",
            m,
            "finite, in [0, 1e6] kg",
        ));
    }
    for v in l
        .inertial
        .origin
        .xyz
        .0
        .iter()
        .chain(&l.inertial.origin.rpy.0)
    {
        if !(v.is_finite() && v.abs() <= 1e3) {
            return Err(invalid(
                path,
                "link",
                &l.name,
                "inertial.origin",
                *v,
                "finite, within 1 km",
            ));
        }
    }
    let i = &l.inertial.inertia;
    for v in [i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz] {
        if !(v.is_finite() && v.abs() <= 1e6) {
            return Err(invalid(
                path,
                "link",
                &l.name,
                "inertial.inertia",
                v,
                "finite, within 1e6 kg·m²",
            ));
        }
    }
    if m > 0.0 {
        check_principal_moments(l, path)?;
    }
    Ok(())
}

/// A massive link's inertia: positive definite, each principal moment at most the sum of the
/// other two.
fn check_principal_moments(l: &urdf_rs::Link, path: &Path) -> Result<(), RobotError> {
    let i = &l.inertial.inertia;
    let e = inertia_matrix(i).symmetric_eigenvalues();
    let (lo, sum) = (e.min(), e.sum());
    if !(lo > 0.0) {
        return Err(invalid(
            path,
            "link",
            &l.name,
            "inertial.inertia (smallest principal moment)",
            lo,
            "> 0: a massive link's inertia is positive definite",
        ));
    }
    // Each principal moment is at most the sum of the other two (a real body).
    if let Some(&big) = e.iter().find(|&&p| p > (sum - p) * (1.0 + 1e-9)) {
        return Err(invalid(
            path,
            "link",
            &l.name,
            "inertial.inertia (a principal moment)",
            big,
            "at most the sum of the other two (the triangle inequality of a real body)",
        ));
    }
    Ok(())
}

/// One joint's origin (finite, within 1 km) and axis (finite).
fn check_joint_frame(j: &urdf_rs::Joint, path: &Path) -> Result<(), RobotError> {
    for v in j.origin.xyz.0.iter().chain(&j.origin.rpy.0) {
        if !(v.is_finite() && v.abs() <= 1e3) {
            return Err(invalid(
                path,
                "joint",
                &j.name,
                "origin",
                *v,
                "finite, within 1 km",
            ));
        }
    }
    for v in &j.axis.xyz.0 {
        if !v.is_finite() {
            return Err(invalid(path, "joint", &j.name, "axis", *v, "finite"));
        }
    }
    Ok(())
}

/// A [`RobotError::Invalid`] about `path`.
fn invalid(
    path: &Path,
    element: &'static str,
    name: &str,
    field: &'static str,
    value: f64,
    requirement: &'static str,
) -> RobotError {
    RobotError::Invalid {
        path: path.to_owned(),
        element,
        name: name.to_owned(),
        field,
        value,
        requirement,
    }
}

/// A [`RobotError::Structure`] about `path`.
fn structure(path: &Path, message: String) -> RobotError {
    RobotError::Structure {
        path: path.to_owned(),
        message,
    }
}
