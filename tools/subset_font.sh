#!/usr/bin/env bash
# Regenerates crates/gait/assets/DejaVuSans-plots.ttf, the font the PNG plots
# are drawn with (embedded in the binary, so plots never depend on the fonts
# a machine has). A subset of DejaVu Sans (Bitstream Vera licence with
# DejaVu's public-domain changes; crates/gait/assets/LICENSE-DejaVu.txt):
# Latin, Greek, punctuation, super- and subscripts, arrows and math
# operators, which is every character a plot's title, axes and legend use.
#   usage: tools/subset_font.sh [DejaVuSans.ttf]   (needs fonttools: pip install fonttools)
set -euo pipefail
src=${1:-/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf}
out=$(dirname "$0")/../crates/gait/assets/DejaVuSans-plots.ttf
pyftsubset "$src" --output-file="$out.tmp" \
  --unicodes="U+0020-007E,U+00A0-00FF,U+0370-03FF,U+2010-205E,U+2070-209F,U+2190-21FF,U+2200-22FF" \
  --layout-features='kern' --no-hinting --desubroutinize
mv "$out.tmp" "$out"
ls -l "$out"
