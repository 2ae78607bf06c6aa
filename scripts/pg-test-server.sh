#!/usr/bin/env bash
# A throwaway PostgreSQL server for the catalog's tests (docs/catalog.md), on a loopback port.
#
#   eval "$(scripts/pg-test-server.sh start DIR [PORT])"   # exports ANOMAP_TEST_PG_URL
#   scripts/pg-test-server.sh stop DIR
#
# Debian's PostgreSQL 15 (/usr/lib/postgresql/15/bin; `apt-get install -y postgresql` when it
# is missing and we are root). As root the server runs as the postgres user (initdb refuses
# root). Only `export ANOMAP_TEST_PG_URL=...` goes to stdout; the rest goes to stderr.
set -euo pipefail

PG_VERSION="${PG_VERSION:-15}"
PG_BIN="${PG_BIN:-/usr/lib/postgresql/$PG_VERSION/bin}"
cmd="${1:?usage: pg-test-server.sh start|stop DIR [PORT]}"
dir="${2:?usage: pg-test-server.sh start|stop DIR [PORT]}"
port="${3:-55432}"
db=anomap_test

as_owner() {
  if [ "$(id -u)" = 0 ]; then runuser -u postgres -- "$@"; else "$@"; fi
}

case "$cmd" in
  start)
    if [ ! -x "$PG_BIN/initdb" ]; then
      if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
        echo "pg-test-server: installing postgresql with apt-get" >&2
        # a fresh machine may have no package lists yet
        DEBIAN_FRONTEND=noninteractive apt-get install -y -q postgresql >&2 || {
          apt-get update -q >&2 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q postgresql >&2
        }
      else
        echo "pg-test-server: no $PG_BIN/initdb (apt-get install postgresql)" >&2
        exit 1
      fi
    fi
    mkdir -p "$dir"
    [ "$(id -u)" = 0 ] && chown postgres: "$dir"
    if [ ! -f "$dir/PG_VERSION" ]; then
      as_owner "$PG_BIN/initdb" -D "$dir" -U anomap --auth=trust -E UTF8 >&2
    fi
    as_owner "$PG_BIN/pg_ctl" -D "$dir" -l "$dir/server.log" -w \
      -o "-p $port -k /tmp -h 127.0.0.1 -c fsync=off" start >&2
    as_owner "$PG_BIN/createdb" -h 127.0.0.1 -p "$port" -U anomap "$db" 2>/dev/null || true
    echo "export ANOMAP_TEST_PG_URL=postgresql+psycopg://anomap@127.0.0.1:$port/$db"
    ;;
  stop)
    if [ -f "$dir/postmaster.pid" ]; then
      as_owner "$PG_BIN/pg_ctl" -D "$dir" -m fast -w stop >&2
    fi
    ;;
  *)
    echo "usage: pg-test-server.sh start|stop DIR [PORT]" >&2
    exit 2
    ;;
esac
