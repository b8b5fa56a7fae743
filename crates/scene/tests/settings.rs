//! The sidecar's documented defaults and names.

use std::path::Path;

use scene::LevelSettings;

fn parse(text: &str) -> LevelSettings {
    let mut warnings: Vec<scene::Warning> = Vec::new();
    let s = LevelSettings::parse(text, Path::new("level.kiln.toml"), &mut warnings).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    s
}

/// `deploy/examples/level.kiln.toml` lists every setting with its default (README: Settings):
/// parsed, the sections `scene` owns are exactly the defaults (the stages' own sections are
/// kept as tables for their crates to read).
#[test]
fn the_documented_sidecar_is_the_defaults() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/examples/level.kiln.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let (parsed, default) = (parse(&text), LevelSettings::default());
    assert_eq!(parsed.import, default.import);
    assert_eq!(parsed.layout, default.layout);
    assert_eq!(parsed.lights, default.lights);
    assert_eq!(parsed.limits, default.limits);
}

/// `[layout] page_size` was `max_page_size`: sidecars written with the old name still read.
#[test]
fn max_page_size_is_still_read_as_page_size() {
    assert_eq!(
        parse("[layout]\nmax_page_size = 512\n").layout.page_size,
        512
    );
    assert_eq!(parse("[layout]\npage_size = 256\n").layout.page_size, 256);
}
