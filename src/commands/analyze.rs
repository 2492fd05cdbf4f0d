//! `mmi analyze`: the paper's Theorem 1 criteria on a recorded log (CSV), written as
//! `analyze.json` with the table on stdout.
use crate::cli::AnalyzeArgs;
use crate::commands::InputError;
use crate::montecarlo::analyze::{analyze_table, module_json, read_table, table_text, ModuleSpec};

/// `mmi analyze`.
pub fn run_analyze(args: &AnalyzeArgs, quiet: bool) -> anyhow::Result<()> {
    let specs = args
        .modules
        .iter()
        .map(|s| ModuleSpec::parse(s))
        .collect::<Result<Vec<_>, _>>()?;
    for (i, s) in specs.iter().enumerate() {
        if specs[..i].iter().any(|q| q.name == s.name) {
            return Err(InputError(format!("--module {} given twice", s.name)).into());
        }
    }
    let table = read_table(&args.input)?;
    let (dt, results) = analyze_table(
        &table,
        &args.input,
        &args.time,
        &specs,
        args.tau,
        args.margin,
        args.t_start,
    )?;
    let mut modules = serde_json::Map::new();
    for m in &results {
        modules.insert(m.spec.name.clone(), module_json(m));
    }
    let json = serde_json::json!({
        "input": args.input.display().to_string(),
        "rows": table.rows.len(),
        "time_column": args.time,
        "sample_period": dt,
        "tau": args.tau.unwrap_or(dt),
        "margin": args.margin,
        "t_start": args.t_start,
        "paper_criteria": results.iter().all(|m| m.criteria.pass),
        "modules": modules,
    });
    let staged = crate::io::out::OutDir::prepare(&args.out, "analyze")?;
    crate::io::write_json(&staged.path().join("analyze.json"), &json)?;
    let out = staged.finish()?;
    print!("{}", table_text(&results));
    if !quiet {
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}
