#!/usr/bin/env bash
# A throwaway PostgreSQL cluster for the tests: `start DIR` makes one in DIR (initdb, trust
# authentication, no TCP at all: a Unix socket in DIR only) and prints its URL; `stop DIR` stops
# it and deletes DIR. Debian's postgresql package (scripts/setup.sh installs it); as root the
# server runs as the package's `postgres` user (PostgreSQL refuses to run as root).
#
#   url=$(bash scripts/postgres.sh start /tmp/ddt-pg) ... bash scripts/postgres.sh stop /tmp/ddt-pg
set -euo pipefail
cmd=${1:?start or stop}
dir=${2:?a directory}
port=${DDT_PG_PORT:-5439}
bin=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -1)
[ -x "$bin/initdb" ] || { echo "postgres.sh: no PostgreSQL server under /usr/lib/postgresql (run scripts/setup.sh)" >&2; exit 1; }
as_owner() { if [ "$(id -u)" -eq 0 ]; then runuser -u postgres -- "$@"; else "$@"; fi; }
case "$cmd" in
  start)
    rm -rf "$dir"
    mkdir -p "$dir"
    [ "$(id -u)" -eq 0 ] && chown postgres "$dir"
    as_owner "$bin/initdb" -D "$dir/data" -U postgres --auth=trust -E UTF8 --no-locale >"$dir/initdb.log" 2>&1 ||
      { cat "$dir/initdb.log" >&2; exit 1; }
    as_owner "$bin/pg_ctl" -D "$dir/data" -l "$dir/server.log" -w -t 60 \
      -o "-c listen_addresses='' -k $dir -p $port" start >/dev/null ||
      { cat "$dir/server.log" >&2; exit 1; }
    echo "postgres://postgres@localhost:$port/postgres?host=$dir"
    ;;
  stop)
    [ -d "$dir/data" ] && as_owner "$bin/pg_ctl" -D "$dir/data" -m fast -w stop >/dev/null 2>&1 || true
    rm -rf "$dir"
    ;;
  *) echo "postgres.sh: start or stop, not $cmd" >&2; exit 2 ;;
esac
