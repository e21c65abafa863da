//! docs/cli.md documents every command and every flag the parser has: a flag
//! added to a command without a line in its section fails here.

use std::collections::BTreeMap;

/// docs/cli.md's `## <command>` sections, by command.
fn sections(doc: &str) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    let mut current: Option<String> = None;
    for line in doc.lines() {
        if let Some(heading) = line.strip_prefix("## ") {
            current = Some(heading.replace('`', "").trim().to_string());
            continue;
        }
        if let Some(name) = &current {
            let text: &mut String = out.entry(name.clone()).or_default();
            text.push_str(line);
            text.push('\n');
        }
    }
    out
}

#[test]
fn docs_cli_md_names_every_flag_of_every_command() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/cli.md");
    let doc = std::fs::read_to_string(path).expect("docs/cli.md");
    let sections = sections(&doc);
    let commands = rowslam::cli::command_flags();
    assert!(commands.len() >= 9, "{commands:?}");
    let mut missing = Vec::new();
    for (command, flags) in &commands {
        let Some(section) = sections.get(command.as_str()) else {
            missing.push(format!("no '## {command}' section"));
            continue;
        };
        for flag in flags {
            if !section.contains(&format!("--{flag}")) {
                missing.push(format!("{command}: --{flag}"));
            }
        }
    }
    assert!(missing.is_empty(), "docs/cli.md lacks: {missing:#?}");
}

#[test]
fn the_flag_walk_sees_nested_commands_and_their_flags() {
    let commands = rowslam::cli::command_flags();
    let g2o = commands
        .iter()
        .find(|(c, _)| c == "g2o solve")
        .expect("g2o solve");
    assert!(g2o.1.iter().any(|f| f == "max-iters"), "{:?}", g2o.1);
    let simulate = commands
        .iter()
        .find(|(c, _)| c == "simulate")
        .expect("simulate");
    assert!(simulate.1.iter().any(|f| f == "render"), "{:?}", simulate.1);
}
