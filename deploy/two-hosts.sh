#!/usr/bin/env bash
# teleop: a session across two emulated hosts (network namespaces joined by veth pairs), with
# the link emulator on the master's link, optionally through a router host. --help for usage.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"

usage() {
  cat <<'EOF'
Usage: deploy/two-hosts.sh [--router] [--delay-ms D] [--duration-s S] [--tls CERTDIR]
                           [--pd] [--out DIR] [--bin DIR] [--session NAME]

Builds network namespaces joined by veth pairs, runs a teleop session across them and tears
everything down, whatever happens (trap). Must be run as root (ip netns).

  direct:    [master 10.77.0.1] ----veth---- [10.77.0.2 slave]
  --router:  [master 10.77.1.1] --veth-- [10.77.1.2 router 10.77.2.2] --veth-- [10.77.2.1 slave]

The router host does not forward IP: the master reaches the slave only through teleop-router.
The link emulator (linkem, TCP) runs on the far end of the master's link (the slave host, or
the router host) on port 7447, in front of the slave's (or router's) own listener on
127.0.0.1:7448, and adds --delay-ms each way. slave-site runs on the slave host, teleop-router
on the router host, and master-site run on the master host for --duration-s of scenario
(deploy/scenario-wall.toml); then everything is stopped, the namespaces are deleted and the
master's JSON summary is printed on stdout (the slave's is in OUT/slave.json).

Options:
  --router          put a router host (teleop-router) between master and slave
  --delay-ms D      one-way delay linkem adds on the master's link, each direction (default 0)
  --duration-s S    scenario seconds the master runs after engaging (default 5)
  --tls CERTDIR     mutual TLS and access control: deploy/*-tls.json5 with the certificates in
                    CERTDIR (made by deploy/gen-certs.sh)
  --pd              the position-position PD baseline instead of designing kappa1 for the delay
  --out DIR         where logs, recordings and summaries go (default: a new temporary directory)
  --bin DIR         the binaries (default: target/release of this checkout)
  --session NAME    session name (default: two-hosts)
  -h, --help        this text

Exit status: the master's (0: the run completed), 1 on a setup failure, 2 on a bad option.
EOF
}

router=0 delay_ms=0 duration_s=5 certs="" pd=0 out="" bindir="$here/../target/release"
session="two-hosts"
need() { [[ $# -ge 2 && -n "$2" ]] || { echo "two-hosts.sh: $1 needs a value (see --help)" >&2; exit 2; }; }
number() { [[ "$2" =~ ^[0-9]+([.][0-9]+)?$ ]] || { echo "two-hosts.sh: $1 $2: not a number >= 0" >&2; exit 2; }; }
while [[ $# -gt 0 ]]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --router) router=1; shift ;;
    --delay-ms) need "$@"; number "$1" "$2"; delay_ms="$2"; shift 2 ;;
    --duration-s) need "$@"; number "$1" "$2"; duration_s="$2"; shift 2 ;;
    --tls) need "$@"; certs="$(cd "$2" 2>/dev/null && pwd)" || { echo "two-hosts.sh: --tls $2: no such directory" >&2; exit 2; }; shift 2 ;;
    --pd) pd=1; shift ;;
    --out) need "$@"; out="$2"; shift 2 ;;
    --bin) need "$@"; bindir="$2"; shift 2 ;;
    --session) need "$@"; session="$2"; shift 2 ;;
    *) echo "two-hosts.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done

[[ "$(id -u)" -eq 0 ]] || { echo "two-hosts.sh: must be run as root (it creates network namespaces)" >&2; exit 1; }
command -v ip >/dev/null || { echo "two-hosts.sh: ip (iproute2) not found" >&2; exit 1; }
bindir="$(cd "$bindir" && pwd)"
for b in master-site slave-site teleop-router linkem; do
  [[ -x "$bindir/$b" ]] || { echo "two-hosts.sh: $bindir/$b missing: cargo build --release --workspace" >&2; exit 1; }
done
if [[ -n "$certs" ]]; then
  for f in ca.pem teleop-master.pem teleop-master.key teleop-slave.pem teleop-slave.key teleop-router.pem teleop-router.key; do
    [[ -r "$certs/$f" ]] || { echo "two-hosts.sh: --tls $certs: no $f (run deploy/gen-certs.sh $certs)" >&2; exit 2; }
  done
fi
if [[ -z "$out" ]]; then out="$(mktemp -d -t teleop-two-hosts.XXXXXX)"; fi
mkdir -p "$out"
out="$(cd "$out" && pwd)"

# Names unique to this run, short enough for interface names (15 characters).
tag="tl$$"
ns_m="$tag-m" ns_s="$tag-s" ns_r="$tag-r"
pids=()
namespaces=()

log() { echo "two-hosts.sh: $*" >&2; }

cleanup() {
  local rc=$?
  trap - EXIT INT TERM
  for pid in "${pids[@]}"; do kill -INT "$pid" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$pid" 2>/dev/null || true
    wait "$pid" 2>/dev/null || true
  done
  for ns in "${namespaces[@]}"; do ip netns del "$ns" 2>/dev/null || true; done
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

addns() {
  ip netns add "$1"
  namespaces+=("$1")
  ip -n "$1" link set lo up
}
# veth NS_A IF_A ADDR_A NS_B IF_B ADDR_B (addresses with /24)
veth() {
  ip link add "$2" type veth peer name "$5"
  ip link set "$2" netns "$1"
  ip link set "$5" netns "$4"
  ip -n "$1" addr add "$3" dev "$2"
  ip -n "$4" addr add "$6" dev "$5"
  ip -n "$1" link set "$2" up
  ip -n "$4" link set "$5" up
}
# run NS NAME CMD...: starts CMD in NS in the background, its stderr in OUT/NAME.log.
run() {
  local ns="$1" name="$2"; shift 2
  ip netns exec "$ns" "$@" >"$out/$name.out" 2>"$out/$name.log" &
  pids+=("$!")
}
# wait_port NS ADDR PORT: until something listens there (10 s).
wait_port() {
  for _ in $(seq 100); do
    if ip netns exec "$1" bash -c "exec 3<>/dev/tcp/$2/$3" 2>/dev/null; then return 0; fi
    sleep 0.1
  done
  log "nothing listens on $2:$3 in $1 (see the logs in $out)"
  exit 1
}

addns "$ns_m"; addns "$ns_s"
if [[ $router -eq 1 ]]; then
  addns "$ns_r"
  veth "$ns_m" "${tag}m0" 10.77.1.1/24 "$ns_r" "${tag}r0" 10.77.1.2/24
  veth "$ns_r" "${tag}r1" 10.77.2.2/24 "$ns_s" "${tag}s0" 10.77.2.1/24
  far_ns="$ns_r" far_addr=10.77.1.2
else
  veth "$ns_m" "${tag}m0" 10.77.0.1/24 "$ns_s" "${tag}s0" 10.77.0.2/24
  far_ns="$ns_s" far_addr=10.77.0.2
fi

proto=tcp
master_cfg=() slave_cfg=() router_cfg=()
if [[ -n "$certs" ]]; then
  proto=tls
  mkdir -p "$out/etc"
  cp "$here/master-tls.json5" "$here/slave-tls.json5" "$here/router-tls.json5" "$out/etc/"
  ln -sfn "$certs" "$out/etc/certs"
  master_cfg=(--config "$out/etc/master-tls.json5")
  slave_cfg=(--config "$out/etc/slave-tls.json5")
  router_cfg=(--config "$out/etc/router-tls.json5")
elif [[ $router -eq 1 ]]; then
  # Through a router one site must be a Zenoh client (see deploy/client.json5).
  master_cfg=(--config "$here/client.json5")
fi

common=(--session "$session")
if [[ $router -eq 1 ]]; then
  run "$ns_r" router "$bindir/teleop-router" "${router_cfg[@]}" \
    --listen "$proto/127.0.0.1:7448" --listen "$proto/10.77.2.2:7447"
  wait_port "$ns_r" 127.0.0.1 7448
  slave_ep=(--connect "$proto/10.77.2.2:7447")
else
  slave_ep=(--listen "$proto/127.0.0.1:7448")
fi
run "$ns_s" slave "$bindir/slave-site" "${common[@]}" "${slave_cfg[@]}" "${slave_ep[@]}" \
  --scenario "$here/scenario-wall.toml" --record "$out/slave.mcap" --summary "$out/slave.json"
[[ $router -eq 1 ]] || wait_port "$ns_s" 127.0.0.1 7448
run "$far_ns" linkem "$bindir/linkem" --listen "tcp/$far_addr:7447" --target tcp/127.0.0.1:7448 \
  --delay-ms "$delay_ms"
wait_port "$far_ns" "$far_addr" 7447

if [[ $pd -eq 1 ]]; then
  controller=(--controller-kind pd)
else
  controller=(--preset kappa1 --delay-ms "$delay_ms" --cache-dir "$out/cache")
fi
log "$([[ $router -eq 1 ]] && echo routed || echo direct) session $session over $proto, ${delay_ms} ms each way, ${duration_s} s; files in $out"
status=0
ip netns exec "$ns_m" "$bindir/master-site" run --quiet "${common[@]}" "${master_cfg[@]}" \
  --connect "$proto/$far_addr:7447" "${controller[@]}" --duration-s "$duration_s" \
  --record "$out/master.mcap" --summary "$out/master.json" \
  >/dev/null 2>"$out/master.log" || status=$?
if [[ $status -ne 0 ]]; then
  log "master-site run failed (status $status):"
  tail -n 5 "$out/master.log" >&2
  exit "$status"
fi
cat "$out/master.json"
