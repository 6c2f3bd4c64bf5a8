#!/bin/bash
# Twenty wrong passwords, then the right one, against `manage.py serve` on 127.0.0.1:8716; then the unlock.
#     bash tests/platform_lockout_demo.sh 2>/dev/null      (the server log, on stderr, names each failure)
set -u
PY=${PY:-/work/main/.venv/bin/python}
export DATA_DIR=${DATA_DIR:-/tmp/lockout-demo} SECRET_KEY=demo-only ALLOWED_HOSTS=127.0.0.1
rm -rf "$DATA_DIR"; jar=$(mktemp)
$PY manage.py migrate -v 0
EXPERIMENTER_PASSWORD=lovelace-1843 $PY manage.py create_experimenter ada
$PY manage.py serve --bind 127.0.0.1:8716 --workers 1 --threads 2 & server=$!
until curl -s -o /dev/null http://127.0.0.1:8716/admin/login/; do sleep 0.3; done
attempt() {  # attempt PASSWORD -> "HTTP status, what the page says"
  token=$(curl -s -c "$jar" -b "$jar" http://127.0.0.1:8716/admin/login/ | sed -n 's/.*name="csrfmiddlewaretoken" value="\([^"]*\)".*/\1/p')
  curl -s -c "$jar" -b "$jar" -o /tmp/lockout-page.html -w '%{http_code} %{redirect_url}' -e http://127.0.0.1:8716/admin/login/ \
    --data-urlencode "csrfmiddlewaretoken=$token" --data-urlencode "username=ada" --data-urlencode "password=$1" \
    --data-urlencode "next=/dashboard/" "http://127.0.0.1:8716/admin/login/?next=/dashboard/"
  echo " $(grep -o 'Please enter the correct username and password\|Too many failed logins' /tmp/lockout-page.html | head -1)"
}
for i in $(seq 1 20); do echo "wrong password $i: $(attempt wrong-$i)"; done
echo "right password:    $(attempt lovelace-1843)"
echo "the page:"; sed -n '/<main/,/<\/main>/p' /tmp/lockout-page.html | sed 's/<[^>]*>//g' | tr -s ' \n' | sed '/^ *$/d'
$PY manage.py axes_list_attempts
$PY manage.py axes_reset_username ada
echo "right password after the unlock: $(attempt lovelace-1843)"
kill $server; wait $server 2>/dev/null; rm -f "$jar"
