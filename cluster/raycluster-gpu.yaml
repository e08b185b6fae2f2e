# KubeRay RayCluster with a GPU learner, for tune_configs/paper-gpu.yaml (scale.num_gpus_per_learner: 1):
# a long-lived cluster you submit jobs to (README "On a cluster"):
#   docker build -f docker/Dockerfile --build-arg RAY_VARIANT=gpu \
#       --build-arg TORCH_INDEX=https://download.pytorch.org/whl/cu128 -t registry.example.com/rlpomcp:0.1.0-gpu .
#   kubectl apply -f cluster/shared-pvc.yaml -f cluster/raycluster-gpu.yaml
#   kubectl port-forward svc/rlpomcp-gpu-head-svc 8265:8265
#   export RAY_AUTH_TOKEN=...   # the token of authOptions.mode: token (from the Secret KubeRay keeps it in)
#   RAY_AUTH_MODE=token ray job submit --address http://127.0.0.1:8265 -- \
#     python -m rlpomcp experiment paper-gpu --storage /mnt/shared/rlpomcp/runs \
#     --tracking-uri sqlite:////mnt/shared/rlpomcp/mlflow/mlflow.db
# (no --runtime-env: the image holds the package and tune_configs/.) The trial's process holds the learner:
# it asks for 1 CPU + 1 GPU, which only the `learner` group (one nvidia.com/gpu) has; the 32 env runners
# (1 CPU each) go to the 4 x 8-CPU `runners` group, which uses the CPU image. Replace registry.example.com.
apiVersion: ray.io/v1
kind: RayCluster
metadata:
  name: rlpomcp-gpu
spec:
  rayVersion: "2.60.0"
  authOptions:
    mode: token
  headGroupSpec:
    rayStartParams:
      dashboard-host: "0.0.0.0"
      num-cpus: "0"
    template:
      spec:
        containers:
          - name: ray-head
            image: registry.example.com/rlpomcp:0.1.0
            resources:
              requests: {cpu: "2", memory: "8Gi"}
              limits: {cpu: "2", memory: "8Gi"}
            volumeMounts:
              - {name: shared, mountPath: /mnt/shared}
        volumes:
          - name: shared
            persistentVolumeClaim: {claimName: rlpomcp-shared}
  workerGroupSpecs:
    - groupName: learner
      replicas: 1
      minReplicas: 1
      maxReplicas: 1
      rayStartParams:
        num-cpus: "4"
        num-gpus: "1"
      template:
        spec:
          containers:
            - name: ray-worker
              image: registry.example.com/rlpomcp:0.1.0-gpu
              resources:
                requests: {cpu: "4", memory: "16Gi", nvidia.com/gpu: "1"}
                limits: {cpu: "4", memory: "16Gi", nvidia.com/gpu: "1"}
              volumeMounts:
                - {name: shared, mountPath: /mnt/shared}
          volumes:
            - name: shared
              persistentVolumeClaim: {claimName: rlpomcp-shared}
    - groupName: runners
      replicas: 4
      minReplicas: 4
      maxReplicas: 4
      rayStartParams:
        num-cpus: "8"
      template:
        spec:
          containers:
            - name: ray-worker
              image: registry.example.com/rlpomcp:0.1.0
              resources:
                requests: {cpu: "8", memory: "16Gi"}
                limits: {cpu: "8", memory: "16Gi"}
              volumeMounts:
                - {name: shared, mountPath: /mnt/shared}
          volumes:
            - name: shared
              persistentVolumeClaim: {claimName: rlpomcp-shared}
