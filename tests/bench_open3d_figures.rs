//! The measure bench's reading of `TREADGAUGE_OPEN3D_US` (benches/measure/open3d.rs): lenient
//! about spelling and units, and loud, naming the variable, about what it cannot read.

#[path = "../benches/measure/open3d.rs"]
mod open3d;

use open3d::{Open3dFigure, case_key, figure_for, parse};

#[test]
fn the_scripts_line_gives_one_figure_per_case() {
    let (figures, problems) = parse("640x480 big=80123,1280x1024 big=293456");
    assert!(problems.is_empty(), "{problems:?}");
    assert_eq!(
        figures,
        vec![
            Open3dFigure {
                case: "640x480 big".into(),
                us: 80123.0
            },
            Open3dFigure {
                case: "1280x1024 big".into(),
                us: 293456.0
            },
        ]
    );
}

#[test]
fn spelling_separators_and_units_are_read_leniently() {
    let (figures, problems) =
        parse(" 640x480-Big = 80 ms ; 1280x1024_big=293000us,, 640x480  speckle=9.5e4µs ,");
    assert!(problems.is_empty(), "{problems:?}");
    assert_eq!(figure_for(&figures, "640x480 big"), Some(80_000.0));
    assert_eq!(figure_for(&figures, "1280x1024 big"), Some(293_000.0));
    assert_eq!(figure_for(&figures, "640x480 speckle"), Some(95_000.0));
    assert_eq!(figure_for(&figures, "640x480 aliquot"), None);
    assert_eq!(case_key("1280x1024-big"), "1280x1024 big");
}

#[test]
fn a_malformed_entry_is_named_with_the_variable_and_the_rest_kept() {
    let (figures, problems) = parse("640x480 big=80000,1280x1024 big,=5,640x480 aliquot=-3,x=fast");
    assert_eq!(figure_for(&figures, "640x480 big"), Some(80_000.0));
    assert_eq!(figures.len(), 1, "{figures:?}");
    assert_eq!(problems.len(), 4, "{problems:?}");
    for (problem, entry) in
        problems
            .iter()
            .zip(["1280x1024 big", "=5", "640x480 aliquot=-3", "x=fast"])
    {
        assert!(
            problem.starts_with("TREADGAUGE_OPEN3D_US: ignoring") && problem.contains(entry),
            "{problem}"
        );
    }
}

#[test]
fn a_case_given_twice_takes_the_last_figure() {
    let (figures, _) = parse("640x480 big=1,640x480 big=2");
    assert_eq!(figure_for(&figures, "640x480 big"), Some(2.0));
}
