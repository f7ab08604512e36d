//! Writes each FMU's `modelDescription.xml` and `documentation/index.html` from its variable
//! table (`fmu-describe --out DIR`: `DIR/<modelIdentifier>/…`), or prints the Markdown
//! variable tables of docs/fmu.md (`fmu-describe --markdown`).

use brakeblend_fmu::{model, xml};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.iter().map(String::as_str).collect::<Vec<_>>().as_slice() {
        ["--markdown"] => {
            for m in model::all() {
                println!(
                    "### `{}` ({} variables, GUID `{}`)\n",
                    m.identifier,
                    m.variables.len(),
                    m.guid()
                );
                println!("{}", xml::markdown_table(m));
            }
        }
        ["--out", dir] => {
            for m in model::all() {
                let root = std::path::Path::new(dir).join(m.identifier);
                let docs = root.join("documentation");
                let write = |path: std::path::PathBuf, text: String| {
                    std::fs::write(&path, text).unwrap_or_else(|e| {
                        eprintln!("fmu-describe: {}: {e}", path.display());
                        std::process::exit(1)
                    })
                };
                if let Err(e) = std::fs::create_dir_all(&docs) {
                    eprintln!("fmu-describe: {}: {e}", docs.display());
                    std::process::exit(1);
                }
                write(root.join("modelDescription.xml"), xml::model_description(m));
                write(docs.join("index.html"), xml::documentation_html(m));
                println!("{} {}", m.identifier, root.display());
            }
        }
        _ => {
            eprintln!("usage: fmu-describe --out DIR | --markdown");
            std::process::exit(2);
        }
    }
}
