#!/usr/bin/env bash
# BENCHMARKS.md, "External controllers and Foxglove": four kinds of 10-s real-time runs,
# interleaved, three of each. Run from the repository root after cargo build --release.
mkdir -p runs/bm
H=target/release/hilbench
for i in 1 2 3; do
  rm -rf runs/bm/a$i runs/bm/b$i runs/bm/p$i runs/bm/q$i
  $H run --duration 10 --bench-id bma$i --out runs/bm/a$i --json > runs/bm/a$i.json 2>/dev/null
  P=$((30000+i)); (python3 docs/foxglove-subscribe-all.py ws://127.0.0.1:$P > runs/bm/b$i.count &) ; $H run --duration 10 --bench-id bmb$i --out runs/bm/b$i --json --foxglove 127.0.0.1:$P > runs/bm/b$i.json 2>/dev/null
  $H run --duration 10 --controller pd-plus --bench-id bmp$i --out runs/bm/p$i --json --controller-cmd "python3 examples/python/pd_plus.py" > runs/bm/p$i.json 2>/dev/null
  $H run --duration 10 --controller pd-plus --bench-id bmq$i --out runs/bm/q$i --json > runs/bm/q$i.json 2>/dev/null
done
echo finished
