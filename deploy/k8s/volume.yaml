# Shared storage for the graph files, the trained models and every shard's run tree.
# ReadWriteMany: shards on different nodes write to it at once.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: eventpro-data
  labels: { app: eventpro }
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 50Gi
