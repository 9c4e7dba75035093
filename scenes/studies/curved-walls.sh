#!/usr/bin/env bash
# The six tip estimators of Fig. 3e/f on curved walls: the subject of haptic-ball.toml and
# haptic-cylinder.toml slides over a ball and across a cylinder of radius R (its top kept 7.5 cm
# below the incision), following the surface, with the fixture rendered at each tip estimate;
# 3 seeds per point. Writes <out>/curved-walls.csv (shape, radius_m, tip, mean and max true
# penetration over the slide, m, each averaged over the seeds), prints it in mm, and draws
# <out>/curved-walls-{ball,cylinder}.png (fulcrum plot).
#
#   scenes/studies/curved-walls.sh [out]       # FULCRUM=path/to/fulcrum to use a built binary
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="${1:-out/curved-walls}"
fulcrum="${FULCRUM:-cargo run --release -q -p fulcrum-cli --}"
tips="raw,filtered,dong,dong+refined,ekf,ekf+refined"
mkdir -p "$out"
table="$out/curved-walls.csv"
echo "shape,radius_m,tip,mean_penetration_m,max_penetration_m" > "$table.part"
for shape in ball cylinder; do
    for r in 0.02 0.03 0.05 0.1 0.3; do
        top=$(awk -v r="$r" 'BEGIN { printf "%.6f", -(0.075 + r) }')
        $fulcrum sweep "$here/../haptic-$shape.toml" --seeds 3 --out "$out/$shape-$r" \
            --set "fixtures.0.shape.radius=$r" --set "fixtures.0.position.2=$top" \
            --set "fixtures.0.tip=$tips" > "$out/$shape-$r.log"
        # The sweep's tidy rows: quantity in column 7, the tip in 4, mean and max in 9 and 11.
        awk -F, -v shape="$shape" -v r="$r" '
            $7 == "fixture_penetration_true_m" {
                if (!($4 in n)) order[++k] = $4
                n[$4]++; mean[$4] += $9; max[$4] += $11
            }
            END { for (i = 1; i <= k; i++) { t = order[i]
                printf "%s,%s,%s,%.9f,%.9f\n", shape, r, t, mean[t] / n[t], max[t] / n[t] } }
        ' "$out/$shape-$r/haptic-$shape.csv" >> "$table.part"
    done
done
mv "$table.part" "$table"
awk -F, 'NR == 1 { printf "%-9s %8s %-13s %10s %10s\n", "shape", "R (mm)", "tip", "mean (mm)", "max (mm)"; next }
         { printf "%-9s %8.0f %-13s %10.3f %10.3f\n", $1, $2 * 1000, $3, $4 * 1000, $5 * 1000 }' "$table"
# The figure: largest true penetration against the radius, one line per tip, for each shape.
for shape in ball cylinder; do
    $fulcrum plot "$table" --x radius_m --y max_penetration_m --group tip --where "shape=$shape" \
        --x-scale 1000 --y-scale 1000 --x-label "radius (mm)" --y-label "largest true penetration (mm)" \
        --title "The tip over a $shape: penetration against curvature" --out "$out/curved-walls-$shape.png"
done
echo "-> $table"
