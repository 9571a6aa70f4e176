#!/bin/sh
# Regenerates src/bindings.rs from the installed OpenNI2 headers (Debian: libopenni2-dev, plus
# libclang-dev for bindgen). Pass --check to only compare (CI does).
set -eu
cd "$(dirname "$0")/.."
# The dev profile: bindgen and libclang's bindings compile in about two thirds of the release
# build's time, and generating takes a second either way.
exec cargo run --quiet -p openni2-sys --features generate --bin openni2-sys-generate -- "$@"
