# Runtime environment for `ray job submit` against a running cluster whose nodes have rlpomcp's
# dependencies installed (e.g. the docker/Dockerfile image):
#   ray job submit --address http://<head>:8265 --runtime-env cluster/runtime_env.yaml \
#       -- rlpomcp experiment paper
# working_dir ships this checkout (configs, the embedded corpus) to every node.
working_dir: .
excludes: [".venv", ".git", "mlruns", "runs", "corpus", "*.pyc"]
env_vars:
  # A shared tracking server, so every trial lands in one MLflow experiment.
  MLFLOW_TRACKING_URI: "http://mlflow.internal:5000"
  RLPOMCP_RESULTS: "/mnt/shared/rlpomcp/runs"
