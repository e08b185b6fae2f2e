# Ray cluster launcher config (AWS) for tune_configs/paper.yaml (README "On a cluster"):
#   ray up cluster/ray-cluster.yaml
#   ray dashboard cluster/ray-cluster.yaml          # forwards the head's 8265 to 127.0.0.1:8265 over SSH
#   ray job submit --address http://127.0.0.1:8265 --runtime-env cluster/runtime_env.yaml -- \
#       python -m rlpomcp experiment paper --storage s3://YOUR-BUCKET/rlpomcp/runs --tracking-uri "$MLFLOW_TRACKING_URI"
# Replace registry.example.com with the registry you pushed docker/Dockerfile's image to (nodes pull it).
# Storage: every node writes checkpoints straight to the S3 prefix given to --storage (the nodes' instance
# profile needs write access to it); nothing is kept on the nodes. The dashboard (job API) listens on the
# head's loopback only: reach it through `ray dashboard` (SSH), so this cluster runs without token auth.
# Resources: the trial reserves 33 CPUs (its process and learner + 32 env runners): the head runs only the
# driver (CPU 0), `learner` (4 vCPU) takes the trial's process, 4 `runners` (8 vCPU each) the 32 env runners;
# `learner_gpu` starts only when a trial asks for a GPU (tune_configs/paper-gpu.yaml, the -gpu image).
cluster_name: rlpomcp
max_workers: 6
docker:
  image: registry.example.com/rlpomcp:0.1.0
  container_name: rlpomcp
  pull_before_run: true
  run_options: ["--ulimit nofile=65536:65536"]
provider:
  type: aws
  region: us-west-2
auth:
  ssh_user: ubuntu
head_node_type: head
available_node_types:
  head:
    resources: {CPU: 0}
    node_config:
      InstanceType: m6i.large       # 2 vCPU: the driver, MLflow logging, evaluation
  learner:
    min_workers: 1
    max_workers: 1
    resources: {CPU: 4}
    node_config:
      InstanceType: m6i.xlarge      # 4 vCPU: the trial's process and its CPU learner
  runners:
    min_workers: 4
    max_workers: 4
    resources: {CPU: 8}
    node_config:
      InstanceType: m6i.2xlarge     # 4 x 8 vCPU = the 32 env runners
  learner_gpu:
    min_workers: 0
    max_workers: 1
    resources: {CPU: 4, GPU: 1}
    node_config:
      InstanceType: g5.xlarge       # 4 vCPU + 1 A10G: scale.num_gpus_per_learner: 1
    docker:
      worker_image: registry.example.com/rlpomcp:0.1.0-gpu
head_start_ray_commands:
  - ray stop
  - ray start --head --port=6379 --dashboard-host=127.0.0.1 --autoscaling-config=~/ray_bootstrapped_config.yaml
worker_start_ray_commands:
  - ray stop
  - ray start --address=$RAY_HEAD_IP:6379
