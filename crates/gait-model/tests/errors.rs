//! Bad input gets a clear error that names the element and the line; nothing
//! panics on any input.

mod common;

use gait_model::{parse_str, UrdfError, UrdfErrorKind as K};

const INERTIAL: &str = r#"<inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>"#;

fn link(name: &str) -> String {
    format!(r#"<link name="{name}">{INERTIAL}</link>"#)
}

fn revolute(name: &str, parent: &str, child: &str) -> String {
    format!(
        r#"<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>
           <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#
    )
}

fn robot(body: &str) -> String {
    format!("<robot name=\"r\">\n{body}\n</robot>")
}

fn parse_err(text: &str) -> UrdfError {
    match parse_str(text, None, &Default::default()) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e,
    }
}

#[test]
fn malformed_xml_names_the_line() {
    let e = parse_err("<robot name=\"r\">\n<link name=\"a\">\n</robot>");
    assert!(matches!(e.kind, K::Xml(_)), "{e}");
    assert_eq!(e.line, Some(3), "{e}");
}

#[test]
fn a_joint_with_a_missing_parent_or_child_link() {
    let e = parse_err(&robot(&format!(
        "{}\n{}",
        link("a"),
        revolute("j", "nowhere", "a")
    )));
    assert!(
        matches!(&e.kind, K::MissingLink { joint, role: "parent", link } if joint == "j" && link == "nowhere"),
        "{e}"
    );
    assert_eq!(e.line, Some(3));
    assert!(
        e.to_string().contains("joint 'j'") && e.to_string().contains("'nowhere'"),
        "{e}"
    );
    let e = parse_err(&robot(&format!(
        "{}\n{}",
        link("a"),
        revolute("j", "a", "ghost")
    )));
    assert!(
        matches!(&e.kind, K::MissingLink { role: "child", .. }),
        "{e}"
    );
}

#[test]
fn a_cycle() {
    // r is the root; a and b hang from each other.
    let text = robot(
        &[
            link("r"),
            link("a"),
            link("b"),
            revolute("ab", "a", "b"),
            revolute("ba", "b", "a"),
        ]
        .join("\n"),
    );
    let e = parse_err(&text);
    assert!(
        matches!(&e.kind, K::Cycle(links) if links == &["a", "b"]),
        "{e}"
    );
    // Every link has a parent: no root at all.
    let text = robot(
        &[
            link("a"),
            link("b"),
            revolute("ab", "a", "b"),
            revolute("ba", "b", "a"),
        ]
        .join("\n"),
    );
    assert!(matches!(parse_err(&text).kind, K::Cycle(_)));
}

#[test]
fn two_roots() {
    let text = robot(&[link("a"), link("b"), link("c"), revolute("ab", "a", "b")].join("\n"));
    let e = parse_err(&text);
    assert!(
        matches!(&e.kind, K::SeveralRoots(r) if r == &["a", "c"]),
        "{e}"
    );
    assert_eq!(e.line, Some(4), "points at the second root: {e}");
}

#[test]
fn a_link_with_two_parents() {
    let text = robot(
        &[
            link("a"),
            link("b"),
            link("c"),
            revolute("ac", "a", "c"),
            revolute("bc", "b", "c"),
        ]
        .join("\n"),
    );
    assert!(matches!(parse_err(&text).kind, K::TwoParents { .. }));
}

#[test]
fn a_negative_mass() {
    let text = robot(
        r#"<link name="heavy">
      <inertial><mass value="-2"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>"#,
    );
    let e = parse_err(&text);
    assert!(
        matches!(&e.kind, K::NegativeMass { link, mass } if link == "heavy" && *mass == -2.0),
        "{e}"
    );
    assert_eq!(e.line, Some(3));
}

#[test]
fn an_inertia_that_is_not_positive_definite() {
    // Positive diagonal, but the products make it indefinite.
    let text = robot(
        r#"<link name="odd"><inertial><mass value="1"/>
      <inertia ixx="1" iyy="1" izz="1" ixy="2" ixz="0" iyz="0"/></inertial></link>"#,
    );
    let e = parse_err(&text);
    assert!(
        matches!(&e.kind, K::InertiaNotPositiveSemiDefinite { link, .. } if link == "odd"),
        "{e}"
    );
    assert_eq!(e.line, Some(3));
    // A negative moment.
    let text = robot(
        r#"<link name="neg"><inertial><mass value="1"/>
      <inertia ixx="-1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>"#,
    );
    assert!(matches!(
        parse_err(&text).kind,
        K::InertiaNotPositiveSemiDefinite { .. }
    ));
    // A massless link with a zero tensor (a sensor frame) is fine.
    let text = robot(
        r#"<link name="imu"><inertial><mass value="0"/>
      <inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>"#,
    );
    assert!(parse_str(&text, None, &Default::default()).is_ok());
}

#[test]
fn an_unknown_joint_type() {
    let text = robot(&format!(
        r#"{}{}<joint name="twist" type="helical"><parent link="a"/><child link="b"/></joint>"#,
        link("a"),
        link("b")
    ));
    let e = parse_err(&text);
    assert!(
        matches!(&e.kind, K::UnknownJointType { joint, kind } if joint == "twist" && kind == "helical"),
        "{e}"
    );
    let text = text.replace("helical", "planar");
    assert!(matches!(
        parse_err(&text).kind,
        K::UnsupportedJointType { .. }
    ));
}

#[test]
fn numbers_that_do_not_parse_or_are_not_finite() {
    for (bad, attr) in [
        ("abc", "value"),
        ("nan", "value"),
        ("inf", "value"),
        ("1e999", "value"),
    ] {
        let text = robot(&format!(
            r#"<link name="a"><inertial><mass value="{bad}"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>"#
        ));
        let e = parse_err(&text);
        assert!(
            matches!(&e.kind, K::BadNumber { attribute, value, .. } if *attribute == attr && value == bad),
            "{bad}: {e}"
        );
        assert!(e.to_string().contains("link 'a' <inertial> <mass>"), "{e}");
        assert_eq!(e.line, Some(2));
    }
    // A vector with the wrong count.
    let text = robot(&format!(
        "{}\n{}\n{}",
        link("a"),
        link("b"),
        r#"<joint name="j" type="fixed"><parent link="a"/><child link="b"/><origin xyz="0 1"/></joint>"#
    ));
    let e = parse_err(&text);
    assert!(
        matches!(
            &e.kind,
            K::BadNumber {
                attribute: "xyz",
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("joint 'j' <origin>"), "{e}");
    assert_eq!(e.line, Some(4));
}

#[test]
fn a_missing_file_names_the_file() {
    let e = gait_model::load_file("/no/such/robot.urdf", &Default::default()).unwrap_err();
    assert!(matches!(e.kind, K::Io(_)));
    assert!(
        e.to_string()
            .starts_with("/no/such/robot.urdf: cannot read"),
        "{e}"
    );
}

#[test]
fn errors_in_a_file_name_the_file_and_line() {
    let path = std::env::temp_dir().join(format!("gait-bad-{}.urdf", std::process::id()));
    std::fs::write(
        &path,
        robot(r#"<link name="a"><inertial><mass value="x"/></inertial></link>"#),
    )
    .unwrap();
    let e = gait_model::load_file(&path, &Default::default()).unwrap_err();
    std::fs::remove_file(&path).unwrap();
    assert!(
        e.to_string()
            .starts_with(&format!("{}:2: ", path.display())),
        "{e}"
    );
}

#[test]
fn other_structural_errors() {
    let e = parse_err(&robot(&[link("a"), link("a")].join("\n")));
    assert!(matches!(e.kind, K::DuplicateLink(_)));
    let e = parse_err(&robot(
        &[
            link("a"),
            link("b"),
            link("c"),
            revolute("j", "a", "b"),
            revolute("j", "a", "c"),
        ]
        .join("\n"),
    ));
    assert!(matches!(e.kind, K::DuplicateJoint(_)));
    let e = parse_err(&robot(
        &[
            link("a"),
            link("b"),
            revolute("j", "a", "b").replace("0 0 1", "0 0 0"),
        ]
        .join("\n"),
    ));
    assert!(matches!(e.kind, K::ZeroAxis(_)));
    let e = parse_err(&robot(
        r#"<link name="a"><collision><geometry><box size="1 -1 1"/></geometry></collision></link>"#,
    ));
    assert!(matches!(e.kind, K::OutOfRange { what: "size", .. }), "{e}");
    let e = parse_err(&robot(
        r#"<link name="a"><collision><geometry/></collision></link>"#,
    ));
    assert!(matches!(e.kind, K::BadGeometry { .. }));
    let e = parse_err(&robot(
        &[
            link("a"),
            link("b"),
            revolute("j", "a", "b").replace("lower=\"-1\"", "lower=\"2\""),
        ]
        .join("\n"),
    ));
    assert!(matches!(e.kind, K::OutOfRange { what: "upper", .. }), "{e}");
    let e = parse_err("<sdf/>");
    assert!(matches!(e.kind, K::NotARobot(_)));
    let e = parse_err("<robot name=\"empty\"/>");
    assert!(matches!(e.kind, K::NoLinks));
}

/// Thousands of mutated URDFs: each either loads or gives an error; none
/// panics. Mutations cut, repeat and swap text, and swap numbers and names
/// for troublesome ones.
#[test]
fn mutated_urdfs_give_errors_not_panics() {
    let sources = [
        gait_model::builtin::GO2_URDF.to_string(),
        std::fs::read_to_string(common::data_dir().join("crane.urdf")).unwrap(),
    ];
    let replacements = [
        "",
        "nan",
        "-inf",
        "1e999",
        "-1",
        "0",
        "1e300",
        "-0",
        "abc",
        "1 2",
        "\"",
        "<",
        "&amp;",
        "base",
        "world",
        "FL_calf",
        "rail",
        "fixed",
        "continuous",
        "prismatic",
        "revolute",
        "floating",
        "0 0 0",
    ];
    let mut rng = XorShift(0x9e37_79b9_7f4a_7c15);
    let (mut ok, mut err) = (0, 0);
    for round in 0..4000 {
        let mut text = sources[round % sources.len()].clone();
        for _ in 0..1 + rng.below(3) {
            text = mutate(&text, &mut rng, &replacements);
        }
        let result = std::panic::catch_unwind(|| {
            let model = parse_str(&text, None, &Default::default())?;
            // Exercise the loaded model too.
            let poses =
                model.body_poses(&gait_model::Pose::IDENTITY, &vec![0.3; model.joint_count()]);
            for f in 0..model.frames.len() {
                std::hint::black_box(model.frame_pose(&poses, f));
            }
            Ok::<_, UrdfError>(model.total_mass())
        });
        match result {
            Ok(Ok(_)) => ok += 1,
            Ok(Err(e)) => {
                assert!(!e.to_string().is_empty());
                err += 1
            }
            Err(_) => panic!("panicked on mutation round {round}:\n{text}"),
        }
    }
    eprintln!("mutated URDFs: {ok} loaded, {err} rejected");
    assert!(
        ok > 100 && err > 1000,
        "the mutations should exercise both outcomes ({ok} ok, {err} errors)"
    );
}

struct XorShift(u64);

impl XorShift {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

fn mutate(text: &str, rng: &mut XorShift, replacements: &[&str]) -> String {
    let chars: Vec<char> = text.chars().collect();
    let n = chars.len();
    let at = rng.below(n);
    let len = 1 + rng.below(40).min(n - at);
    let end = (at + len).min(n);
    let s = |a: usize, b: usize| chars[a..b].iter().collect::<String>();
    match rng.below(6) {
        // Delete a span.
        0 => s(0, at) + &s(end, n),
        // Repeat a span.
        1 => s(0, end) + &s(at, end) + &s(end, n),
        // Truncate.
        2 => s(0, at),
        // Replace the attribute value around a random position.
        3 | 4 => {
            let quotes: Vec<usize> = (0..n).filter(|&i| chars[i] == '"').collect();
            if quotes.len() < 2 {
                return text.to_string();
            }
            let q = rng.below(quotes.len() / 2) * 2;
            let (open, close) = (quotes[q], quotes[q + 1]);
            s(0, open + 1) + replacements[rng.below(replacements.len())] + &s(close, n)
        }
        // Swap two lines.
        _ => {
            let mut lines: Vec<&str> = text.lines().collect();
            let (a, b) = (rng.below(lines.len()), rng.below(lines.len()));
            lines.swap(a, b);
            lines.join("\n")
        }
    }
}
