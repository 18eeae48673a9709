# Step 3: merges every shard's run tree into /data/out/REPORT.md and its figures. Missing
# shards are listed trial by trial in the report. The pattern is expanded by eventpro.
apiVersion: batch/v1
kind: Job
metadata:
  name: eventpro-report
  labels: { app: eventpro }
spec:
  backoffLimit: 1
  template:
    metadata:
      labels: { app: eventpro }
    spec:
      restartPolicy: Never
      containers:
        - name: report
          image: eventpro:latest
          args: ["report", "/data/out/shard-*-of-20", "--out", "/data/out"]
          resources:
            requests: { cpu: "1", memory: 2Gi }
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: eventpro-data }
