#!/bin/bash
# The Content-Security-Policy header as served by `manage.py serve` (127.0.0.1:8717) on participant,
# dashboard and admin pages, before and after an experimenter logs in.
#     bash tests/platform_csp_demo.sh 2>/dev/null
set -u
PY=${PY:-/work/main/.venv/bin/python}
export DATA_DIR=${DATA_DIR:-/tmp/csp-demo} SECRET_KEY=demo-only ALLOWED_HOSTS=127.0.0.1
rm -rf "$DATA_DIR"; jar=$(mktemp); B=http://127.0.0.1:8717
$PY manage.py migrate -v 0
$PY -c "import sys; sys.path.insert(0, 'tests'); from platform_helpers import manifest_for, write_bundle
write_bundle('$DATA_DIR.zip', manifest_for(1, prefix='pilot'))"
$PY manage.py import_sentence_set "$DATA_DIR.zip" --study pilot --open
EXPERIMENTER_PASSWORD=lovelace-1843 $PY manage.py create_experimenter ada
$PY manage.py serve --bind 127.0.0.1:8717 --workers 1 --threads 2 & server=$!
until curl -s -o /dev/null $B/admin/login/; do sleep 0.3; done
show() { echo "GET $1 $2 -> $(curl -s -b "$jar" -o /dev/null -w '%{http_code}' "$B$1")"
         curl -s -b "$jar" -D - -o /dev/null "$B$1" | grep -i '^content-security-policy'; }
for u in /s/pilot/ /admin/login/?next=/dashboard/ /dashboard/; do show "$u" ""; done
token=$(curl -s -c "$jar" -b "$jar" $B/admin/login/ | sed -n 's/.*name="csrfmiddlewaretoken" value="\([^"]*\)".*/\1/p')
curl -s -c "$jar" -b "$jar" -o /dev/null -e $B/admin/login/ --data-urlencode "csrfmiddlewaretoken=$token" \
  -d username=ada -d password=lovelace-1843 "$B/admin/login/?next=/dashboard/"
for u in /dashboard/ /dashboard/pilot/ /admin/ /admin/study/study/; do show "$u" "(logged in)"; done
kill $server; wait $server 2>/dev/null; rm -f "$jar" "$DATA_DIR.zip"
