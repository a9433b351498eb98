//! `generated/` is what the generator renders from `generated/models/*.ocp`,
//! byte for byte. Run `cargo run --release -- codegen` after changing a
//! declaration or a template.

use std::path::PathBuf;

#[test]
fn generated_crate_matches_the_generator() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../generated");
    let files = dnmpc_dsl::render_tree(&dir).expect("the declarations render");
    let mut drifted = Vec::new();
    for (rel, text) in &files {
        let committed = std::fs::read_to_string(dir.join(rel)).unwrap_or_default();
        if &committed != text {
            drifted.push(rel.display().to_string());
        }
    }
    assert!(
        drifted.is_empty(),
        "generated/ differs from the generator in {drifted:?}: run `cargo run --release -- codegen`"
    );
    // One module per declaration (eight models, each with its RK4 variant, and
    // CNMPC-R with keep-out rows), plus lib.rs.
    assert_eq!(files.len(), 18);
}

/// Each `<model>_rk4.ocp` is `<model>.ocp` with the name suffixed `Rk4`,
/// `discretization: rk4(ts)` and a doc paragraph more: the two variants
/// cannot drift apart. `cnmpc_r_obstacles.ocp` (Euler only) is
/// `cnmpc_r.ocp` with parameters and constraint rows added.
#[test]
fn rk4_declarations_are_the_euler_ones_with_rk4() {
    let models = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../generated/models");
    let mut bases: Vec<_> = std::fs::read_dir(&models)
        .expect("generated/models")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ocp"))
        .filter(|p| !p.file_stem().unwrap().to_string_lossy().ends_with("_rk4"))
        .filter(|p| p.file_stem().unwrap() != "cnmpc_r_obstacles")
        .collect();
    bases.sort();
    assert_eq!(bases.len(), 8, "{bases:?}");
    // every line of cnmpc_r.ocp's body is in cnmpc_r_obstacles.ocp, in order
    let plain = std::fs::read_to_string(models.join("cnmpc_r.ocp")).unwrap();
    let obstacles = std::fs::read_to_string(models.join("cnmpc_r_obstacles.ocp")).unwrap();
    let mut rest = obstacles.lines().skip_while(|l| l.starts_with("///"));
    for line in plain.lines().skip_while(|l| l.starts_with("///")) {
        let want = line.replace("name: CnmpcR,", "name: CnmpcRObstacles,");
        assert!(
            rest.any(|l| l == want),
            "cnmpc_r_obstacles.ocp lacks cnmpc_r.ocp's line `{line}`"
        );
    }
    for base in bases {
        let stem = base.file_stem().unwrap().to_string_lossy().into_owned();
        let euler = std::fs::read_to_string(&base).unwrap();
        let rk4 = std::fs::read_to_string(models.join(format!("{stem}_rk4.ocp")))
            .unwrap_or_else(|e| panic!("{stem}_rk4.ocp: {e}"));
        // the declaration without its doc lines
        let body = |s: &str| -> Vec<String> {
            s.lines()
                .skip_while(|l| l.starts_with("///"))
                .map(str::to_owned)
                .collect()
        };
        let name = euler
            .lines()
            .find_map(|l| l.strip_prefix("name: "))
            .expect("a name")
            .trim_end_matches(',');
        let want: Vec<String> = body(&euler)
            .into_iter()
            .map(|l| {
                if l == format!("name: {name},") {
                    format!("name: {name}Rk4,")
                } else if l == "discretization: euler(ts)," {
                    "discretization: rk4(ts),".to_owned()
                } else {
                    l
                }
            })
            .collect();
        assert_eq!(
            body(&rk4),
            want,
            "{stem}_rk4.ocp is not {stem}.ocp under RK4"
        );
        assert!(
            want.iter().any(|l| l == "discretization: rk4(ts),"),
            "{stem}.ocp: no `discretization: euler(ts),` line"
        );
        // the Euler doc comment is kept, the RK4 paragraph added
        let doc = |s: &str| -> Vec<String> {
            s.lines()
                .take_while(|l| l.starts_with("///"))
                .map(str::to_owned)
                .collect()
        };
        let (de, dr) = (doc(&euler), doc(&rk4));
        assert_eq!(dr[..de.len()], de[..], "{stem}_rk4.ocp: doc comment");
        assert!(
            dr[de.len()..].join(" ").contains("RK4"),
            "{stem}_rk4.ocp: no doc paragraph on RK4"
        );
    }
}
