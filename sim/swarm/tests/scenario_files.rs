//! Scenario files: overrides on a built-in, and errors that name the field and the allowed range.

use std::io::Write;

fn file(text: &str) -> tempfile::NamedTempFile {
    let mut f = tempfile::Builder::new().suffix(".toml").tempfile().unwrap();
    f.write_all(text.as_bytes()).unwrap();
    f
}

fn err(text: &str) -> String {
    let f = file(text);
    match swarm::load(f.path().to_str().unwrap(), None) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn overrides_apply_on_top_of_the_base() {
    let f =
        file("base = \"fission_fusion\"\nseed = 9\n[world]\nn_uavs = 30\n[fission]\nn_sub = 6\n");
    let s = swarm::load(f.path().to_str().unwrap(), None).unwrap();
    assert_eq!(s.name(), "fission_fusion");
    assert_eq!(
        (
            s.config().seed,
            s.config().world.n_uavs,
            s.config().fission.n_sub
        ),
        (9, 30, 6)
    );
    // Untouched fields keep the scenario's values.
    assert_eq!(s.config().fission.d_join, 4.0);
    // --seed wins over the file.
    assert_eq!(
        swarm::load(f.path().to_str().unwrap(), Some(2))
            .unwrap()
            .config()
            .seed,
        2
    );
}

#[test]
fn unknown_field_is_named() {
    let e = err("base = \"fission_fusion\"\n[swarm]\nkk = 3\n");
    assert!(e.contains("kk") && e.contains(".toml"), "{e}");
}

#[test]
fn out_of_range_names_field_and_range() {
    let e = err("base = \"fission_fusion\"\n[swarm]\ninertia = 1.5\n");
    assert!(
        e.contains("swarm.inertia") && e.contains("0 <= inertia < 1"),
        "{e}"
    );
    let e = err("base = \"fission_fusion\"\n[time]\ndt_autopilot = 0.3\n");
    assert!(
        e.contains("time.dt_autopilot") && e.contains("divisor"),
        "{e}"
    );
    let e = err("base = \"fission_fusion\"\n[fission]\nn_sub = 25\n");
    assert!(e.contains("fission.n_sub"), "{e}");
    // The threat picture's settings: M of N, the negative control's knobs, the neighbours' memory.
    let e = err("base = \"fission_fusion\"\n[perception.tracker]\nconfirm_m = 4\nconfirm_n = 3\n");
    assert!(
        e.contains("perception.tracker.confirm_m") && e.contains("M of N"),
        "{e}"
    );
    let e = err("base = \"fission_fusion\"\n[perception.detection.degrade]\nmiss_rate = 1.5\n");
    assert!(
        e.contains("perception.detection.degrade.miss_rate") && e.contains("0..=1"),
        "{e}"
    );
    let e = err("base = \"fission_fusion\"\n[swarm]\nneighbour_memory_s = -1\n");
    assert!(e.contains("swarm.neighbour_memory_s"), "{e}");
    let e = err("base = \"fission_fusion\"\n[disturbance]\nneutralise_after_s = 0\n");
    assert!(
        e.contains("disturbance.neutralise_after_s") && e.contains("> 0"),
        "{e}"
    );
}

#[test]
fn wrong_type_and_unknown_base() {
    let e = err("base = \"fission_fusion\"\n[world]\nn_uavs = \"many\"\n");
    assert!(e.contains("n_uavs"), "{e}");
    let e = err("base = \"nope\"\n");
    assert!(e.contains("nope") && e.contains("fission_fusion"), "{e}");
    let e = swarm::load("no_such_scenario", None)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("sea_reconnaissance"), "{e}");
}

#[test]
fn resolved_config_round_trips_through_toml() {
    let s = swarm::load("sea_reconnaissance", None).unwrap();
    let text = toml::to_string(s.config()).unwrap();
    let back: swarm::SimConfig = toml::from_str(&text).unwrap();
    assert_eq!(&back, s.config());
}
