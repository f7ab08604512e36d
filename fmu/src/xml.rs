//! `modelDescription.xml`, the FMU's `documentation/index.html` and the Markdown variable
//! table of `docs/fmu.md`, each written from a model's variable table.

use crate::model::ModelInfo;
use crate::variables::{Causality, Start, Var, VarType};

/// A unit's SI decomposition: (name, exponents of kg, m, s, A, K, rad, factor, offset).
type UnitDef = (&'static str, i32, i32, i32, i32, i32, i32, f64, f64);

/// The SI decomposition of each unit the tables use.
const UNITS: &[UnitDef] = &[
    ("s", 0, 0, 1, 0, 0, 0, 1.0, 0.0),
    ("m", 0, 1, 0, 0, 0, 0, 1.0, 0.0),
    ("m/s", 0, 1, -1, 0, 0, 0, 1.0, 0.0),
    ("m/s2", 0, 1, -2, 0, 0, 0, 1.0, 0.0),
    ("km/h", 0, 1, -1, 0, 0, 0, 1.0 / 3.6, 0.0),
    ("rad/s", 0, 0, -1, 0, 0, 1, 1.0, 0.0),
    ("N", 1, 1, -2, 0, 0, 0, 1.0, 0.0),
    ("N.m", 1, 2, -2, 0, 0, 0, 1.0, 0.0),
    ("W", 1, 2, -3, 0, 0, 0, 1.0, 0.0),
    ("A", 0, 0, 0, 1, 0, 0, 1.0, 0.0),
    ("V", 1, 2, -3, -1, 0, 0, 1.0, 0.0),
    ("kJ", 1, 2, -2, 0, 0, 0, 1000.0, 0.0),
    ("degC", 0, 0, 0, 0, 1, 0, 1.0, 273.15),
    ("1/(N.m)", -1, -2, 2, 0, 0, 0, 1.0, 0.0),
    ("1/W", -1, -2, 3, 0, 0, 0, 1.0, 0.0),
];

/// `s` with the five XML special characters escaped.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            _ => o.push(c),
        }
    }
    o
}

/// A Real as XML text (the shortest text that reads back to the same double).
fn real(x: f64) -> String {
    format!("{x:?}")
}

fn start_attr(v: &Var) -> String {
    match v.start {
        Start::None => String::new(),
        Start::Real(x) => format!(" start=\"{}\"", real(x)),
        Start::Integer(x) => format!(" start=\"{x}\""),
        Start::Boolean(x) => format!(" start=\"{x}\""),
        Start::String(s) => format!(" start=\"{}\"", escape(s)),
    }
}

/// The 1-based indices (in `ModelVariables` order) of the outputs.
pub fn output_indices(vars: &[Var]) -> Vec<usize> {
    vars.iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, _)| i + 1)
        .collect()
}

/// `modelDescription.xml` of `model`.
pub fn model_description(model: &ModelInfo) -> String {
    let vars = model.variables;
    let mut x = String::new();
    x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    x.push_str(&format!(
        "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"{id}\" guid=\"{guid}\" description=\"{d}\" \
         author=\"brakeblend\" version=\"{ver}\" license=\"MIT OR Apache-2.0\" generationTool=\"brakeblend-fmu {ver}\" \
         variableNamingConvention=\"flat\" numberOfEventIndicators=\"0\">\n",
        id = model.identifier,
        guid = model.guid(),
        d = escape(model.description),
        ver = env!("CARGO_PKG_VERSION"),
    ));
    x.push_str(&format!(
        "  <CoSimulation modelIdentifier=\"{}\" needsExecutionTool=\"false\" canHandleVariableCommunicationStepSize=\"true\" \
         canInterpolateInputs=\"false\" maxOutputDerivativeOrder=\"0\" canRunAsynchronuously=\"false\" \
         canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"true\" \
         canGetAndSetFMUstate=\"false\" canSerializeFMUstate=\"false\" providesDirectionalDerivative=\"false\"/>\n",
        model.identifier
    ));
    let mut used: Vec<&str> = vars.iter().map(|v| v.unit).filter(|u| !u.is_empty()).collect();
    used.sort_unstable();
    used.dedup();
    if !used.is_empty() {
        x.push_str("  <UnitDefinitions>\n");
        for u in used {
            let (_, kg, m, s, a, k, rad, factor, offset) = UNITS
                .iter()
                .find(|e| e.0 == u)
                .copied()
                .unwrap_or_else(|| panic!("unit {u} has no SI decomposition in xml::UNITS"));
            let mut base = String::new();
            for (name, e) in [("kg", kg), ("m", m), ("s", s), ("A", a), ("K", k), ("rad", rad)] {
                if e != 0 {
                    base.push_str(&format!(" {name}=\"{e}\""));
                }
            }
            if factor != 1.0 {
                base.push_str(&format!(" factor=\"{}\"", real(factor)));
            }
            if offset != 0.0 {
                base.push_str(&format!(" offset=\"{}\"", real(offset)));
            }
            x.push_str(&format!(
                "    <Unit name=\"{}\">\n      <BaseUnit{base}/>\n    </Unit>\n",
                escape(u)
            ));
        }
        x.push_str("  </UnitDefinitions>\n");
    }
    x.push_str("  <LogCategories>\n");
    for (name, d) in crate::instance::LOG_CATEGORIES {
        x.push_str(&format!(
            "    <Category name=\"{name}\" description=\"{}\"/>\n",
            escape(d)
        ));
    }
    x.push_str("  </LogCategories>\n");
    let (start, stop, step) = model.default_experiment;
    x.push_str(&format!(
        "  <DefaultExperiment startTime=\"{}\" stopTime=\"{}\" stepSize=\"{}\"/>\n",
        real(start),
        real(stop),
        real(step)
    ));
    x.push_str("  <ModelVariables>\n");
    for (i, v) in vars.iter().enumerate() {
        x.push_str(&format!(
            "    <!-- index {} -->\n    <ScalarVariable name=\"{}\" valueReference=\"{}\" causality=\"{}\" variability=\"{}\" description=\"{}\">\n",
            i + 1,
            escape(v.name),
            v.vr,
            v.causality.xml(),
            v.variability.xml(),
            escape(v.description)
        ));
        let unit = if v.unit.is_empty() || v.ty != VarType::Real {
            String::new()
        } else {
            format!(" unit=\"{}\"", escape(v.unit))
        };
        x.push_str(&format!("      <{}{unit}{}/>\n", v.ty.xml(), start_attr(v)));
        x.push_str("    </ScalarVariable>\n");
    }
    x.push_str("  </ModelVariables>\n");
    x.push_str("  <ModelStructure>\n    <Outputs>\n");
    let outputs = output_indices(vars);
    for &i in &outputs {
        // No output depends on an input at the same communication point: every output is
        // computed in fmi2DoStep (or fmi2ExitInitializationMode) from the inputs held over
        // the step (tests/test_fmu.py checks this against the binary).
        x.push_str(&format!(
            "      <Unknown index=\"{i}\" dependencies=\"{}\"/>\n",
            model.output_dependencies(i)
        ));
    }
    x.push_str("    </Outputs>\n    <InitialUnknowns>\n");
    for &i in &outputs {
        x.push_str(&format!("      <Unknown index=\"{i}\"/>\n"));
    }
    x.push_str("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
    x
}

fn start_text(v: &Var) -> String {
    match v.start {
        Start::None => String::new(),
        Start::Real(x) => real(x),
        Start::Integer(x) => x.to_string(),
        Start::Boolean(x) => x.to_string(),
        Start::String(s) => format!("\"{s}\""),
    }
}

/// The Markdown table of `model`'s variables (`docs/fmu.md`).
pub fn markdown_table(model: &ModelInfo) -> String {
    let mut t = String::from("| name | vr | causality | variability | type | unit | start | description |\n|---|---:|---|---|---|---|---|---|\n");
    for v in model.variables {
        t.push_str(&format!(
            "| `{}` | {} | {} | {} | {} | {} | {} | {} |\n",
            v.name,
            v.vr,
            v.causality.xml(),
            v.variability.xml(),
            v.ty.xml(),
            v.unit,
            start_text(v),
            v.description.replace('|', "\\|")
        ));
    }
    t
}

/// The FMU's `documentation/index.html`: what it is and its variables.
pub fn documentation_html(model: &ModelInfo) -> String {
    let mut h = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head><meta charset=\"utf-8\"><title>{id}</title></head>\n<body>\n<h1>{id}</h1>\n<p>{d}</p>\n\
         <p>FMI 2.0 co-simulation, generated by brakeblend-fmu {ver} (GUID {guid}). The full guide is docs/fmu.md in the brakeblend repository.</p>\n\
         <table border=\"1\">\n<tr><th>name</th><th>vr</th><th>causality</th><th>variability</th><th>type</th><th>unit</th><th>start</th><th>description</th></tr>\n",
        id = model.identifier,
        d = escape(model.description),
        ver = env!("CARGO_PKG_VERSION"),
        guid = model.guid()
    );
    for v in model.variables {
        h.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            escape(v.name),
            v.vr,
            v.causality.xml(),
            v.variability.xml(),
            v.ty.xml(),
            escape(v.unit),
            escape(&start_text(v)),
            escape(v.description)
        ));
    }
    h.push_str("</table>\n</body>\n</html>\n");
    h
}
