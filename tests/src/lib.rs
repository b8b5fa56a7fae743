//! End-to-end tests of Kiln: they run the real `kiln` binary on real scenes (see `tests/`).
