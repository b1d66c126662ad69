#!/bin/sh
# The 20 widely used sans-serif families kept outside the training corpus (issue 19's
# first form of its target; docs/accuracy.md), fetched from the package registries into
# DIR, and DIR/sans10.txt, DIR/npm10.txt, DIR/sans20.txt listing their Regular faces:
#
#     sh bench/fetch_heldout.sh DIR
#
# Ten from Debian (apt-get download + dpkg-deb -x; none of these packages is in
# ../shared/corpus/debian-packages.txt), ten from npm (@fontsource packages, the Latin WOFF
# of weight 400; none of these families is in the corpus' Debian faces or PyPI wheels).
set -eu
DIR=${1:?usage: sh bench/fetch_heldout.sh DIR}
mkdir -p "$DIR/debs" "$DIR/x" "$DIR/npm"
DIR=$(cd "$DIR" && pwd)
cd "$DIR/debs"
apt-get download fonts-lato fonts-open-sans fonts-roboto-unhinted fonts-crosextra-carlito \
    fonts-cabin fonts-quicksand fonts-oxygen fonts-b612 fonts-league-spartan fonts-hack
for d in *.deb; do dpkg-deb -x "$d" "$DIR/x"; done
F="$DIR/x/usr/share/fonts"
cat > "$DIR/sans10.txt" <<EOF
$F/truetype/lato/Lato-Regular.ttf
$F/truetype/open-sans/OpenSans-Regular.ttf
$F/truetype/roboto/unhinted/RobotoTTF/Roboto-Regular.ttf
$F/truetype/crosextra/Carlito-Regular.ttf
$F/opentype/cabin/Cabin-Regular.otf
$F/truetype/quicksand/Quicksand-Regular.ttf
$F/truetype/oxygen/Oxygen-Sans.ttf
$F/opentype/b612/B612-Regular.otf
$F/opentype/league-spartan/LeagueSpartan-Regular.otf
$F/truetype/hack/Hack-Regular.ttf
EOF
cd "$DIR/npm"
: > "$DIR/npm10.txt"
for p in fira-sans libre-franklin montserrat mulish nunito-sans public-sans raleway \
         source-sans-3 titillium-web ubuntu; do
    t=$(npm pack "@fontsource/$p" --silent | tail -1)
    mkdir -p "$p" && tar xzf "$t" -C "$p"
    echo "$DIR/npm/$p/package/files/$p-latin-400-normal.woff" >> "$DIR/npm10.txt"
done
cat "$DIR/sans10.txt" "$DIR/npm10.txt" > "$DIR/sans20.txt"
for f in $(cat "$DIR/sans20.txt"); do test -f "$f" || { echo "missing: $f" >&2; exit 1; }; done
echo "$DIR/sans20.txt"
