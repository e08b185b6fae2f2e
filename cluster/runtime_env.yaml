# Runtime environment for `ray job submit` (see README "On a cluster"):
#   ray job submit --address http://<head>:8265 --runtime-env cluster/runtime_env.yaml -- \
#       python -m rlpomcp experiment paper --storage "$RLPOMCP_STORAGE" --tracking-uri "$MLFLOW_TRACKING_URI"
# working_dir ships this checkout (the package, tune_configs/, the embedded corpus) to every node and puts it
# first on sys.path, so `python -m rlpomcp` runs this checkout's code on nodes whose python has rlpomcp's
# dependencies (the docker/Dockerfile image, or a venv made with `make setup`). Nothing here names a
# server or a bucket: storage and MLflow come from the submitter's flags (the shell expands the $VARs).
# The job's working dir is a temporary copy: results go to --storage, never into it.
working_dir: .
# Excludes are gitignore patterns: a leading "/" anchors one at the checkout's root (a bare "corpus" would also
# drop the shipped rlpomcp/assets/glider/corpus; tests/cluster/test_runtime_env.py checks what ships).
excludes: ["/.venv", "/.git", "/mlruns", "/runs", "/corpus", "*.pyc", "__pycache__", "/.pytest_cache", "/.ruff_cache", "/.hypothesis", "/docker"]
env_vars:
  # Tune warns when a callback takes over 0.5 s; MLflow's per-iteration writes take ~1-2 s.
  TUNE_WARN_THRESHOLD_S: "5"
