//! End-to-end tests of Kiln (see `tests/`): the whole pipeline on real scenes, in process. The
//! daemon's tests (a real daemon on port 0) will join them here. Tests of the `kiln` binary's
//! flags and exit codes live in `services/kiln/tests/`, where Cargo provides the binary's path.
