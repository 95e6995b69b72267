#!/usr/bin/env bash
# Set up everything (venv, colcon build) and run the whole test suite through `colcon test`.
# Fails when a test fails, when no test ran, or when any test was skipped.
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$ROOT/scripts/bootstrap.sh"
# One DDS domain per test session, so parallel runs on this machine cannot cross-talk.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( $$ % 90 + 5 ))}"
echo "[tests] ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"

rm -f .colcon/build/sr4c_contour/pytest.xml
status=0
colcon --log-base .colcon/log test --base-paths "$ROOT" \
  --build-base .colcon/build --install-base .colcon/install \
  --return-code-on-test-failure --event-handlers console_direct+ \
  ${1:+--pytest-args "$@"} || status=$?

# colcon exits 0 for an empty run: read the JUnit report pytest wrote and insist on real tests.
python3 - "$ROOT/.colcon/build/sr4c_contour/pytest.xml" <<'PY' || status=1
import sys
import xml.etree.ElementTree as ET
try:
    root = ET.parse(sys.argv[1]).getroot()
except (OSError, ET.ParseError) as error:
    sys.exit(f'[tests] no pytest report ({error}): the suite did not run')
suites = [root] if root.tag == 'testsuite' else list(root.iter('testsuite'))
count = {k: sum(int(s.get(k, 0)) for s in suites) for k in ('tests', 'failures', 'errors', 'skipped')}
executed = count['tests'] - count['skipped']
print(f"[tests] {count['tests']} collected, {executed} executed, {count['failures']} failed, "
      f"{count['errors']} errors, {count['skipped']} skipped")
if executed == 0:
    sys.exit('[tests] no test executed: failing the run')
if count['skipped']:
    sys.exit('[tests] skipped tests do not count as passing: failing the run')
PY
exit $status
