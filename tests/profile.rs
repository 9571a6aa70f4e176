//! Profiled treads (issue #28): the synthetic renderer's profiled prism, the profile stage
//! against the analytic profile, thin wings, both skive directions, the square cut as today's
//! slab, and the recipe's `[profile]` with its bad input.

use treadgauge::config::load_recipe;
use treadgauge::eval::accuracy::{Sensor, release_config};
use treadgauge::eval::profile_accuracy::{TreadScene, nominal_of, scene_options};
use treadgauge::measure::Measurer;
use treadgauge::measure::profile::{ProfileMeasurement, ProfileParams, measure_profile};
use treadgauge::synth::profiled::{TreadProfile, TreadTruth};
use treadgauge::synth::{FrameRenderer, SynthOptions};
use treadgauge::verdict::{Recipe, judge_profile};

fn scene(profile: TreadProfile, yaw_deg: f64) -> TreadScene {
    TreadScene {
        seed: 7,
        length_mm: 380.0,
        yaw_deg,
        along_mm: 10.0,
        across_mm: -12.0,
        profile,
    }
}

/// Renders the scene's first frame with `sensor` and measures its profile.
fn measure(sensor: Sensor, scene: &TreadScene) -> (Result<ProfileMeasurement, String>, TreadTruth) {
    let options = scene_options(sensor, scene);
    let (layout, debris) = options.layout().expect("layout");
    let renderer = FrameRenderer::new(&options);
    let (_, _, depth) = renderer.render(&layout, &debris, 0).expect("render");
    let mut measurer = Measurer::new(&options.intrinsics(), release_config()).expect("measurer");
    let m = measurer.measure(&depth);
    let input = measurer.profile_input(&depth, &m).expect("a belt");
    let measured = measure_profile(
        &input,
        &nominal_of(&scene.profile),
        &ProfileParams::default(),
    )
    .map_err(|e| e.name().to_owned());
    (measured, scene.profile.truth(scene.length_mm))
}

#[test]
fn the_profile_fits_the_analytic_profile_on_the_ideal_sensor() {
    let s = scene(TreadProfile::passenger(), 2.5);
    let (measured, truth) = measure(Sensor::Ideal, &s);
    let m = measured.expect("measured");
    assert!(
        (m.base_width_mm - truth.base_width_mm).abs() < 0.5,
        "base {} vs {}",
        m.base_width_mm,
        truth.base_width_mm
    );
    assert!((m.cap_width_mm - truth.cap_width_mm).abs() < 1.0);
    for (got, want) in m.stations.iter().zip(&truth.stations) {
        assert!(
            (got.thickness_mm - want.thickness_mm).abs() < 0.15,
            "station {}: {} vs {}",
            want.offset_mm,
            got.thickness_mm,
            want.thickness_mm
        );
    }
    assert!((m.area_mm2 / truth.area_mm2 - 1.0).abs() < 0.01);
    assert!(m.rms_to_nominal_mm.expect("rms") < 0.3);
    // Running forward, the leading end is the ramp the camera sees; the trailing end
    // overhangs and its angle is inferred.
    assert!(m.ends[0].ramp && m.ends[0].angle_measured && !m.ends[1].angle_measured);
    assert!((m.ends[0].angle_deg - 25.0).abs() < 1.5, "{:?}", m.ends);
    assert!((m.max_thickness_mm - truth.max_thickness_mm).abs() < 0.2);
    // A recipe whose stations are the truth's passes them; one off by 1 mm fails.
    let recipe: Recipe = toml::from_str(PASSENGER_RECIPE).expect("recipe");
    let spec = recipe.profile.as_ref().expect("profile");
    let stations: Vec<_> = m
        .stations
        .iter()
        .map(|s| (Some(s.thickness_mm), s.deviation_mm))
        .collect();
    let verdict = judge_profile(spec, &stations, m.skive_deg().map(Some));
    assert!(verdict.stations.iter().all(|s| s.pass), "{verdict:?}");
    let off: Vec<_> = stations
        .iter()
        .map(|(t, d)| (*t, d.map(|d| d + 1.0)))
        .collect();
    assert!(!judge_profile(spec, &off, m.skive_deg().map(Some)).pass);
    assert!(
        !judge_profile(spec, &stations, [None, None]).pass,
        "invalid never passes"
    );
}

#[test]
fn wings_at_two_millimetres_are_part_of_the_base() {
    let thin = TreadProfile::symmetric(220.0, 140.0, [15.0, 2.0, 2.0], 15.0, 0.0, [25.0, 25.0]);
    for sensor in [Sensor::Ideal, Sensor::Rules] {
        let (measured, truth) = measure(sensor, &scene(thin.clone(), -2.0));
        let m = measured.expect("measured");
        assert!(
            (m.base_width_mm - truth.base_width_mm).abs() < 1.0,
            "{}: base {} vs {}",
            sensor.name(),
            m.base_width_mm,
            truth.base_width_mm
        );
        let wing = &m.stations[0];
        assert!(
            (wing.thickness_mm - 2.0).abs() < 0.3,
            "{}: wing {}",
            sensor.name(),
            wing.thickness_mm
        );
    }
}

#[test]
fn both_skive_directions_are_measured() {
    let profile = TreadProfile {
        skive_deg: [30.0, 30.0],
        ..TreadProfile::passenger()
    };
    // Turned round, the ramp trails and the overhang leads.
    for (yaw, ramp_end) in [(1.5, 0usize), (181.5, 1usize)] {
        let s = scene(profile.clone(), yaw);
        let (measured, truth) = measure(Sensor::Ideal, &s);
        let m = measured.expect("measured");
        let ramp = &m.ends[ramp_end];
        let other = &m.ends[1 - ramp_end];
        assert!(ramp.ramp && ramp.angle_measured, "yaw {yaw}: {:?}", m.ends);
        assert!(!other.ramp && !other.angle_measured);
        assert!(
            (ramp.angle_deg - 30.0).abs() < 1.5,
            "yaw {yaw}: {:?}",
            m.ends
        );
        assert!(
            (m.length_base_mm - truth.length_base_mm).abs() < 6.0,
            "yaw {yaw}: length {} vs {}",
            m.length_base_mm,
            truth.length_base_mm
        );
    }
}

#[test]
fn a_square_cut_rectangle_renders_and_measures_as_todays_slab() {
    let slab = SynthOptions {
        length_mm: 200.0,
        width_mm: 150.0,
        thickness_mm: 26.0,
        yaw_deg: 7.0,
        seed: 3,
        // Exact depth: the rules sensor's noise draws follow the pixels' edge tests, so one
        // corner ray's last bit would reshuffle every later pixel's noise.
        ideal: true,
        ..SynthOptions::default()
    };
    let profiled = SynthOptions {
        tread: Some(TreadProfile {
            points_mm: vec![[-75.0, 26.0], [75.0, 26.0]],
            crown_mm: 0.0,
            skive_deg: [90.0, 90.0],
            stations_mm: vec![],
        }),
        ..slab.clone()
    };
    let frame = |options: &SynthOptions| {
        let (layout, debris) = options.layout().expect("layout");
        FrameRenderer::new(options)
            .render(&layout, &debris, 0)
            .expect("render")
            .2
    };
    let (a, b) = (frame(&slab), frame(&profiled));
    let differing = a
        .data()
        .iter()
        .zip(b.data())
        .filter(|(x, y)| x != y)
        .count();
    // The box's slab test and the prism's half-spaces round differently on a few rays that
    // graze a corner.
    assert!(differing <= 20, "{differing} pixels differ");
    let mut measurer = Measurer::new(&slab.intrinsics(), release_config()).expect("measurer");
    let (ma, mb) = (measurer.measure(&a), measurer.measure(&b));
    assert!(ma.valid && mb.valid);
    for (x, y) in ma.values_mm().values().zip(mb.values_mm().values()) {
        let (x, y) = (x.expect("measured"), y.expect("measured"));
        assert!((x - y).abs() < 0.01, "{x} vs {y}");
    }
}

const PASSENGER_RECIPE: &str = r#"
id = 28
name = "passenger tread"
[length]
nominal_mm = 380.0
[width]
nominal_mm = 220.0
[thickness]
nominal_mm = 16.8
[profile]
points_mm = [[-110.0, 2.5], [-85.0, 3.5], [-70.0, 16.0], [70.0, 16.0], [85.0, 3.5], [110.0, 2.5]]
crown_mm = 0.8
stations_mm = [-97.0, -77.0, -35.0, 0.0, 35.0, 77.0, 97.0]
tolerance_mm = 0.5
skive_deg = 25.0
skive_tolerance_deg = 3.0
density_g_cm3 = 1.15
"#;

/// Writes `text` as a recipe file and loads it: the one-line error, or the recipe.
fn load(text: &str) -> Result<Recipe, String> {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("recipe.toml");
    std::fs::write(&path, text).expect("write");
    load_recipe(&path).map_err(|e| e.to_string())
}

#[test]
fn the_recipe_profile_reads_as_the_issue_gives_it_and_names_bad_fields() {
    let recipe = load(PASSENGER_RECIPE).expect("the issue's form loads");
    let profile = recipe.profile.expect("profile");
    assert_eq!(profile.stations_mm.len(), 7);
    assert_eq!(profile.density_g_cm3, Some(1.15));
    let with = |from: &str, to: &str| {
        assert!(PASSENGER_RECIPE.contains(from), "{from}");
        PASSENGER_RECIPE.replace(from, to)
    };
    let cases = [
        (
            with("[-97.0, -77.0, -35.0", "[-77.0, -97.0, -35.0"),
            "profile.stations_mm",
            "sorted",
        ),
        (
            with("[-97.0, -77.0", "[-117.0, -77.0"),
            "profile.stations_mm",
            "outside the base",
        ),
        (
            with("[85.0, 3.5]", "[85.0, -3.5]"),
            "profile.points_mm",
            "negative thickness",
        ),
        (
            with("tolerance_mm = 0.5", "tolerance_mm = [0.5, 0.5, 0.3]"),
            "profile.tolerance_mm",
            "3 values for 7 stations",
        ),
        (
            with("[-70.0, 16.0], [70.0", "[70.0, 16.0], [-70.0"),
            "profile.points_mm",
            "increase",
        ),
        (
            with("skive_deg = 25.0", "skive_deg = 125.0"),
            "profile.skive_deg",
            "90",
        ),
        (
            with("density_g_cm3 = 1.15", "density_g_cm3 = -1.0"),
            "profile.density_g_cm3",
            "density",
        ),
        (
            with("crown_mm = 0.8", "crown = 0.8"),
            "crown",
            "unknown field",
        ),
    ];
    for (text, field, words) in cases {
        let err = load(&text).expect_err(field);
        assert!(
            err.contains(field) && err.contains(words) && err.contains("recipe.toml"),
            "{err}"
        );
        assert_eq!(err.lines().count(), 1, "one line: {err}");
    }
    // A list of one tolerance per station is fine; the slab of today has no profile.
    let each = with(
        "tolerance_mm = 0.5",
        "tolerance_mm = [0.5, 0.5, 0.3, 0.3, 0.3, 0.5, 0.5]",
    );
    assert!(load(&each).is_ok());
    let slab =
        load("[length]\nnominal_mm = 1\n[width]\nnominal_mm = 1\n[thickness]\nnominal_mm = 1\n")
            .expect("slab");
    assert!(slab.profile.is_none());
}
