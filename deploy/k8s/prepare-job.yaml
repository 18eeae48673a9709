# Step 1: copies the graph files onto the shared volume and trains the trajectory models
# they read (models/ beside experiments/), once, so the shards do not each train them.
apiVersion: batch/v1
kind: Job
metadata:
  name: eventpro-prepare
  labels: { app: eventpro }
spec:
  backoffLimit: 1
  template:
    metadata:
      labels: { app: eventpro }
    spec:
      restartPolicy: Never
      containers:
        - name: prepare
          image: eventpro:latest
          command: ["sh", "-c"]
          args:
            - cp -r /opt/eventpro/experiments /data/ && eventpro paper-figures --profile paper --experiments /data/experiments/paper --models-only --quiet
          resources:
            requests: { cpu: "2", memory: 2Gi }
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: eventpro-data }
