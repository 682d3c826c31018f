#!/bin/bash
# Time SPINdle 2.2.2 and `kbs reason` side by side on the same DFL files (issue 23's comparison).
#
#   scripts/spindle-side-by-side.sh SPINDLE_SOURCE [FAMILY:SIZE ...]   (default chain:100000
#                                                                      dag:20000 chain:10000)
#
# SPINDLE_SOURCE: a checkout of SPINdle 2.2.2 (github.com/NICTA/SPINdle; its build.xml is Ant,
# plain javac is enough). Needs a JDK (11+) and Maven for the one jar JAXB left the JDK with.
# Builds a runnable jar in $WORK (default /tmp/kbs-spindle), writes the family files there with
# reasoner.bench.family_lines, then times SPINdle and kbs alternately, 3 rounds a file, stdout
# to /dev/null: wall, user + sys CPU and max RSS of the whole process. SPINdle runs with
# ambiguity blocking and its well-founded (loop) check, the settings of `--ambiguity blocking`.
set -euo pipefail
SRC=$(cd "${1:?usage: $0 SPINDLE_SOURCE [FAMILY:SIZE ...]}" && pwd)
shift
REPO=$(cd "$(dirname "$0")/.." && pwd)
KBS=${KBS:-$REPO/.venv/bin/kbs}
WORK=${WORK:-/tmp/kbs-spindle}
OPTS="--reasoner.ambiguityPropagation=false --reasoner.wellFoundedSemantics=true"
mkdir -p "$WORK/lib"
if [ ! -f "$WORK/spindle.jar" ]; then
  mvn -q dependency:get -Dartifact=javax.xml.bind:jaxb-api:2.3.1
  m2=~/.m2/repository/javax
  cp "$m2/xml/bind/jaxb-api/2.3.1/jaxb-api-2.3.1.jar" "$WORK/lib/"
  cp "$m2/activation/javax.activation-api/1.2.0/javax.activation-api-1.2.0.jar" "$WORK/lib/"
  rm -rf "$WORK/classes" && mkdir -p "$WORK/classes/spindle/resources"
  find "$SRC/src" -name "*.java" | grep -v "spindle/test/" > "$WORK/sources.txt"
  javac -nowarn -encoding UTF-8 -cp "$WORK/lib/jaxb-api-2.3.1.jar" -d "$WORK/classes" \
    @"$WORK/sources.txt"
  cp -r "$SRC/src/spindle/resources/"* "$WORK/classes/spindle/resources/"
  cp "$SRC"/src/*.xsd "$WORK/classes/"
  (cd "$WORK/classes" && for j in ../lib/*.jar; do jar xf "$j"; done && rm -f META-INF/MANIFEST.MF)
  printf "Main-Class: spindle.ReasonerMain\n" > "$WORK/manifest.txt"
  jar cfm "$WORK/spindle.jar" "$WORK/manifest.txt" -C "$WORK/classes" .
fi
cd "$WORK"  # SPINdle writes a log/ folder where it runs
java -jar "$WORK/spindle.jar" --version | grep -i version || true
run() { # label file command...
  local label=$1 f=$2
  shift 2
  /usr/bin/time -o "$WORK/t" -f "%e %U %S %M" "$@" > /dev/null 2>&1
  read -r w u s m < "$WORK/t"
  awk -v L="$label" -v F="$f" -v w="$w" -v u="$u" -v s="$s" -v m="$m" \
    -v load="$(cut -d' ' -f1 /proc/loadavg)" \
    'BEGIN{printf "%-8s %-16s wall %6.2f s  cpu %6.2f s  max RSS %7.1f MB  load %s\n",
           L, F, w, u + s, m / 1024, load}'
}
for spec in "${@:-chain:100000 dag:20000 chain:10000}"; do
  for fs in $spec; do
    fam=${fs%%:*}
    size=${fs##*:}
    f="$WORK/${fam}_${size}.dfl"
    "$REPO/.venv/bin/python" -c "import sys; from reasoner.bench import family_lines; \
open(sys.argv[1], 'w').write('\n'.join(family_lines(sys.argv[2], int(sys.argv[3]))) + '\n')" \
      "$f" "$fam" "$size"
    for _ in 1 2 3; do
      run spindle "${fam}_${size}" java -jar "$WORK/spindle.jar" $OPTS "$f"
      run kbs "${fam}_${size}" "$KBS" reason "$f" --json --ambiguity blocking
    done
  done
done
