#!/usr/bin/env bash
# The label service's storage and API tests on a real PostgreSQL server: a throwaway cluster in
# a temporary directory (a Unix socket there, no TCP), the same tests the SQLite run passes
# (service/tests/api.rs and batches.rs, trainer/tests/serve.rs) with DDT_TEST_POSTGRES naming it, then the
# cluster stopped and deleted, whatever the tests did.
set -euo pipefail
cd "$(dirname "$0")/.."
dir=$(mktemp -d /tmp/ddt-pg-test.XXXXXX)
trap 'bash scripts/postgres.sh stop "$dir"' EXIT
url=$(bash scripts/postgres.sh start "$dir")
echo "PostgreSQL $(ls -d /usr/lib/postgresql/*/bin | sort -V | tail -1 | cut -d/ -f5) at $url"
DDT_TEST_POSTGRES=$url cargo test -p ddt-service --test api --test batches --locked
DDT_TEST_POSTGRES=$url cargo test -p ddt-train --test serve --locked
