# Ray cluster launcher config for the paper-scale run (32 env runners + 1 learner).
#   ray up cluster/ray-cluster.yaml
#   ray job submit --address http://127.0.0.1:8265 --runtime-env cluster/runtime_env.yaml -- rlpomcp experiment paper
#   (after `ray dashboard cluster/ray-cluster.yaml` forwards the dashboard port)
# Uses the docker/Dockerfile image; adapt provider/instance types to your cloud.
cluster_name: rlpomcp
max_workers: 4
docker:
  image: rlpomcp:0.1.0
  container_name: rlpomcp
  pull_before_run: false
provider:
  type: aws
  region: us-west-2
auth:
  ssh_user: ubuntu
available_node_types:
  head:
    resources: {}
    node_config:
      InstanceType: m6i.2xlarge   # 8 vCPU: learner + driver
  worker:
    min_workers: 4
    max_workers: 4
    resources: {}
    node_config:
      InstanceType: m6i.2xlarge   # 4 x 8 vCPU = 32 env runners
head_node_type: head
