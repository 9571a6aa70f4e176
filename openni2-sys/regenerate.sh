#!/bin/sh
# Regenerates src/bindings.rs from the installed OpenNI2 headers (Debian: libopenni2-dev, plus
# libclang-dev for bindgen). Pass --check to only compare (CI does).
set -eu
cd "$(dirname "$0")/.."
exec cargo run --quiet --release -p openni2-sys --features generate --bin openni2-sys-generate -- "$@"
