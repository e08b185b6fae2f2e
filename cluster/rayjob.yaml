# KubeRay RayJob: the paper-scale experiment on Kubernetes (KubeRay operator >= 1.1).
#   kubectl apply -f cluster/rayjob.yaml
apiVersion: ray.io/v1
kind: RayJob
metadata:
  name: rlpomcp-paper
spec:
  entrypoint: rlpomcp experiment paper
  shutdownAfterJobFinishes: true
  runtimeEnvYAML: |
    env_vars:
      MLFLOW_TRACKING_URI: "http://mlflow.mlflow.svc:5000"
  rayClusterSpec:
    rayVersion: "2.60.0"
    headGroupSpec:
      rayStartParams:
        dashboard-host: "0.0.0.0"
      template:
        spec:
          containers:
            - name: ray-head
              image: rlpomcp:0.1.0
              resources:
                requests: {cpu: "4", memory: "8Gi"}
                limits: {cpu: "4", memory: "8Gi"}
    workerGroupSpecs:
      - groupName: runners
        replicas: 4
        minReplicas: 4
        maxReplicas: 4
        rayStartParams: {}
        template:
          spec:
            containers:
              - name: ray-worker
                image: rlpomcp:0.1.0
                resources:
                  requests: {cpu: "8", memory: "16Gi"}
                  limits: {cpu: "8", memory: "16Gi"}
