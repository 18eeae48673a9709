#!/usr/bin/env bash
# Lints the deployment files (CI runs it from `just test`): shell syntax of the scripts,
# the Kubernetes manifests against the API schema (kubernetes-validate, strict: unknown
# fields are errors), and that the Indexed Job's shard count agrees with itself and the
# report step.
set -euo pipefail
cd "$(dirname "$0")/.."
for f in deploy/*.sh deploy/slurm/*.sh deploy/slurm/*.sbatch; do
    bash -n "$f"
done
echo "deploy: shell syntax ok"
if ! command -v kubernetes-validate >/dev/null; then
    python3 -m pip install --quiet --disable-pip-version-check kubernetes-validate==1.37.0
fi
validate=$(command -v kubernetes-validate || echo "$(python3 -c 'import sysconfig; print(sysconfig.get_path("scripts"))')/kubernetes-validate")
"$validate" --strict --quiet deploy/k8s/*.yaml
echo "deploy: Kubernetes manifests valid"
python3 - <<'PY'
import sys, yaml
job = yaml.safe_load(open("deploy/k8s/paper-figures-job.yaml"))
report = yaml.safe_load(open("deploy/k8s/report-job.yaml"))
spec = job["spec"]
env = {e["name"]: e["value"] for e in spec["template"]["spec"]["containers"][0]["env"]}
problems = []
if spec.get("completionMode") != "Indexed":
    problems.append("paper-figures-job: completionMode must be Indexed")
if env.get("SHARDS") != str(spec["completions"]):
    problems.append(f"paper-figures-job: SHARDS={env.get('SHARDS')} but completions={spec['completions']}")
pattern = report["spec"]["template"]["spec"]["containers"][0]["args"][1]
if not pattern.endswith(f"-of-{spec['completions']}"):
    problems.append(f"report-job: {pattern} does not read the {spec['completions']} shards")
for p in problems:
    print("error:", p, file=sys.stderr)
sys.exit(1 if problems else 0)
PY
echo "deploy: shard counts agree"
