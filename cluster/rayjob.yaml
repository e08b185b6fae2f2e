# KubeRay RayJob: tune_configs/paper.yaml on Kubernetes (README "On a cluster").
#   1. build and push the image, then replace registry.example.com below with your registry:
#        docker build -f docker/Dockerfile -t registry.example.com/rlpomcp:0.1.0 . && docker push ...
#   2. kubectl apply -f cluster/shared-pvc.yaml -f cluster/rayjob.yaml
# Resources: paper.yaml's trial reserves 33 CPUs (1 for its process and learner + 32 env runners x 1): the
# head runs only the driver (num-cpus 0), the `learner` group takes the trial's process, the 4 x 8-CPU
# `runners` group the 32 env runners. Results (checkpoints, evaluation rows, report, the MLflow SQLite
# store) go to the ReadWriteMany volume `rlpomcp-shared`, mounted at /mnt/shared on every pod, so they
# outlive the cluster (shutdownAfterJobFinishes). Point --tracking-uri at an MLflow server instead if you
# have one. GPU learner: cluster/rayjob-gpu.yaml.
apiVersion: ray.io/v1
kind: RayJob
metadata:
  name: rlpomcp-paper
spec:
  entrypoint: >-
    python -m rlpomcp experiment paper --quiet
    --storage /mnt/shared/rlpomcp/runs
    --tracking-uri sqlite:////mnt/shared/rlpomcp/mlflow/mlflow.db
  shutdownAfterJobFinishes: true
  ttlSecondsAfterFinished: 600
  runtimeEnvYAML: |
    env_vars:
      TUNE_WARN_THRESHOLD_S: "5"
  rayClusterSpec:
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
          num-cpus: "2"
        template:
          spec:
            containers:
              - name: ray-worker
                image: registry.example.com/rlpomcp:0.1.0
                resources:
                  requests: {cpu: "2", memory: "8Gi"}
                  limits: {cpu: "2", memory: "8Gi"}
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
