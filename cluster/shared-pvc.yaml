# The shared volume of cluster/rayjob.yaml and cluster/raycluster.yaml: ReadWriteMany (NFS, EFS, Filestore,
# CephFS ...), so the driver and every worker write checkpoints and results to the same place. Set
# storageClassName to a ReadWriteMany class of your cluster.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: rlpomcp-shared
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 50Gi
