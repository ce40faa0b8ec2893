#!/usr/bin/env bash
# The paper's runs (Wada, Senshu & Matsui 2006), in the order that pays: the paper's run, the
# pi-scaling grid's speeds and sizes through it, the rest of the grid, the sensitivity runs, a
# second bed seed.  Resumable: a run whose output is complete is skipped, one with a checkpoint
# is continued with `cratersim restart`, the others start from the decks.  Each run leaves
# RUNS/NAME.h5 and RUNS/NAME.info.json (provenance for the reproduction page); when a run ends,
# the page is rebuilt:  cratersim analyse RUNS/*.h5 -d docs/reproduction
#
#   inputs/paper_campaign.sh [RUNS] [NAME ...]     (RUNS default: out; NAME: only these runs)
#
# Cost: the paper's run is about 2.7e5 steps of 384,000 grains (1e11 particle-steps); 100 m/s
# runs take about a third of that, 600 m/s ones about twice.  Hours each on a few cores: run it
# under nohup, and again after any stop.
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${1:-out}; shift || true
mkdir -p "$RUNS"
ONLY=" $* "

# name | bed | overrides | group
RUNLIST="
paper_impact|paper_bed||paper: U 300 m/s, a 3 mm
U100_a3|paper_bed|projectile.velocity=100|paper bed: U 100 m/s, a 3 mm
U600_a3|paper_bed|projectile.velocity=600|paper bed: U 600 m/s, a 3 mm
U300_a2|paper_bed|projectile.radius=2e-3|paper bed: U 300 m/s, a 2 mm
U300_a4|paper_bed|projectile.radius=4e-3|paper bed: U 300 m/s, a 4 mm
U100_a2|paper_bed|projectile.velocity=100 projectile.radius=2e-3|paper bed: U 100 m/s, a 2 mm
U100_a4|paper_bed|projectile.velocity=100 projectile.radius=4e-3|paper bed: U 100 m/s, a 4 mm
U600_a2|paper_bed|projectile.velocity=600 projectile.radius=2e-3|paper bed: U 600 m/s, a 2 mm
U600_a4|paper_bed|projectile.velocity=600 projectile.radius=4e-3|paper bed: U 600 m/s, a 4 mm
eps0.1|paper_bed|contact.restitution=0.1|sensitivity: epsilon 0.1
eps0.8|paper_bed|contact.restitution=0.8|sensitivity: epsilon 0.8
mu0.1|paper_bed|contact.friction=0.1|sensitivity: mu 0.1
mu0.9|paper_bed|contact.friction=0.9|sensitivity: mu 0.9
paper_impact_seed2|paper_bed_seed2||paper: U 300 m/s, a 3 mm
"

bed() {  # bed NAME: make RUNS/NAME.h5 from inputs/paper_bed.toml unless it is there
    local b=$RUNS/$1.h5 extra=()
    [[ $1 == *_seed2 ]] && extra=(--set particles.seed=2)
    if [[ -f $b ]] && python -c "import h5py,sys; sys.exit(0 if 'bed' in h5py.File('$b','r') else 1)"; then
        return
    fi
    cratersim deposit inputs/paper_bed.toml --force "${extra[@]}" -o "$b"
}

info() {  # info NAME GROUP COMMAND: the run's provenance sidecar
    python - "$RUNS/$1.info.json" "$2" "$3" <<'EOF'
import json, os, platform, sys
path, group, command = sys.argv[1:]
cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")),
           platform.processor()) if os.path.exists("/proc/cpuinfo") else platform.processor()
old = json.load(open(path)) if os.path.exists(path) else {}
json.dump({**old, "command": command, "hostname": platform.node(), "cores": os.cpu_count(),
           "machine": old.get("machine", f"{os.cpu_count()}-core {cpu}"), "group": group},
          open(path, "w"), indent=1)
EOF
}

mapfile -t LINES <<< "$RUNLIST"
for line in "${LINES[@]}"; do
    IFS='|' read -r name bedname overrides group <<< "$line"
    [[ -z $name ]] && continue
    [[ $ONLY != "  " && $ONLY != *" $name "* ]] && continue
    out=$RUNS/$name.h5
    if [[ -f $out ]] && python -c "import h5py,sys; sys.exit(0 if h5py.File('$out','r').attrs.get('complete') else 1)"; then
        echo "$name: complete"; continue
    fi
    sets=(); for o in $overrides; do sets+=(--set "$o"); done
    cmd="cratersim impact inputs/paper_impact.toml --set impact.bed=$RUNS/$bedname.h5 ${sets[*]} -o $out"
    cmd=${cmd//  / }
    if [[ -f $out.ckpt ]]; then
        echo "$name: continuing from $out.ckpt"
        cratersim restart "$out.ckpt"
    else
        bed "$bedname"
        info "$name" "$group" "$cmd"
        echo "$name: $cmd"
        cratersim impact inputs/paper_impact.toml --force --set "impact.bed=$(realpath -m "$RUNS/$bedname.h5")" \
            "${sets[@]}" -o "$out"
    fi
    runs=()
    for l in "${LINES[@]}"; do n=${l%%|*}; [[ -n $n && -f $RUNS/$n.h5 ]] && runs+=("$RUNS/$n.h5"); done
    (( ${#runs[@]} )) && { cratersim analyse "${runs[@]}" -d docs/reproduction -q || true; }
done
