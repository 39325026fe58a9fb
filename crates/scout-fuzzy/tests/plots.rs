//! The figures committed in `docs/img` are the ones `examples/plots.rs` draws from the
//! current code (run `cargo run -p scout-fuzzy --example plots` after changing either).

#[allow(dead_code)]
#[path = "../examples/plots.rs"]
mod plots;

#[test]
fn committed_figures_are_up_to_date() {
    let dir = plots::img_dir();
    for (name, svg) in plots::render() {
        let path = dir.join(&name);
        let committed = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{}: {e}; run the plots example", path.display()));
        assert!(
            committed == svg,
            "{name} is stale: run `cargo run -p scout-fuzzy --example plots`"
        );
        assert!(svg.starts_with("<svg ") && svg.trim_end().ends_with("</svg>"));
    }
}
