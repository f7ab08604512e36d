//! docs/fmu.md carries the variable tables `fmu-describe --markdown` prints, unchanged.

#[test]
fn docs_fmu_md_has_the_generated_variable_tables() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/fmu.md");
    let doc = std::fs::read_to_string(path).expect("docs/fmu.md");
    for m in brakeblend_fmu::model::all() {
        let table = brakeblend_fmu::xml::markdown_table(m);
        assert!(
            doc.contains(&table),
            "docs/fmu.md lacks the current table of {}: paste `cargo run --release -p brakeblend-fmu --bin fmu-describe -- --markdown`",
            m.identifier
        );
    }
}
